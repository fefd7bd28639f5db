#!/bin/sh
# installed_vcan.sh BUILD_DIR: the amd64 package as a chair gets it. Extracts the tclf .deb
# (BUILD_DIR/package/, made by build_package.sh) into a fresh root and runs the INSTALLED
# tclf-controller with the INSTALLED /etc/tclf/wheelchair.toml on vcan0 (--can vcan0: the
# shipped config says can0, and a notify socket as systemd's), then asks the INSTALLED
# tclf-supervisor for its status: IDLE, no faults, and the FirmwareVersion line (this version, a config fingerprint); READY=1,
# WATCHDOG=1 and (on SIGTERM) STOPPING=1 on the notify socket; SCHED_FIFO on the loop thread
# only; the first telemetry file of --log DIR, with telemetry.csv linking to it. No drives on the
# bus: IDLE needs none. Runs inside tools/with-vcan (label vcan); exit 77 (skipped) without vcan0.
set -eu
build=$1
if ! ip link show vcan0 >/dev/null 2>&1; then
  echo "installed_vcan: no vcan0 here: run inside tools/with-vcan (ctest -L vcan)"
  exit 77
fi
version=$(sed -n 's/^CMAKE_PROJECT_VERSION:STATIC=//p' "$build/CMakeCache.txt")
# The package of this build: made by the ctest package_build (CI runs it beside the vcan stage;
# build_package.sh renames a whole .deb into place); made here when it is missing or older than
# the controller binary.
deb=$(ls "$build"/package/tclf_*_amd64.deb 2>/dev/null || true)
if [ -z "$deb" ] || [ "$build/bin/tclf-controller" -nt "$deb" ]; then
  "$(dirname "$0")/build_package.sh" "$build"
  deb=$(ls "$build"/package/tclf_*_amd64.deb)
fi
root=$(mktemp -d /tmp/tclf-installed.XXXXXX)
controller_pid=
notify_pid=
cleanup() {
  [ -n "$controller_pid" ] && kill -TERM "$controller_pid" 2>/dev/null && wait "$controller_pid" || true
  [ -n "$notify_pid" ] && kill "$notify_pid" 2>/dev/null || true
  rm -rf "$root"
}
trap cleanup EXIT
dpkg-deb -x "$deb" "$root"
echo "installed $(basename "$deb") into $root"

# systemd's notify socket as tclf-controller.service (Type=notify, WatchdogSec=1s) gives it: a
# datagram socket that writes down what it receives.
python3 -c 'import socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind(sys.argv[1])
out = open(sys.argv[2], "w", buffering=1)
while True:
    out.write(s.recv(256).decode() + "\n")' "$root/notify" "$root/notify.log" &
notify_pid=$!
for _ in 1 2 3 4 5 6 7 8 9 10; do [ -S "$root/notify" ] && break; sleep 0.2; done
mkdir "$root/log"
NOTIFY_SOCKET=$root/notify WATCHDOG_USEC=1000000 \
  "$root/usr/bin/tclf-controller" --config "$root/etc/tclf/wheelchair.toml" --can vcan0 \
  --log "$root/log" >"$root/controller.log" 2>&1 &
controller_pid=$!

# Start-up (mlockall, the certificate check) takes seconds in a loaded guest.
status=
for _ in 1 2 3 4 5 6 7 8 9 10; do
  if ! kill -0 "$controller_pid" 2>/dev/null; then
    cat "$root/controller.log"
    echo "installed_vcan: the installed tclf-controller exited" >&2
    exit 1
  fi
  if status=$("$root/usr/bin/tclf-supervisor" --can vcan0 --wait-ms 2000 status 2>&1); then
    break
  fi
done
echo "$status"
fail=0
case $status in
  "state=IDLE faults=none "*) ;;
  *) echo "installed_vcan: the controller is not IDLE without faults" >&2; fail=1 ;;
esac
printf '%s\n' "$status" | grep -Eq "^version=$version git=[^ ]+ config=0x[0-9a-f]{8}$" ||
  { echo "installed_vcan: no FirmwareVersion line version=$version git=... config=0x..." >&2; fail=1; }
# SCHED_FIFO on the loop thread only (policy 1, field 41 of /proc/PID/task/TID/stat); the
# logger and watchdog threads SCHED_OTHER (0). As root in the guest FIFO is granted.
policies=$(for stat in /proc/"$controller_pid"/task/*/stat; do
  sed 's/^.*) //' "$stat" | cut -d' ' -f39
done | sort | uniq -c | tr -s ' ' | tr '\n' ';')
echo "scheduling policies of the controller's threads (count policy;): $policies"
if [ "$(id -u)" = 0 ]; then
  case $policies in
    " "[2-9]" 0; 1 1;") ;;
    *) echo "installed_vcan: expected the loop SCHED_FIFO, every other thread (the logger, the" \
            "watchdog among them) SCHED_OTHER" >&2
       fail=1 ;;
  esac
fi
# READY=1 once, then WATCHDOG=1 (every 250 ms while the cycles meet their deadlines).
sleep 1
echo "notify socket received: $(sort "$root/notify.log" | uniq -c | tr -s ' \n' ' ')"
[ "$(grep -c '^READY=1$' "$root/notify.log")" = 1 ] ||
  { echo "installed_vcan: READY=1 not sent exactly once" >&2; fail=1; }
grep -q '^WATCHDOG=1$' "$root/notify.log" || { echo "installed_vcan: no WATCHDOG=1" >&2; fail=1; }
kill -TERM "$controller_pid"
wait "$controller_pid" || { echo "installed_vcan: the controller's SIGTERM stop did not exit 0" >&2; fail=1; }
controller_pid=
grep -q '^STOPPING=1$' "$root/notify.log" || { echo "installed_vcan: no STOPPING=1 on SIGTERM" >&2; fail=1; }
# --log DIR: the first file of the sequence, with the CSV header, and telemetry.csv linking to it
# (docs/deploy.md, Telemetry files).
telemetry=$(readlink "$root/log/telemetry.csv" || true)
echo "telemetry files: $(ls "$root/log" | tr '\n' ' ')(telemetry.csv -> $telemetry)"
case $telemetry in
  telemetry-000001-[0-9]*T[0-9]*Z.csv) ;;
  *) echo "installed_vcan: telemetry.csv does not link to telemetry-000001-UTCTIME.csv" >&2; fail=1 ;;
esac
head -n1 "$root/log/telemetry.csv" | grep -q '^time_ns,t_s,state,' ||
  { echo "installed_vcan: the telemetry file has no CSV header" >&2; fail=1; }
cat "$root/controller.log"
[ $fail = 0 ] && echo "installed_vcan: OK"
exit $fail
