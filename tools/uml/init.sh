#!/bin/sh
# PID 1 of the user-mode-Linux guest that tools/with-vcan boots. The guest's root file system is
# this machine's / (hostfs), so the command runs on the same files, and its result is written next
# to it. PID 1 must never exit (the guest kernel would panic): every path ends in poweroff -f.
# The kernel passes tclf_run=<dir> (and tclf_vcans=N, the number of vcan interfaces) from its
# command line as environment variables; <dir> holds cmd.sh (written by tools/with-vcan) and
# receives started, output, status and setup.log.
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
run="${tclf_run:-}"

finish() {
  sync
  poweroff -f
  sleep 60  # poweroff -f does not return; never fall off the end of PID 1
}

[ -n "$run" ] && [ -d "$run" ] || { echo "tclf uml init: no tclf_run=<dir> on the kernel command line"; finish; }

setup() {
  mount -t proc proc /proc || return 1
  mount -t sysfs sys /sys || return 1
  mount -t tmpfs tmpfs /dev/shm 2>/dev/null || true
  modules=/usr/lib/uml/modules/$(uname -r)/kernel
  [ -d "$modules" ] || modules=/usr/lib/uml/modules/$(ls /usr/lib/uml/modules | head -n1)/kernel
  # vcan needs can-dev; can-raw needs can.
  for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
    insmod "$modules/$m" || { echo "insmod $modules/$m failed"; return 1; }
  done
  # Optional: queueing disciplines the TX-queue-full tests use (tc ... tbf); absent is fine.
  for m in net/sched/sch_tbf.ko; do
    [ -f "$modules/$m" ] && insmod "$modules/$m" 2>/dev/null
  done
  # vcan0..vcan{N-1}: tclf_vcans=N on the kernel command line (tools/with-vcan, TCLF_VCAN_COUNT);
  # the HIL scenarios run sharded over them (tools/tclf-hil run --shards N).
  n=${tclf_vcans:-1}
  i=0
  while [ "$i" -lt "$n" ]; do
    ip link add dev "vcan$i" type vcan || return 1
    ip link set up "vcan$i" || return 1
    i=$((i + 1))
  done
  # The loopback interface, as QEMU's init brings it up: DDS on the guest's own loopback
  # (tclf-controller with [ros2] mode = "on", tclf-nav; the HIL scenario mission).
  ip link set lo up || return 1
  hostname tclf-uml 2>/dev/null || true
  return 0
}

if setup >"$run/setup.log" 2>&1; then
  # Output goes to the file and to the console (the host's stdout) as it comes.
  # "started" tells tools/with-vcan that this way gave a vcan0 and CMD ran: it is not retried.
  status_file="$run/status.part"
  : >"$run/started"
  { /bin/bash "$run/cmd.sh" </dev/null 2>&1; echo $? >"$status_file"; } | tee "$run/output"
  mv "$status_file" "$run/status"
else
  cat "$run/setup.log"
  echo 125 >"$run/status"
fi
finish
