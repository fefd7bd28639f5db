# The guest's half of a tclf-hil scenario in the emulated aarch64 machine (busybox sh, run as
# cmd.sh by tools/qemu/init-aarch64 in the run folder). The host's tools/qemu/aarch64_hil.py
# plan wrote config.toml, plan.env and timeline.sh here, and bin/ holds the programs under
# test. This records the bus (candump -L, kernel receive timestamps), starts tclf-robot-sim and
# tclf-controller on the scenario's config, plays the timeline with tclf-supervisor, and writes
# for the host's judge: bus.log, events.txt (one line per action: label action t t_done exit,
# epoch seconds of the guest's clock, the clock of the bus.log timestamps), run.txt (t0, t_end)
# and each program's log; with plan.env ros2_cs > 0, it then runs tclf-controller briefly with
# [ros2] mode = "on" (ros2.txt, dut-ros2.log). Exit status 0: every step of the scenario ran as
# planned and both programs lived to its end; otherwise guest.error says why (never a pass: the
# judge then fails).
set -u
# shellcheck source=/dev/null  # written by aarch64_hil.py plan
. ./plan.env
: "${iface:?plan.env}" "${duration_cs:?plan.env}" "${sim_rt_priority:?plan.env}"
bin=./bin
rm -f guest.error events.txt run.txt bus.log ros2.txt

# Epoch time with sub-second digits: busybox date has no %N, stat shows a file's mtime in ns
# (tmpfs: the coarse clock, one jiffy, 4 ms at HZ=250).
epoch() {
  : >/tmp/.now
  # shellcheck disable=SC2046  # split on purpose: seconds, date, time
  set -- $(stat -c '%Y %y' /tmp/.now)
  now=$1.${3#*.}
}
# Centiseconds since boot into $cs, without a fork (/proc/uptime has two decimals).
uptime_cs() {
  read -r up _ </proc/uptime
  f=${up#*.}
  cs=$((${up%.*} * 100 + ${f#0}))
}
fail() {
  echo "$*" >guest.error
  echo "tclf aarch64 guest: $*"
}
alive() {
  kill -0 "$dut" 2>/dev/null || { fail "tclf-controller exited early (dut.log)"; return 1; }
  kill -0 "$sim" 2>/dev/null || { fail "tclf-robot-sim exited early (sim.log)"; return 1; }
}
wait_cs() {  # until $1 centiseconds since boot, the programs alive
  while :; do
    alive || return 1
    uptime_cs
    [ "$cs" -lt "$1" ] || return 0
    sleep 0.02
  done
}

# step INDEX LABEL ACTION at|after|now BASE_INDEX WHEN_CS TRIES WANT REQUIRED RETRY_S [ARG]
# (written by aarch64_hil.py plan from the scenario's [[timeline]], the runner's semantics:
# at_s from the start, delay_s after an earlier action's start or from now; enable retries 5
# times.)
# shellcheck disable=SC2317  # called from timeline.sh
step() {
  i=$1 label=$2 action=$3 kind=$4 base=$5 when=$6 tries=$7 want=$8 required=$9 retry=${10}
  arg=${11:-}
  case "$kind" in
    at) target=$((t0_cs + when)) ;;
    now) uptime_cs && target=$((cs + when)) ;;
    *) eval "target=\$((start_$base + when))" ;;
  esac
  wait_cs "$target" || return 1
  uptime_cs
  eval "start_$i=$cs"
  epoch
  t=$now
  rc=none
  case "$action" in
    enable | disable | estop | reset | select)
      n=0
      while [ "$n" -lt "$tries" ]; do
        n=$((n + 1))
        # shellcheck disable=SC2086  # $arg: the trajectory index of select, or nothing
        "$bin/tclf-supervisor" --can "$iface" --state-file /tmp/supervisor.counter \
          --wait-ms 2000 "$action" $arg >>supervisor.log 2>&1
        rc=$?
        echo "supervisor $action attempt $n: exit $rc" >>supervisor.log
        [ "$rc" = "$want" ] && break
        sleep "$retry"
      done ;;
    sleep | mark) rc=0 ;;
    *) fail "timeline action $action cannot run in the guest"; return 1 ;;
  esac
  epoch
  echo "$label $action $t $now $rc" >>events.txt
  if [ "$rc" != "$want" ] && [ "$required" = 1 ]; then
    fail "tclf-supervisor $action ($label): exit $rc after $tries tries (wanted $want)"
    return 1
  fi
}

candump -L "$iface" >/tmp/bus.log &
rec=$!
"$bin/tclf-config-doc" --effective config.toml >effective.toml 2>config-doc.log ||
  fail "tclf-config-doc --effective config.toml failed (config-doc.log)"
sleep 0.2
"$bin/tclf-robot-sim" --config config.toml --can "$iface" --rt-priority "$sim_rt_priority" \
  >sim.log 2>&1 &
sim=$!
"$bin/tclf-controller" --config config.toml --can "$iface" >dut.log 2>&1 &
dut=$!
epoch
t0=$now
uptime_cs
t0_cs=$cs
status=0
# shellcheck source=/dev/null  # written by aarch64_hil.py plan
if [ ! -e guest.error ] && . ./timeline.sh && wait_cs $((t0_cs + duration_cs)); then
  :
else
  status=3
fi
epoch
echo "$t0 $now" >run.txt
# The controller first, as tools/hil/runner.py stops them: SIGTERM is its controlled stop (ramp
# to zero, exit 0 unless it ends in FAULT), which needs the drive's odometry until it exits.
kill -CONT "$dut" "$sim" 2>/dev/null
kill -TERM "$dut" 2>/dev/null
wait "$dut"
echo "tclf-controller exited with $?" >>run.txt
kill -TERM "$sim" 2>/dev/null
wait "$sim"
echo "tclf-robot-sim exited with $?" >>run.txt
sleep 0.1
kill -INT "$rec"
wait "$rec"
cp /tmp/bus.log bus.log
echo "tclf aarch64 guest: $(wc -l <bus.log) frames recorded, $(wc -l <events.txt 2>/dev/null || echo 0) actions"

# plan.env ros2_cs > 0: tclf-controller once more, on config-ros2.toml ([ros2] mode = "on"), beside
# a fresh tclf-robot-sim: once it is running (its "running on" line comes after the participant
# started; under TCG on a loaded host that took up to 30 s), ros2_cs centiseconds more,
# then its controlled stop. Its DDS participant is on the guest's loopback (the transport's
# built-in Cyclone DDS configuration: no multicast, no CYCLONEDDS_URI here). ros2.txt: how it
# ended; dut-ros2.log: what it printed (the host checks the transport's statistics there).
if [ "${ros2_cs:-0}" -gt 0 ]; then
  "$bin/tclf-robot-sim" --config config-ros2.toml --can "$iface" \
    --rt-priority "$sim_rt_priority" >sim-ros2.log 2>&1 &
  sim=$!
  "$bin/tclf-controller" --config config-ros2.toml --can "$iface" >dut-ros2.log 2>&1 &
  dut=$!
  uptime_cs
  start_cs=$cs
  end_cs=$((cs + 6000))  # the start-up's bound, 60 s
  running=0
  while uptime_cs && [ "$cs" -lt "$end_cs" ]; do
    kill -0 "$dut" 2>/dev/null || { echo "tclf-controller (ros2 on) exited early" >>ros2.txt; break; }
    if [ "$running" = 0 ] && grep -q 'running on' dut-ros2.log; then
      running=1
      echo "tclf-controller (ros2 on) running after $((cs - start_cs)) cs" >>ros2.txt
      end_cs=$((cs + ros2_cs))
    fi
    sleep 0.1
  done
  [ "$running" = 1 ] || echo "tclf-controller (ros2 on) not running after 60 s" >>ros2.txt
  kill -TERM "$dut" 2>/dev/null
  wait "$dut"
  echo "tclf-controller (ros2 on) exited with $?" >>ros2.txt
  kill -TERM "$sim" 2>/dev/null
  wait "$sim"
  echo "tclf aarch64 guest: $(tr '\n' ';' <ros2.txt)"
fi
exit "$status"
