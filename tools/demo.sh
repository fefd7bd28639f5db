#!/usr/bin/env bash
# tools/demo.sh [--out DIR] [--vcan]
# The main demo of tclf. As root on a fresh Debian 12 it first installs the packages it misses,
# then builds what it needs (preset "release", only the needed targets) and runs, lock-step and
# deterministic, the SIL scenarios
#   paper       firmware/deploy/paper.toml: the paper's circle (99) with the ball ‖u‖ ≤ 6 (85)
#   wheelchair  firmware/deploy/wheelchair.toml: a lemniscate inside the asymmetric speed limits
#               ∩ the per-wheel speed limit, starting off the path
#   wheelchair_limits  firmware/deploy/wheelchair_limits.toml: the same chair on a fast eight from
#               0.7 m off the path, where the limits bind (max G near 0)
# and wheelchair once more per servo-drive profile ([drive] profile):
#   wheelchair_cia402  the controller speaks CANopen CiA 402 to two simulated CiA 402 drives
#   wheelchair_odrive  the controller speaks ODrive CANSimple to two simulated ODrive axes
#               (the simulated drives are written from the standards, apart from the firmware);
#               the constraint is checked on the setpoints as those drives decoded them from the
#               frames sent, in their units (0x60FF target velocity in rpm, Input_Vel in turn/s),
#               turned into wheel speeds; the tclf row is the wheelchair run (DriveCommand frames)
# and, with run-time references sent by the scenario's scripted client ([sil],
# docs/sil-scenarios.md):
#   mission     firmware/deploy/mission.toml: three legs appended while moving, one request
#               outside the envelope E refused while the current leg runs on, and a cancel that
#               stops the chair along the path; also DIR/mission_map.png (the map, the legs, the
#               refused request, the chair) and DIR/mission_requests.csv (each answer)
# For each it writes DIR/<name>.csv, DIR/<name>.json, DIR/<name>_{trajectory,error,inputs}.png,
# and DIR/summary.json for all; then prints a one-screen summary with one row per drive profile.
#   --vcan  also runs tclf-controller and tclf-robot-sim as two real processes in real time over a
#           vcan0 (tools/with-vcan: user-mode Linux where the kernel has no CAN), records the bus
#           with candump -L, and decodes it with the DBC (tools/dbc/tclf_candump_decode.py) into
#           DIR/vcan/: bus.log, bus_decoded.txt, vcan_summary.json.
# Default DIR: out/demo.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"

out=out/demo
vcan=0
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=${2:?--out needs a directory}; shift 2 ;;
    --vcan) vcan=1; shift ;;
    -h|--help) sed -n '2,${/^#/!q;s/^# \{0,1\}//;p}' "$0"; exit 0 ;;  # the comment block above
    *) echo "tools/demo.sh: unknown option $1 (use --out DIR, --vcan)" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"
out=$(cd "$out" && pwd)

# shellcheck source=tools/lib/deps.sh
source tools/lib/deps.sh
packages=("${TCLF_BUILD_PACKAGES[@]}")
[ "$vcan" = 1 ] && packages+=(can-utils user-mode-linux kmod iproute2)
tclf_ensure_packages "${packages[@]}"

# Debian's python3 has python3-matplotlib; a python3 earlier on PATH (pyenv, venv) may not.
py=python3
[ -x /usr/bin/python3 ] && py=/usr/bin/python3

build=build/release
targets=(tclf_sil_tool)
[ "$vcan" = 1 ] && targets+=(tclf_controller tclf_robot_sim_tool tclf_supervisor_tool)
if [ ! -f "$build/CMakeCache.txt" ]; then
  echo "tclf demo: configuring (cmake --preset release)"
  cmake --preset release >/dev/null
fi
echo "tclf demo: building ${targets[*]}"
cmake --build "$build" --target "${targets[@]}" -j2 >/dev/null

find_bin() {
  local path
  for path in "$build/bin/$1" $(find "$build" -name "$1" -type f -perm -u+x 2>/dev/null); do
    [ -x "$path" ] && { echo "$path"; return 0; }
  done
  echo "tclf demo: $1 was not built (look in $build)" >&2
  return 1
}
sil=$(find_bin tclf-sil)

scenarios=(paper wheelchair wheelchair_limits localized)
for name in "${scenarios[@]}"; do
  echo "tclf demo: SIL scenario $name"
  "$sil" --config "firmware/deploy/$name.toml" --out "$out" --scenario "$name" --quiet
  MPLBACKEND=Agg "$py" tools/plots/demo_plots.py "$out" "$name"
done
# The same wheelchair scenario per servo-drive profile (tclf is the run above).
profiles=(cia402 odrive)
for profile in "${profiles[@]}"; do
  echo "tclf demo: SIL scenario wheelchair, drive profile $profile"
  "$sil" --config firmware/deploy/wheelchair.toml --out "$out" --scenario "wheelchair_$profile" \
    --drive-profile "$profile" --quiet
  MPLBACKEND=Agg "$py" tools/plots/demo_plots.py "$out" "wheelchair_$profile"
done
# Run-time references: the scenario's [[sil.request]] tables, sent to ReferenceService.
reference_scenarios=(mission)
for name in "${reference_scenarios[@]}"; do
  echo "tclf demo: SIL scenario $name (run-time references)"
  "$sil" --config "firmware/deploy/$name.toml" --out "$out" --scenario "$name" --quiet
  MPLBACKEND=Agg "$py" tools/plots/demo_plots.py "$out" "$name" "firmware/deploy/$name.toml"
done

if [ "$vcan" = 1 ]; then
  controller=$(find_bin tclf-controller)
  robot_sim=$(find_bin tclf-robot-sim)
  supervisor=$(find_bin tclf-supervisor)
  vdir="$out/vcan"
  rm -rf "$vdir"
  mkdir -p "$vdir"
  # Same scenario as the SIL one, with timeouts loosened for user-mode Linux, whose timing is
  # functional but not real-time (a 30 ms odometry timeout trips on scheduling hiccups there).
  # The simulated drive runs SCHED_FIFO above the controller: a real drive is its own hardware,
  # and on one guest CPU a late controller at priority 80 would otherwise starve it.
  sed -e 's/^odometry_ms = .*/odometry_ms = 150/' -e 's/^odometry_fault_ms = .*/odometry_fault_ms = 400/' \
      -e 's/^drive_status_ms = .*/drive_status_ms = 400/' -e 's/^overruns_to_fault = .*/overruns_to_fault = 1000/' \
      -e 's/^interface = .*/interface = "vcan0"/' \
      firmware/deploy/wheelchair.toml >"$vdir/wheelchair-vcan.toml"
  echo 'watchdog_ms = 500' >>"$vdir/wheelchair-vcan.toml"  # [sim] is the last table
  duration=$(awk -F= '/^duration_s/ {gsub(/ /, "", $2); print $2; exit}' "$vdir/wheelchair-vcan.toml")
  cat >"$vdir/run.sh" <<RUN
set -u
cd "$vdir"
stdbuf -oL candump -L vcan0 >bus.log &
dump=\$!
sleep 0.3
"$top/$robot_sim" --config wheelchair-vcan.toml --can vcan0 --rt-priority 90 >robot_sim.log 2>&1 &
sim=\$!
"$top/$controller" --config wheelchair-vcan.toml --can vcan0 >controller.log 2>&1 &
ctl=\$!
sleep 2
# Enable; again if it was refused (the guest's timing may leave odometry stale for a moment).
# The last ControllerStatus (0x200), decoded with the DBC, says whether it is tracking.
for attempt in 1 2 3 4 5; do
  "$top/$supervisor" --can vcan0 --state-file supervisor.counter enable
  sleep 1
  grep ' 200#' bus.log | tail -n 1 | "$py" "$top/tools/dbc/tclf_candump_decode.py" |
    grep -Eq ' controller_state=tracking( |\$)' && break
done
sleep $(awk -v d="$duration" 'BEGIN {print d + 4}')
kill -TERM \$ctl; sleep 0.5; kill -TERM \$sim; sleep 0.2; kill -TERM \$dump
wait
echo done
RUN
  echo "tclf demo: vcan0 run (real time, ~$(awk -v d="$duration" 'BEGIN {print int(d + 7)}') s, in user-mode Linux if the kernel has no CAN)"
  tools/with-vcan bash "$vdir/run.sh" >"$vdir/with-vcan.log" 2>&1 || {
    echo "tclf demo: the vcan0 run failed; see $vdir/with-vcan.log" >&2
    exit 1
  }
  # The whole bus as text, and the summary, both decoded with the DBC (firmware/protocol/tclf.dbc)
  # by tools/dbc/tclf_candump_decode.py, the decoder tools/hil uses too.
  "$py" tools/dbc/tclf_candump_decode.py <"$vdir/bus.log" >"$vdir/bus_decoded.txt"
  "$py" - "$vdir" <<'PY'
import json, math, sys
sys.path.insert(0, "tools/dbc")
import tclf_candump_decode as dbc
vdir = sys.argv[1]
messages = dbc.parse_dbc(dbc.DEFAULT_DBC)
cmds, errs, states = [], [], []
for line in open(f"{vdir}/bus.log"):
    frame = dbc.parse_candump_line(line)
    if frame is None or not line.startswith("("):
        continue
    _, can_id, data = frame
    name, status, _ = dbc.decode(messages, can_id, data)
    if status != "ok":  # unknown id, wrong length, CRC or alive counter
        continue
    t = float(line.split()[0].strip("()"))
    v = {s["name"]: value for s, _, value in dbc.signal_values(messages[can_id], data)}
    if name == "DriveCommand":
        cmds.append((t, v["left_wheel_speed"], v["right_wheel_speed"], v["enable"] == "enable"))
    elif name == "TelemetryError":
        e = (v["e1"], v["e2"], v["e3"])
        if not any(isinstance(x, str) for x in e):  # "not_available"
            errs.append((t, math.sqrt(sum(x * x for x in e))))
    elif name == "ControllerStatus":
        state = v["controller_state"]
        states.append((t, state.upper() if isinstance(state, str) else "?"))
tracking = [t for t, s in states if s == "TRACKING"]
summary = {
    "command_frames": len(cmds),
    "max_abs_wheel_radps": max((max(abs(l), abs(r)) for _, l, r, _ in cmds), default=0.0),
    "tracking_s": (tracking[-1] - tracking[0]) if tracking else 0.0,
    "final_state": states[-1][1] if states else "none",
}
if tracking:
    late = [e for t, e in errs if tracking[-1] - 1.0 <= t <= tracking[-1]]
    early = [e for t, e in errs if tracking[0] <= t <= tracking[0] + 1.0]
    summary["initial_error_norm"] = sum(early) / len(early) if early else None
    summary["final_error_norm"] = sum(late) / len(late) if late else None
json.dump(summary, open(f"{vdir}/vcan_summary.json", "w"), indent=2)
PY
fi

"$py" - "$out" "$vcan" "${scenarios[@]}" "${reference_scenarios[@]}" -- tclf "${profiles[@]}" <<'PY'
import json, os, sys
out, vcan = sys.argv[1], sys.argv[2] == "1"
split = sys.argv.index("--")
names, profile_names = sys.argv[3:split], sys.argv[split + 1:]
scenarios = {n: json.load(open(os.path.join(out, f"{n}.json"))) for n in names}
# The wheelchair scenario per drive profile: tclf is the wheelchair run itself.
profile_runs = {p: "wheelchair" if p == "tclf" else f"wheelchair_{p}" for p in profile_names}
profiles = {p: json.load(open(os.path.join(out, f"{run}.json"))) for p, run in profile_runs.items()}
keys = ["cycles", "max_constraint_value", "near_boundary_cycles", "violating_cycles", "iae_error_norm",
        "final_error_norm", "final_true_error_norm", "late_mean_position_error_m",
        "max_wakeup_latency_us", "overruns", "final_state"]
summary = {"scenarios": {n: {k: s[k] for k in keys} for n, s in scenarios.items()}}
profile_keys = ["cycles", "command_frames", "max_constraint_value", "near_boundary_cycles",
                "violating_cycles", "drive_over_limit", "iae_error_norm", "final_error_norm",
                "late_mean_position_error_m", "final_state"]
summary["drive_profiles"] = {p: dict({k: s[k] for k in profile_keys}, scenario=profile_runs[p])
                             for p, s in profiles.items()}
if vcan:
    summary["vcan"] = json.load(open(os.path.join(out, "vcan", "vcan_summary.json")))
json.dump(summary, open(os.path.join(out, "summary.json"), "w"), indent=2)

def fmt(v):
    return f"{v:.4g}" if isinstance(v, float) else str(v)

print()
print("tclf demo — SIL, lock-step, the firmware's ControlLoop against the simulated wheelchair")
print(f"{'':27}" + "".join(f"{n:>18}" for n in names))
for k in keys:
    print(f"{k:27}" + "".join(f"{fmt(scenarios[n][k]):>18}" for n in names))
# What each profile's G is computed on: the frames actually sent, decoded in that profile's units.
checked_on = {"tclf": "DriveCommand, wheel rad/s", "cia402": "RPDO1 0x60FF, motor rpm",
              "odrive": "Set_Input_Vel, turn/s"}
print()
print("wheelchair per drive profile — G on every setpoint as decoded from the frames sent")
columns = [("checked on", 26), ("commands", 9), ("max G", 9), ("G>-0.02", 8), ("violating", 10),
           ("IAE", 7), ("final ‖e‖", 10), ("late err m", 11), ("final", 6)]
print(f"{'profile':8}" + "".join(f"{c:>{w}}" for c, w in columns))
for p, s in profiles.items():
    row = [checked_on.get(p, "?"), s["command_frames"], s["max_constraint_value"],
           s["near_boundary_cycles"], s["violating_cycles"], s["iae_error_norm"],
           s["final_error_norm"], s["late_mean_position_error_m"], s["final_state"]]
    print(f"{p:8}" + "".join(f"{fmt(v):>{w}}" for v, (_, w) in zip(row, columns)))
print()
# Scripted run-time references: one line per scenario with the answers, refusals by reason.
for n, s in scenarios.items():
    if "requests" not in s:
        continue
    answers = s["requests"]
    summary["scenarios"][n]["requests"] = answers
    accepted = [a for a in answers if a["accepted"]]
    refused = ", ".join(f"#{a['sequence']} {a['reason']}" for a in answers if not a["accepted"])
    print(f"{n}: {len(accepted)} of {len(answers)} requests accepted "
          f"({', '.join(a['mode'] for a in accepted)}); refused: {refused or 'none'}")
json.dump(summary, open(os.path.join(out, "summary.json"), "w"), indent=2)
runs = list(scenarios.values()) + list(profiles.values())
ok = all(s["violating_cycles"] == 0 and s["final_state"] == "IDLE" for s in runs) and all(
    s["command_frames"] > 0 for s in profiles.values())
print()
print("constraint held on every command sent (G <= 0), all back to IDLE: " + ("yes" if ok else "NO"))
if vcan:
    v = summary["vcan"]
    print(f"vcan0 (real time, two processes): {v['command_frames']} command frames, "
          f"max |wheel| {v['max_abs_wheel_radps']:.3f} rad/s, tracked {v['tracking_s']:.1f} s, "
          f"error {fmt(v.get('initial_error_norm'))} -> {fmt(v.get('final_error_norm'))}, "
          f"final {v['final_state']}")
print(f"files: {out}/summary.json, <scenario>.csv, <scenario>_{{trajectory,error,inputs}}.png, "
      f"mission_map.png")
sys.exit(0 if ok else 1)
PY
