#!/usr/bin/env bash
# tools/hil/load_matrix.sh [RUNS] [BUILD_DIR]: run the vcan stage's HIL part (the ctests
# hil_scenarios and hil_replay, each in the guest tools/ci/vcan.sh gives it: hil_replay, labelled
# guest_qemu, in QEMU) RUNS times on the machine as it is
# ("idle": nothing of ours besides) and RUNS times under a co-load of one CPU-bound process per
# core, then write docs/results/hil-load.md: per run the CPU, the load average, each scenario's
# verdict, the stall figures and the wall time, and whether every run gave the same verdicts.
#   RUNS       runs per condition (default 5)
#   BUILD_DIR  a configured and built tree (default build/ci: tclf_controller,
#              tclf_robot_sim_tool, tclf_supervisor_tool, tclf_sil_tool, tclf_config_doc_tool)
# Environment: TCLF_LOAD_MATRIX_OUT (default docs/results/hil-load.md), TCLF_LOAD_MATRIX_DIR
# (where each run's results are kept, default BUILD_DIR/hil-load), TCLF_LOAD_MATRIX_TESTS (the
# ctest regex, default '^hil_(scenarios|replay)$'), and tools/with-vcan's own.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$top"
runs=${1:-5}
build=${2:-build/ci}
out=${TCLF_LOAD_MATRIX_OUT:-docs/results/hil-load.md}
keep=${TCLF_LOAD_MATRIX_DIR:-$build/hil-load}
tests=${TCLF_LOAD_MATRIX_TESTS:-'^hil_(scenarios|replay)$'}
[ -f "$build/CTestTestfile.cmake" ] || { echo "load_matrix: no CTest tree in $build" >&2; exit 2; }
mkdir -p "$keep" "$(dirname "$out")"

hogs=()
stop_hogs() {
  local pid
  for pid in "${hogs[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${hogs[@]}"; do wait "$pid" 2>/dev/null || true; done
  hogs=()
}
sampler=
stop_sampler() { [ -n "$sampler" ] && kill "$sampler" 2>/dev/null; wait "$sampler" 2>/dev/null || true; sampler=; }
trap 'stop_hogs; stop_sampler' EXIT

for mode in idle load; do
  for i in $(seq 1 "$runs"); do
    run="$keep/$mode-$i"
    rm -rf "$run" && mkdir -p "$run"
    if [ "$mode" = load ]; then
      for _ in $(seq 1 "$(nproc)"); do
        nice -n 0 sh -c 'while :; do :; done' &
        hogs+=($!)
      done
    fi
    # The load average every 5 s while the run lasts (the 1-minute figure).
    (while :; do cut -d' ' -f1 /proc/loadavg >>"$run/loadavg"; sleep 5; done) &
    sampler=$!
    cut -d' ' -f1-3 /proc/loadavg >"$run/loadavg.start"
    # A run keeps only what it wrote itself.
    rm -f "$build/hil/results.json" "$build/hil/probe.log" "$build/hil-replay/same/results.json" \
      "$build/hil-replay/broken/results.json"
    t0=$(date +%s.%N)
    set +e
    status=0
    : >"$run/ctest.log"
    # As tools/ci/vcan.sh (on CPU 0, as tools/test.sh runs it): a UML guest, then a QEMU one at
    # nice -10.
    for group in "-LE guest_qemu" "-L guest_qemu"; do
      # shellcheck disable=SC2086  # the group is two arguments
      [ "$(ctest --test-dir "$build" -R "$tests" $group -N | sed -n 's/^Total Tests: *//p')" = 0 ] &&
        continue
      backend= prio=()
      [ "$group" = "-L guest_qemu" ] && backend=qemu prio=(nice -n -10)
      # shellcheck disable=SC2086
      TCLF_VCAN_BACKEND=$backend "${prio[@]}" taskset -c 0 tools/with-vcan \
        ctest --test-dir "$build" -R "$tests" $group --output-on-failure >>"$run/ctest.log" 2>&1
      rc=$?
      [ "$status" = 0 ] && status=$rc
    done
    echo "$status" >"$run/status"
    set -e
    t1=$(date +%s.%N)
    stop_sampler
    stop_hogs
    echo "$t0 $t1" >"$run/wall"
    grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //' >"$run/cpu"
    nproc >"$run/nproc"
    cp "$build/hil/results.json" "$run/scenarios.json" 2>/dev/null || true
    cp "$build/hil/probe.log" "$run/probe.log" 2>/dev/null || true
    cp "$build/hil-replay/same/results.json" "$run/replay.json" 2>/dev/null || true
    cp "$build/hil-replay/broken/results.json" "$run/replay-broken.json" 2>/dev/null || true
    echo "load_matrix: $mode run $i: ctest exit $(cat "$run/status"), $(awk '{printf "%.0f", $2 - $1}' "$run/wall") s, load average at start $(cat "$run/loadavg.start")"
  done
done
PYTHONPATH="$top" /usr/bin/python3 -m tools.hil.load_matrix "$keep" \
  --command "${TCLF_LOAD_MATRIX_TESTS:+TCLF_LOAD_MATRIX_TESTS='$tests' }${TCLF_LOAD_MATRIX_OUT:+TCLF_LOAD_MATRIX_OUT=$out }tools/hil/load_matrix.sh $runs $build" \
  --commit "$(git -C "$top" rev-parse --short HEAD 2>/dev/null || echo unknown)" >"$out"
echo "load_matrix: wrote $out"
