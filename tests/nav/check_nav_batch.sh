#!/usr/bin/env bash
# tclf-nav batch's framing, without a controller: one "tclf-nav: exit N" after each command
# line's output, in order, with the status that command gives as a single call, and exit 0 at the
# end of stdin (the HIL runner reads answers by it: tools/hil/actions.py).
#   CYCLONEDDS_URI=file://.../tests/ros2/cyclonedds-loopback.xml tests/nav/check_nav_batch.sh \
#     TCLF_NAV CONFIG        (ctest sets CYCLONEDDS_URI, as for every DDS test)
set -uo pipefail
nav=$1 config=$2
case ${CYCLONEDDS_URI:-} in
  */tests/ros2/cyclonedds-loopback.xml) ;;
  *) echo "FAIL - CYCLONEDDS_URI is not the loopback configuration: run it through ctest"; exit 1 ;;
esac
out=$(printf '%s\n' "bogus" "" "--version" "topics" "pose 1 2" "--json cancel --timeout-s 0.2" \
  "batch" | "$nav" --config "$config" batch 2>&1)
status=$?
exits=$(grep -o '^tclf-nav: exit [0-9]*' <<<"$out" | awk '{print $3}' | tr '\n' ' ')
want="2 0 0 2 4 2 "
fail=0
[ "$status" = 0 ] || { echo "FAIL - batch exited $status at the end of stdin"; fail=1; }
[ "$exits" = "$want" ] || { echo "FAIL - exit lines '$exits', want '$want'"; fail=1; }
grep -q '"endpoint":"odom"' <<<"$out" || { echo "FAIL - topics printed no odom row"; fail=1; }
grep -q 'batch inside batch' <<<"$out" || { echo "FAIL - a nested batch was not refused"; fail=1; }
[ "$fail" = 0 ] && echo "ok   - tclf-nav batch: $exits"
[ "$fail" = 0 ]
