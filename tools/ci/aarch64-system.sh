#!/usr/bin/env bash
# CI stage: the binaries that ship to the chair, on a bus, in an emulated aarch64 machine.
# Called by tools/test.sh after tools/ci/cross.sh (which tests the aarch64 build's units under
# qemu-user). Here:
#   1. take tclf-controller, tclf-robot-sim, tclf-supervisor (and tclf-config-doc) from the
#      aarch64 preset's build that tools/ci/cross.sh made (building them if missing) and strip
#      them with aarch64-linux-gnu-strip, as the install steps do: the very files that would be
#      copied to the chair (-O2, the optimisation the unit tests cover);
#   2. boot Debian's arm64 kernel in qemu-system-aarch64 (-machine virt, TCG), with an arm64
#      userland from Debian's packages (tools/qemu/run-aarch64), vcan0 inside;
#   3. there, play tools/qemu/aarch64_estop.toml: enable, track 10 s, e-stop, reset, enable
#      again, with candump -L recording the bus (tools/qemu/hil-guest.sh);
#   4. judge the log on the host with the HIL runner's checks (tools/qemu/aarch64_hil.py judge);
#   5. when the controller has the ROS 2 transport (it links libddsc: TCLF_WITH_DDS, on in the
#      aarch64 preset), the guest then runs it with [ros2] mode = "on" on its loopback, beside
#      the sim, until TCLF_AARCH64_SYSTEM_ROS2_S (default 3) seconds after its start-up: it
#      must start its DDS participant, publish odometry and end its controlled stop with 0.
# Fails (non-zero) when a step could not run, an action was left out, a binary is not the
# stripped aarch64 one, or any assertion failed; the assertions that make the run evidence
# (tracking frames, the e-stop's zero commands, FAULT until reset) must be among the verdicts.
# Run from anywhere. Environment: TCLF_AARCH64_SYSTEM_OUT (default build/aarch64/system),
# TCLF_AARCH64_SYSTEM_SCENARIO (default tools/qemu/aarch64_estop.toml; another one must give the
# same named verdicts), and those of tools/qemu/run-aarch64 (cache folder, CPU, timeout).
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$top"
# shellcheck source=tools/lib/deps.sh
source tools/lib/deps.sh

tclf_ensure_packages "${TCLF_AARCH64_SYSTEM_PACKAGES[@]}"

start=$SECONDS
step() { printf '\n---- aarch64 system: %s (at %ds)\n' "$*" $((SECONDS - start)); }
fail() { echo "tclf aarch64 system: FAIL: $*" >&2; exit 1; }

step "the shipped programs (preset aarch64, as tools/ci/cross.sh built them)"
cmake --preset aarch64 >/dev/null
cmake --build --preset aarch64 -j2 --target tclf_controller tclf_robot_sim_tool \
  tclf_supervisor_tool tclf_config_doc_tool
build=build/aarch64

out=${TCLF_AARCH64_SYSTEM_OUT:-$build/system}
case "$out" in /*) ;; *) out="$top/$out" ;; esac
run="$out/run"
rm -rf "$out" && mkdir -p "$run/bin"

step "strip them as for the chair (aarch64-linux-gnu-strip)"
for name in tclf-controller tclf-robot-sim tclf-supervisor tclf-config-doc; do
  binary=$(find "$build" -type f -name "$name" -perm -u+x -print -quit)
  [ -n "$binary" ] || fail "$name was not built in $build"
  aarch64-linux-gnu-strip -o "$run/bin/$name" "$binary"
  desc=$(file -b "$run/bin/$name")
  case "$desc" in
    *"ARM aarch64"*", stripped"*) ;;
    *) fail "$run/bin/$name is not a stripped aarch64 program: $desc" ;;
  esac
  printf '  %-16s %8d bytes (from %s)\n' "$name" "$(stat -c %s "$run/bin/$name")" "$binary"
done

ros2=()
if aarch64-linux-gnu-readelf -d "$run/bin/tclf-controller" | grep -q 'NEEDED.*\[libddsc\.'; then
  ros2=(--ros2-start-s "${TCLF_AARCH64_SYSTEM_ROS2_S:-3}")
else
  echo "  NOTE: tclf-controller has no ROS 2 transport (TCLF_WITH_DDS=OFF): no run with" \
    "[ros2] mode = \"on\""
fi

scenario=${TCLF_AARCH64_SYSTEM_SCENARIO:-tools/qemu/aarch64_estop.toml}
step "plan $scenario for the guest${ros2:+, then [ros2] mode = \"on\" for ${ros2[1]} s}"
/usr/bin/python3 tools/qemu/aarch64_hil.py plan "$scenario" "$run" "${ros2[@]}"
cp tools/qemu/hil-guest.sh "$run/cmd.sh"

step "boot the emulated aarch64 machine and play the scenario (tools/qemu/run-aarch64)"
t_guest=$SECONDS
guest_rc=0
tools/qemu/run-aarch64 "$run" || guest_rc=$?
t_guest=$((SECONDS - t_guest))
sed 's/^/  guest: /' "$run/setup.log" 2>/dev/null || true
sed 's/^/  guest: /' "$run/output" 2>/dev/null || true
[ "$guest_rc" -eq 0 ] || echo "tclf aarch64 system: the guest's qemu exited with $guest_rc" >&2
[ -f "$run/started" ] || fail "the guest never started the run (vcan0 or the 9p share; $run/console.log)"
[ -f "$run/status" ] || fail "the guest did not finish the run ($run/console.log)"

step "judge the bus log with the HIL checks (tools/qemu/aarch64_hil.py judge)"
judge_rc=0
/usr/bin/python3 tools/qemu/aarch64_hil.py judge "$scenario" "$run" --out "$out/hil" || judge_rc=$?
# Never a vacuous pass: these verdicts must be there, and passed.
/usr/bin/python3 - "$out/hil/results.json" <<'EOF' || { [ "$judge_rc" -ne 0 ] || judge_rc=1; }
import json, sys
res = json.load(open(sys.argv[1]))
s = res["scenarios"][0]
have = {a["name"]: a["passed"] for a in s["assertions"]}
need = ["tracking_after_enable", "commands_while_tracking", "tracking_error_converges",
        "zero_command_after_estop", "zero_commands_sent_after_estop",
        "fault_after_estop_until_reset", "idle_after_reset", "g_le_0", "e2e_valid"]
absent = [n for n in need if n not in have]
if absent:
    sys.exit(f"tclf aarch64 system: FAIL: the judge gave no verdict on {', '.join(absent)}")
if s["verdict"] != "pass" or not all(have.values()):
    sys.exit(f"tclf aarch64 system: FAIL: verdict {s['verdict']}"
             + (f" ({s['error']})" if s["error"] else ""))
print(f"tclf aarch64 system: {len(have)} of {len(have)} assertions passed over "
      f"{s['frames']} frames")
EOF
# SIGTERM at the end is the controller's controlled stop: it exits 0 unless it ended in FAULT.
if ! grep -qx 'tclf-controller exited with 0' "$run/run.txt" 2>/dev/null; then
  echo "tclf aarch64 system: tclf-controller did not end its controlled stop cleanly:" \
    "$(grep -s 'tclf-controller exited' "$run/run.txt" || echo 'no exit status')" >&2
  [ "$judge_rc" -ne 0 ] || judge_rc=1
fi
# The run with [ros2] mode = "on": started its participant (else exit 4, kExitRos2), published
# odometry (the transport's statistics at its controlled stop), exited 0.
if [ ${#ros2[@]} -gt 0 ]; then
  sed 's/^/  ros2 on: /' "$run/dut-ros2.log" 2>/dev/null || true
  sed 's/^/  ros2 on: /' "$run/ros2.txt" 2>/dev/null || true
  if ! grep -qx 'tclf-controller (ros2 on) exited with 0' "$run/ros2.txt" 2>/dev/null; then
    echo "tclf aarch64 system: tclf-controller with [ros2] mode = \"on\" did not run and stop" \
      "cleanly: $(tr '\n' ' ' <"$run/ros2.txt" 2>/dev/null || echo 'no ros2.txt')" >&2
    [ "$judge_rc" -ne 0 ] || judge_rc=1
  elif ! grep -qE '^ros2: published odom [1-9]' "$run/dut-ros2.log"; then
    echo "tclf aarch64 system: tclf-controller with [ros2] mode = \"on\" published no odometry" \
      "($run/dut-ros2.log)" >&2
    [ "$judge_rc" -ne 0 ] || judge_rc=1
  fi
fi
[ "$judge_rc" -eq 0 ] || fail "the judge's verdict (exit $judge_rc; $out/hil/junit.xml, $out/hil)"
[ "$guest_rc" -eq 0 ] || fail "qemu-system-aarch64 exited with $guest_rc"
step "passed: guest ${t_guest} s (boot, run, power-off), stage $((SECONDS - start)) s in all"
