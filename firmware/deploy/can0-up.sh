#!/bin/sh
# Bring up a CAN interface for tclf: classic CAN at a bitrate, with automatic bus-off recovery
# (restart-ms) so that a bus-off node comes back by itself; the controller then sees the bus
# return, but stays in FAULT until a supervisor fault-reset and a fresh enable.
#   can0-up.sh [IFACE] [BITRATE] [RESTART_MS]      defaults: can0 500000 100
# Needs CAP_NET_ADMIN (root). vcan interfaces have no bitrate: they are just set up.
set -eu
iface=${1:-can0}
bitrate=${2:-500000}
restart_ms=${3:-100}

if ! ip link show "$iface" >/dev/null 2>&1; then
  echo "can0-up: interface $iface does not exist (driver loaded? for a test: modprobe vcan &&" \
       "ip link add dev $iface type vcan)" >&2
  exit 1
fi
if ip -details link show "$iface" | grep -q 'vcan'; then
  ip link set "$iface" up
  exit 0
fi
ip link set "$iface" down
# Larger TX queue than the default 10: a 1 kHz loop sends ~3 frames a cycle.
ip link set "$iface" txqueuelen 128
ip link set "$iface" type can bitrate "$bitrate" restart-ms "$restart_ms" berr-reporting on
ip link set "$iface" up
ip -details -statistics link show "$iface"
