#!/usr/bin/env bash
# Runs every test of tclf. On a fresh Debian machine, as root, it installs what it needs first.
#   tools/test.sh            native build; then the vcan0 tests in guest kernels, and beside them
#                            the unit tests, fuzz run,
#                            aarch64 cross build with the unit tests under qemu, and its stripped
#                            binaries on a bus in an emulated aarch64 machine
# Exits non-zero on any failure, and when a vcan0 test was skipped.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
# shellcheck source=tools/lib/deps.sh
source tools/lib/deps.sh

# Every stage's packages at once: the stages below run two at a time, and two apt-gets would
# fight over dpkg's lock.
tclf_ensure_packages "${TCLF_BUILD_PACKAGES[@]}" "${TCLF_VCAN_PACKAGES[@]}" \
  "${TCLF_FUZZ_PACKAGES[@]}" "${TCLF_CROSS_PACKAGES[@]}" "${TCLF_AARCH64_SYSTEM_PACKAGES[@]}"

# The start, for the times of both lanes (the side lane's shell has SECONDS of its own).
TCLF_TEST_T0=$(date +%s)
export TCLF_TEST_T0
step() {
  printf '\n==== tclf test: %s (at %ds, load average %s)\n' "$*" $(($(date +%s) - TCLF_TEST_T0)) \
    "$(cut -d' ' -f1-3 /proc/loadavg)"
}

step "native build (preset ci)"
cmake --preset ci >/dev/null
cmake --build --preset ci -j2

# The vcan stage's guest (user-mode Linux, one CPU) keeps about half a core busy, and stalls for
# up to seconds when another process shares its core, even one at SCHED_IDLE
# (docs/results/ci-run-time.md). So it gets CPU 0 to itself as soon as the native build is done,
# and every other stage runs beside it on the other CPUs, one after the other; once the guest is
# done, they get every CPU. On one CPU: one stage after the other.
# Each entry is a stage, or stages joined by " + " that run at the same time (the emulated
# aarch64 machine uses one CPU, the armhf build the rest).
cpu0_stages=(tools/ci/vcan.sh)
side_stages=("ctest --preset ci -j2 -LE vcan" "tools/ci/cross.sh aarch64" tools/ci/fuzz.sh
  "tools/ci/aarch64-system.sh + tools/ci/cross.sh armhf")
# The fuzzers start from their generated seeds in a clean clone: CI runs them 30 s (most of what
# libFuzzer finds from those seeds comes early); tools/ci/fuzz.sh alone runs 60 s.
export TCLF_FUZZ_SECONDS=${TCLF_FUZZ_SECONDS:-30}
cpus=$(nproc)
if [ "$cpus" -lt 2 ]; then
  for group in "${cpu0_stages[@]}" "${side_stages[@]}"; do
    IFS='+' read -r -a stages <<<"$group"
    for stage in "${stages[@]}"; do
      step "$stage"
      # shellcheck disable=SC2086  # a stage is a command and its arguments
      $stage
    done
  done
  step "all stages passed"
  exit 0
fi

side_log=build/ci/side-stages.log
export TCLF_SIDE_LOG=$side_log
step "${cpu0_stages[*]} on CPU 0; beside them on CPUs 1-$((cpus - 1)): ${side_stages[*]} (log: $side_log)"
# Its own process group (job control on for this job), so that its processes can be moved to
# every CPU below, and stopped if this script ends first.
set -m
# shellcheck disable=SC2016  # the loop's variables are the inner shell's
taskset -c "1-$((cpus - 1))" bash -c '
  set -u
  for group in "$@"; do
    IFS="+" read -r -a stages <<<"$group"
    pids=()
    for i in "${!stages[@]}"; do
      printf "\n==== tclf test (beside the vcan stage): %s (at %ds)\n" "${stages[$i]}" \
        $(($(date +%s) - TCLF_TEST_T0))
      if [ "${#stages[@]}" = 1 ]; then
        ${stages[$i]} || { echo "tclf test: FAIL: ${stages[$i]}"; exit 1; }
      else
        ${stages[$i]} >"$TCLF_SIDE_LOG.$i" 2>&1 &
        pids+=($!)
      fi
    done
    failed=0
    for i in "${!pids[@]}"; do
      wait "${pids[$i]}" || { echo "tclf test: FAIL: ${stages[$i]}"; failed=1; }
      printf "\n---- output of %s:\n" "${stages[$i]}"
      cat "$TCLF_SIDE_LOG.$i"
      rm -f "$TCLF_SIDE_LOG.$i"
    done
    [ "$failed" = 0 ] || exit 1
  done' side-stages "${side_stages[@]}" >"$side_log" 2>&1 &
side=$!
set +m
trap 'kill -- -"$side" 2>/dev/null' EXIT
cpu0_status=0
for stage in "${cpu0_stages[@]}"; do
  step "$stage (on CPU 0)"
  taskset -c 0 "$stage" || { echo "tclf test: FAIL: $stage"; cpu0_status=1; }
done

step "${cpu0_stages[*]} done (status $cpu0_status); ${side_stages[*]} go on on every CPU"
for stat in /proc/[0-9]*/stat; do
  # Field 5 of /proc/PID/stat is the process group (the command name, field 2, is in parentheses).
  read -r pid rest <"$stat" 2>/dev/null || continue
  read -r -a fields <<<"${rest##*) }"
  if [ "${fields[2]:-}" = "$side" ]; then
    taskset -a -p -c "0-$((cpus - 1))" "$pid" >/dev/null 2>&1 || true  # it may have ended
  fi
done
side_status=0
wait "$side" || side_status=$?
trap - EXIT
step "${side_stages[*]} done (status $side_status); their output:"
cat "$side_log"
if [ "$cpu0_status" != 0 ] || [ "$side_status" != 0 ]; then
  echo "tclf test: FAIL: ${cpu0_stages[*]} status $cpu0_status, ${side_stages[*]} status $side_status"
  exit 1
fi
step "all stages passed"
