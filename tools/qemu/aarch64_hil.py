#!/usr/bin/python3
"""A tclf-hil scenario whose bus is inside an emulated machine: plan it for the guest, judge
the guest's log on the host with the HIL checks (tools/hil).

  aarch64_hil.py plan SCENARIO.toml RUN_DIR [--ros2-start-s S]
                                                config.toml, plan.env, timeline.sh for
                                                tools/qemu/hil-guest.sh (the guest's half);
                                                with --ros2-start-s also config-ros2.toml, the
                                                same config with [ros2] mode = "on", which the
                                                guest runs after the scenario until S s after
                                                its start-up
  aarch64_hil.py judge SCENARIO.toml RUN_DIR --out DIR
                                                judge RUN_DIR/bus.log (candump -L) with the
                                                scenario's assertions

The guest plays the scenario's [[timeline]] (tclf-supervisor actions, sleep, mark) with
busybox sh, as tools/hil/runner.py would on a bench, and records the bus with candump -L; there
is no Python in it. The judge uses only the public functions of tools/hil: scenario.load,
scenario.build_config, scenario.dump_toml, profiles.apply, profiles.Layout, profiles.adapt,
profiles.judge, bus.Dbc, bus.read_candump_log, checks.Run, constraint.Constraint, report.verdict,
report.junit, report.write_json, report.png. U is judged with the effective config (every
default filled in) that the guest's own tclf-config-doc --effective printed, as the runner
does with the host's.

judge writes DIR/junit.xml, DIR/results.json and DIR/NAME/{bus.log, timeline.png, ...} like
tclf-hil run (so `tools/tclf-hil judge DIR/NAME` judges it again), and exits 0 only when every assertion passed and nothing was left out: the guest
ran the whole timeline (exit status 0, no guest.error), every supervisor action's frame is on
the bus, and the log holds E2E-valid commands. 1 an assertion failed, 3 the run is no evidence.
"""
import argparse
import os
import shutil
import sys
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
TOP = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(TOP, "tools"))
sys.path.insert(0, TOP)  # tools.dbc, which tools/hil imports as a package of the repository
from hil import bus as busmod  # noqa: E402
from hil import checks, profiles, report  # noqa: E402
from hil import scenario as scen  # noqa: E402
from hil.constraint import Constraint  # noqa: E402

GUEST_ACTIONS = {"enable", "disable", "estop", "reset", "select", "sleep", "mark"}
SUPERVISOR = {1: "enable", 2: "disable", 3: "estop", 4: "reset", 5: "select"}
SIM_RT_PRIORITY = 90  # as tools/hil/runner.py starts tclf-robot-sim


class PlanError(Exception):
    pass


def plan(spec, run_dir, ros2_start_s=None):
    """Write the merged config and the guest's timeline (the runner's semantics); with
    ros2_start_s, also the config of the guest's run with the ROS 2 transport on."""
    index = {}
    lines = ["# written by tools/qemu/aarch64_hil.py plan from " + os.path.relpath(spec["path"], TOP)]
    for i, st in enumerate(spec["timeline"]):
        action = st["action"]
        if action not in GUEST_ACTIONS:
            raise PlanError(f"timeline[{i}] action = {action!r}: the guest plays only "
                            f"{', '.join(sorted(GUEST_ACTIONS))}")
        if "at_s" in st:
            kind, base, when = "at", "-", round(float(st["at_s"]) * 100)
        elif "after" in st:
            if st["after"] not in index:
                raise PlanError(f"timeline[{i}] after = {st['after']!r}: no earlier action")
            kind, base = "after", str(index[st["after"]])
            when = round(float(st.get("delay_s", 0.0)) * 100)
        else:  # delay_s from now (the end of the previous action), as the runner does
            kind, base, when = "now", "-", round(float(st.get("delay_s", 0.0)) * 100)
        tries = int(st.get("retries", 5 if action == "enable" else 1))
        want = int(st.get("expect_exit", 0))
        required = 1 if st.get("required", True) else 0
        arg = str(int(st["index"])) if action == "select" else ""
        label = st["label"]
        if not label.replace("_", "").replace("#", "").isalnum():
            raise PlanError(f"timeline[{i}] label = {label!r}: letters, digits, _ only")
        index[label] = i
        argv = [str(x) for x in (i, label, action, kind, base, when, tries, want, required,
                                 float(st.get("retry_s", 0.5)), arg) if x != ""]
        lines.append(f"step {' '.join(argv)} || return 1")
        if action == "sleep":
            lines.append(f"wait_cs $((start_{i} + {round(float(st.get('seconds', 1.0)) * 100)}))"
                         " || return 1")
    lines.append("return 0")
    config, _ = scen.build_config(spec, TOP)
    profiles.apply(spec, config)
    with open(os.path.join(run_dir, "config.toml"), "w", encoding="utf-8") as f:
        f.write(scen.dump_toml(config))
    with open(os.path.join(run_dir, "timeline.sh"), "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    ros2_cs = 0
    if ros2_start_s is not None:
        ros2_cs = round(float(ros2_start_s) * 100)
        if ros2_cs <= 0:
            raise PlanError(f"--ros2-start-s {ros2_start_s}: must be more than 0")
        config.setdefault("ros2", {})["mode"] = "on"
        with open(os.path.join(run_dir, "config-ros2.toml"), "w", encoding="utf-8") as f:
            f.write(scen.dump_toml(config))
    with open(os.path.join(run_dir, "plan.env"), "w", encoding="utf-8") as f:
        f.write(f"iface={spec['interface']}\nduration_cs={round(float(spec['duration_s']) * 100)}"
                f"\nsim_rt_priority={SIM_RT_PRIORITY}\nros2_cs={ros2_cs}\n")


def read_events(path):
    events = {}
    with open(path, encoding="ascii") as f:
        for line in f:
            label, action, t, t_done, rc = line.split()
            events[label] = {"label": label, "action": action, "t": float(t),
                             "t_done": float(t_done), "exit": None if rc == "none" else int(rc)}
    return events


def bus_times(events, frames):
    """Each supervisor action where the bus saw it: its last SupervisorCommand frame (the
    attempt that counted) between its start and end, as tools/hil/runner.py does."""
    missing = []
    for ev in events.values():
        if ev["action"] not in SUPERVISOR.values():
            continue
        for f in frames:
            if (f.can_id == 0x180 and f.e2e == "ok" and ev["t"] - 0.01 <= f.t <= ev["t_done"] + 0.1
                    and SUPERVISOR.get(f.signals.get("raw_action")) == ev["action"]):
                ev["bus_t"] = f.t
        if "bus_t" not in ev:
            missing.append(ev["label"])
    return missing


def read_text(path):
    with open(path, encoding="utf-8") as f:
        return f.read().strip()


def judge(spec, run_dir):
    """(results, error, run): the scenario's assertions over the guest's bus.log."""
    error = None

    def note(msg):
        nonlocal error
        error = msg if error is None else f"{error}; {msg}"

    status_path = os.path.join(run_dir, "status")
    status = read_text(status_path) if os.path.exists(status_path) else None
    if status is None:
        note("the guest never finished the run (no status; see console.log)")
    elif status != "0":
        note(f"the guest's run exited with {status}")
    if os.path.exists(os.path.join(run_dir, "guest.error")):
        note("guest: " + read_text(os.path.join(run_dir, "guest.error")))
    absent = [name for name in ("bus.log", "events.txt", "run.txt", "effective.toml")
              if not os.path.exists(os.path.join(run_dir, name))]
    if absent:
        note(f"the guest wrote no {', '.join(absent)}")
        return [], error, None
    with open(os.path.join(run_dir, "effective.toml"), "rb") as f:
        effective = tomllib.load(f)
    decoder = busmod.Dbc()
    frames = busmod.read_candump_log(os.path.join(run_dir, "bus.log"), decoder)
    events = read_events(os.path.join(run_dir, "events.txt"))
    planned = [st["label"] for st in spec["timeline"]]
    if [e for e in planned if e not in events]:
        note(f"actions never run: {', '.join(e for e in planned if e not in events)}")
    missing = bus_times(events, frames)
    if missing:
        note(f"no SupervisorCommand frame of {', '.join(missing)} on the bus")
    with open(os.path.join(run_dir, "run.txt"), encoding="ascii") as f:
        t0, t_end = (float(x) for x in f.readline().split())
    run = checks.Run(frames, events, t0, t_end, Constraint(effective), names=decoder.by_name)
    drive = effective.get("drive", {"profile": "tclf"})
    if drive.get("profile", "tclf") != profiles.profile_of(spec, effective):
        note(f"the guest's effective config says [drive] profile = {drive.get('profile')!r}")
    profiles.adapt(run, profiles.Layout(drive))
    results = [profiles.judge(run, a) for a in spec["assert"]]
    if not run.commands:
        note("no E2E-valid DriveCommand on the bus: the DUT never ran")
    return results, error, run


def cmd_judge(args):
    spec = scen.load(args.scenario)
    out = os.path.join(args.out, spec["name"])
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    try:
        results, error, run = judge(spec, args.run_dir)
    except Exception as e:  # noqa: BLE001  (a judging problem is an error, never a pass)
        results, error, run = [], f"{type(e).__name__}: {e}", None
    for name in ("bus.log", "config.toml", "effective.toml", "events.txt", "run.txt", "dut.log",
                 "sim.log", "supervisor.log", "console.log", "output", "setup.log"):
        src = os.path.join(args.run_dir, name)
        if os.path.exists(src):
            shutil.copy(src, os.path.join(out, name))
    s = {"spec": spec, "results": results, "error": error, "run": run,
         "duration_s": (run.t_end - run.t_start) if run else 0.0}
    s["verdict"] = report.verdict(spec, results, error)
    if run is not None and not args.no_plot:
        try:
            report.png(os.path.join(out, "timeline.png"), s)
        except Exception as e:  # noqa: BLE001  (a missing plot is not a verdict)
            print(f"aarch64_hil: no timeline.png ({e})", file=sys.stderr)
    status = 3 if s["verdict"] == "error" else (0 if s["verdict"] in report.GOOD else 1)
    record = report.summary(s)
    report.junit(os.path.join(args.out, "junit.xml"), [record])
    report.write_json(os.path.join(args.out, "results.json"), [record], status)
    for r in results:
        print(f"  {'ok  ' if r['passed'] else 'FAIL'} {r['name']}: {r['message']}")
    print(f"aarch64_hil {spec['name']}: {s['verdict'].upper()}"
          + (f" - {error}" if error else "")
          + f" ({sum(r['passed'] for r in results)} of {len(results)} assertions passed; "
          f"{len(run.frames) if run else 0} frames; report {os.path.join(args.out, 'junit.xml')})")
    return status


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    q = sub.add_parser("plan", help="write config.toml, plan.env and timeline.sh into RUN_DIR")
    q.add_argument("scenario", metavar="SCENARIO.toml")
    q.add_argument("run_dir", metavar="RUN_DIR")
    q.add_argument("--ros2-start-s", type=float, metavar="S",
                   help="after the scenario, run tclf-controller with [ros2] mode = \"on\" "
                        "until S s after its start-up (config-ros2.toml)")
    q = sub.add_parser("judge", help="judge RUN_DIR/bus.log with the scenario's assertions")
    q.add_argument("scenario", metavar="SCENARIO.toml")
    q.add_argument("run_dir", metavar="RUN_DIR")
    q.add_argument("--out", required=True, metavar="DIR")
    q.add_argument("--no-plot", action="store_true", help="no timeline.png")
    args = p.parse_args(argv)
    if args.command == "plan":
        try:
            plan(scen.load(args.scenario), args.run_dir, args.ros2_start_s)
        except (scen.ScenarioError, PlanError, profiles.ProfileError, OSError) as e:
            print(f"aarch64_hil plan: {e}", file=sys.stderr)
            return 2
        return 0
    return cmd_judge(args)


if __name__ == "__main__":
    sys.exit(main())
