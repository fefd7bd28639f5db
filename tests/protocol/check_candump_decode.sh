#!/usr/bin/env bash
# Decodes the frames of `tclf-protocol-doc --sample-log` with tools/dbc/tclf_candump_decode.py
# (a DBC reader independent of the C++ codec) and checks CRC and a few known values.
# usage: check_candump_decode.sh <tclf-protocol-doc> <repo root>
set -euo pipefail
doc=$1
top=$2
out=$("$doc" --sample-log | /usr/bin/python3 "$top/tools/dbc/tclf_candump_decode.py" \
        "$top/firmware/protocol/tclf.dbc" --strict)
echo "$out"
expect() {
  grep -qF -- "$1" <<<"$out" || { echo "missing in decoded output: $1" >&2; exit 1; }
}
expect "WheelOdometry [ok] crc="
expect "alive_counter=14 left_ticks=16777000 ticks right_ticks=4096 ticks"
expect "drive_state=enabled fault_overcurrent=0 fault_overtemperature=0 fault_encoder=1"
expect "enable=enable left_wheel_speed=1.234 rad/s right_wheel_speed=-12.6 rad/s"
expect "action=select_trajectory trajectory_index=3 challenge=0"
expect "action=enable trajectory_index=0 challenge=48879"
expect "controller_state=tracking"
expect "fault_estop=1"
expect "e2e_error_count=7 overrun_count=1 dropped_log_count=0 challenge=48879"
expect "e1=0.25 m e2=-1.5 m e3=0.1234 rad"
expect "mu=0.5 V=19.52 G=-32"
expect "x=3 m y=-2 m theta=1.0472 rad"
expect "FirmwareVersion [ok] crc=132 alive_counter=8 page=firmware version_major=1 version_minor=2 version_patch=3"
expect "alive_counter=9 page=git git_known=known git_dirty=1 git_hash=4111986913"
expect "alive_counter=10 page=config config_hash=2309737967"
expect "page=progress runtime_active=runtime staged=0 last_refused=1 last_refusal=replace_too_far progress=12.34 s remaining=saturated"
expect "page=request runtime_active=runtime staged=0 last_refused=1 last_refusal=replace_too_far last_sequence=70000"
expect "alive_counter=13 page=trajectory runtime_active=runtime staged=0 last_refused=1 last_refusal=replace_too_far active_id=12648430"
expect "page=localization runtime_active=runtime staged=0 last_refused=1 last_refusal=replace_too_far loc_accepted=1000 loc_refused=7 loc_refused_in_row=3 loc_last_refusal=too_old"
[ "$(grep -c '\[ok\]' <<<"$out")" -eq 16 ] || { echo "not every frame decoded [ok]" >&2; exit 1; }
