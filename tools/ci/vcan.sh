#!/usr/bin/env bash
# CI stage: every CTest test labelled vcan, against the native build in build/ci (preset ci), in
# two guest boots. Run from the repo root (tools/test.sh does).
#   1. the tests without the label guest_qemu: one boot of the way tools/with-vcan picks on this
#      host (user-mode Linux, UML with the XSAVE shim, or QEMU);
#   2. the tests labelled guest_qemu: one QEMU boot. They judge timing against a recording, and a
#      UML guest whose host CPU is shared stalls for seconds at a time (docs/results/hil-load.md);
#      a QEMU guest's stalls were 32-50 ms for hil_replay (up to 367 ms in its broken-gain
#      replay) at load 11-13 (docs/results/hil-replay-load.md).
# Fails when a test fails, when any vcan test was skipped (e.g. it found no vcan0), or when fewer
# vcan tests ran than exist.
#   TCLF_VCAN_BUILD_DIR  build tree to test (default build/ci)
#   TCLF_VCAN_WRAPPER    what runs ctest (default tools/with-vcan); "env" runs it on the host, which
#                        shows the skip check at work where the host has no vcan0
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$top"
# shellcheck source=tools/lib/deps.sh
source tools/lib/deps.sh
tclf_ensure_packages "${TCLF_VCAN_PACKAGES[@]}"

build=${TCLF_VCAN_BUILD_DIR:-build/ci}
case "$build" in /*) ;; *) build="$PWD/$build" ;; esac
if [ ! -f "$build/CTestTestfile.cmake" ]; then
  echo "tclf vcan: no CTest tree in $build: build it first (cmake --preset ci && cmake --build --preset ci)" >&2
  exit 1
fi

expected=$(ctest --test-dir "$build" -L vcan -N | sed -n 's/^Total Tests: *\([0-9]*\).*/\1/p')
if [ -z "$expected" ] || [ "$expected" -eq 0 ]; then
  echo "tclf vcan: FAIL: no test carries the CTest label vcan in $build" >&2
  exit 1
fi
echo "tclf vcan: $expected vcan test(s) in $build"

# One ctest run in one guest boot; -j1: the tests take vcan0 down and up, they must not overlap.
#   run_group JUNIT BACKEND CTEST_LABEL_ARGS...   (BACKEND "" = the way tools/with-vcan picks)
# The QEMU guest runs at nice -10 (where allowed): a CPU-bound process at nice 0 on its CPU then
# takes a tenth of it (docs/results/hil-replay-load.md gives the stalls). Not SCHED_FIFO: the
# emulated CPU's thread would then starve QEMU's own timer thread on that CPU.
rc=0
run_group() {
  local junit=$1 backend=$2 status prio=()
  shift 2
  rm -f "$junit"
  [ "$(ctest --test-dir "$build" -L vcan "$@" -N | sed -n 's/^Total Tests: *//p')" = 0 ] && return 0
  [ "$backend" = qemu ] && prio=(nice -n -10)
  set +e
  TCLF_VCAN_BACKEND=${backend:-${TCLF_VCAN_BACKEND:-}} "${prio[@]}" ${TCLF_VCAN_WRAPPER:-tools/with-vcan} \
    ctest --test-dir "$build" -L vcan "$@" --output-on-failure --output-junit "$junit"
  status=$?
  set -e
  [ "$status" -ne 0 ] && rc=$status
  if [ ! -s "$junit" ]; then
    if [ "$status" -eq 125 ]; then
      echo "tclf vcan: FAIL: tools/with-vcan found no way to a vcan0 on this host (its reasons are above)" >&2
    else
      echo "tclf vcan: FAIL: ctest wrote no report ($junit); with-vcan exit status $status" >&2
    fi
    exit 1
  fi
}
junits=("$build/vcan-junit.xml" "$build/vcan-qemu-junit.xml")
run_group "${junits[0]}" "" -LE guest_qemu
run_group "${junits[1]}" qemu -L guest_qemu

# The HIL scenarios' timelines are drawn here on the host (the guest runs them --no-plots: in
# a guest under a loaded host every system call of matplotlib is dear). A missing plot is no
# verdict.
if [ -f "$build/hil/results.json" ]; then
  tools/tclf-hil plot "$build/hil" || echo "tclf vcan: warning: some HIL timelines were not drawn" >&2
fi

# CTest's JUnit reports: one <testcase> per test; status="run" passed or failed (<failure>),
# a SKIP_REGULAR_EXPRESSION match or a skip return code gives status="notrun" / <skipped>.
ran=0 skipped=0 failed=0
for junit in "${junits[@]}"; do
  [ -s "$junit" ] || continue
  n=$(grep -c '<testcase ' "$junit" || true)
  s=$(grep -Ec '<testcase [^>]*status="(notrun|disabled)"' "$junit" || true)
  [ "$s" -eq 0 ] && s=$(grep -c '<skipped' "$junit" || true)
  f=$(grep -c '<failure' "$junit" || true)
  ran=$((ran + n)) skipped=$((skipped + s)) failed=$((failed + f))
done
echo "tclf vcan: $ran ran, $failed failed, $skipped skipped (reports: ${junits[*]})"
if [ "$ran" -eq 0 ]; then
  echo "tclf vcan: FAIL: no vcan test ran" >&2
  exit 1
fi
if [ "$ran" -ne "$expected" ]; then
  echo "tclf vcan: FAIL: $expected vcan tests exist but $ran ran" >&2
  exit 1
fi
if [ "$skipped" -ne 0 ]; then
  echo "tclf vcan: FAIL: vcan tests were skipped (no vcan0 where they ran?):" >&2
  cat "${junits[@]}" 2>/dev/null | grep -B1 -E '<skipped|status="notrun"' | grep -o 'name="[^"]*"' | sort -u >&2 || true
  exit 1
fi
if [ "$rc" -ne 0 ] || [ "$failed" -ne 0 ]; then
  echo "tclf vcan: FAIL: ctest exit status $rc, $failed failed" >&2
  exit 1
fi
echo "tclf vcan: all $ran vcan test(s) passed with a real vcan0"
