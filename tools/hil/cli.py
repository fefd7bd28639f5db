"""tclf-hil command line."""
import argparse
import glob
import json
import os
import shutil
import subprocess
import sys
import threading
import time

from . import profiles
from . import report
from .probe import running as probe_running
from . import scenario as scen
from .constraint import Constraint

TOP = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
BINARIES = {"controller": "tclf-controller", "robot_sim": "tclf-robot-sim",
            "supervisor": "tclf-supervisor"}

HELP = """\
tclf-hil: run HIL bench scenarios against tclf-controller over SocketCAN and judge them from
the bus alone (DBC decoder tools/dbc/tclf_candump_decode.py; never the firmware's codec).

  tclf-hil run SCENARIO.toml... --out DIR [--bin DIR]   run scenarios, write DIR/
  tclf-hil judge DIR/NAME                                re-judge a recorded run (bus.log)
  tclf-hil list [SCENARIO.toml...]                       list scenarios and their assertions
  tclf-hil config SCENARIO.toml [-o FILE]                the merged config a scenario runs with
  tclf-hil replay LOG --config FILE --out DIR [...]      replay a recorded log into a controller
                                                         and compare (tclf-hil replay --help)

Per run DIR/ holds junit.xml (one testcase per assertion, measured figure and bound in the
message), results.json (every figure), and per scenario DIR/NAME/: bus.log (candump -L, replay
with canplayer -I bus.log), timeline.png, config.toml (the merged controller/sim config),
runner.log and the processes' logs. Exit status: 0 only if every scenario gave its expected
verdict (expect = "pass": every assertion passed; expect = "fail": at least one failed);
1 a verdict differed; 2 usage; 3 a scenario could not run (an error is never a pass).
On vcan0 without kernel CAN: tools/with-vcan tools/tclf-hil run ... Scenario format:
tools/hil/scenario.py and tools/hil/README.md.
"""

REPLAY_HELP = """\
tclf-hil replay LOG --config FILE --out DIR: feed the drive-side frames of a recorded candump -L
log (every frame whose DBC sender is neither CONTROLLER nor SUPERVISOR: WheelOdometry,
DriveStatus, SimGroundTruth, unknown IDs) with the log's own timing into a controller that the
runner starts on --interface (or an external one); like canplayer, except that after a stall of
this host longer than resync_ms only the latest overdue frame of each ID is sent, not a burst of
all (the commands until stall_settle_ms after it, or after a gap of the controller's commands
longer than dut_gap_ms, are not compared). The log's SupervisorCommand
frames go out at their times, re-signed with the live challenge when they were fresh when
recorded (a stale one stays stale). Then the controller's outputs are compared with the recorded
CONTROLLER frames on log time (the median offset of the fed frames as seen again on the bus):
  commands        both ways: each command has a counterpart within +-time_ms with the same
                  enable bit and per-wheel difference <= command_radps; <= unmatched_fraction
                  without one; commands within settle_ms of a recorded state change skipped
  state_sequence  the same sequence of ControllerStatus states
  transitions     each state change within transition_ms of the recorded one
  fault_bits      the same ControllerStatus flags seen set
  e2e_valid, g_le_0, feed   the replayed frames are E2E-valid and in U; the feed reached the
                  bus and at most stalled_fraction of the window was lost to stalls
Tolerances: built-in bench defaults (command_radps 0.1, time_ms 15, transition_ms 120,
unmatched_fraction 0, settle_ms 30, skip_ms 100, resync_ms 20, stall_settle_ms 200,
dut_gap_ms 30, stalled_fraction 0.05), then --tolerances FILE
([replay] table, e.g. tools/hil/replay_guest.toml), then the options. Only the span of the feed
is compared, from skip_ms after its first frame. Writes DIR/junit.xml (one testcase per
comparison), DIR/results.json (every figure), DIR/NAME/{bus.log, feed.log (what was fed, for
canplayer -I), timeline.png, config.toml, dut.log, runner.log}.
Exit status: 0 every comparison passed, 1 one failed, 3 the replay could not run, 2 usage.
Tie-in with the deterministic SIL (tests/hil/replay_sil.sh, the ctest hil_replay):
  tclf-hil config tools/hil/scenarios/normal_wheelchair.toml -o C.toml
  tclf-sil --config C.toml --out D --duration 8 --candump D/sil.log
  tools/with-vcan tools/tclf-hil replay D/sil.log --config C.toml --out D/replay \\
      --tolerances tools/hil/replay_guest.toml
"""


def find_bins(bin_dir):
    dirs = [bin_dir] if bin_dir else []
    if os.environ.get("TCLF_HIL_BIN"):
        dirs.append(os.environ["TCLF_HIL_BIN"])
    dirs += [os.path.join(TOP, "build", d, "bin") for d in ("ci", "release")]
    for d in dirs:  # one build for all three, when one has them all
        if all(os.access(os.path.join(d, n), os.X_OK) for n in BINARIES.values()):
            return {k: os.path.abspath(os.path.join(d, n)) for k, n in BINARIES.items()}
    bins = {}
    for key, name in BINARIES.items():
        for d in dirs:
            p = os.path.join(d, name)
            if os.access(p, os.X_OK):
                bins[key] = os.path.abspath(p)
                break
        else:
            bins[key] = shutil.which(name) or name
    return bins


def _error_entry(path, text, spec=None):
    spec = spec or {"name": os.path.splitext(os.path.basename(path))[0],
                    "path": os.path.abspath(path), "expect": "pass"}
    return report.summary({"spec": spec, "results": [], "error": text, "run": None,
                           "duration_s": 0.0, "verdict": "error"})


def _attempt(spec, out, bins, interface, probe_log, make_scenario, plots=True,
             rt_priority=0):
    from . import stalls as stallmod
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    t_begin = time.monotonic()
    sc = make_scenario(spec, out, bins, TOP, interface=interface, probe_log=probe_log)
    sc.rt_priority = rt_priority
    try:
        run, results, error, why = sc.run()
    except Exception as e:  # noqa: BLE001  (set-up failed: an error, never a pass)
        run, results, error, why = None, [], f"{type(e).__name__}: {e}", None
    s = {"spec": spec, "results": results, "error": error, "run": run,
         "duration_s": time.monotonic() - t_begin, "interface": sc.iface}
    s["verdict"] = report.verdict(spec, results, error, why)
    if s["verdict"] == "inconclusive":
        s["inconclusive"] = why or "; ".join(
            f"{r['name']}: {r['message']}" for r in results if r.get("inconclusive"))
    if run is not None:
        silent = stallmod.Stalls(stallmod.bus_silences(run.frames, run.dut_ids), "bus")
        s["stalls"] = {"bus": silent.figures(run.t_start, run.t_end)}
        if run.stalls.source == "probe":
            s["stalls"]["probe"] = run.stalls.figures(run.t_start, run.t_end)
    if run is not None and plots:
        try:
            report.png(os.path.join(out, "timeline.png"), s)
        except Exception as e:  # noqa: BLE001  (a missing plot is not a verdict)
            print(f"tclf-hil {spec['name']}: no timeline.png ({e})", file=sys.stderr)
    return s, sc


def _stall_line(entry):
    st = entry.get("stalls") or {}
    probe = st.get("probe") or st.get("bus") or {}
    if not probe:
        return ""
    return (f"; stalls ({probe.get('source')}): {probe.get('stalled_ms')} ms in "
            f"{probe.get('stalls')}, longest {probe.get('max_ms')} ms")


def run_one(path, out_root, bins, interface=None, probe_log=None, make_scenario=None,
            stream=None, plots=True, rt_priority=0):
    """One scenario, and once more when the first run was inconclusive (a measured stall of the
    host explains its failure); a second inconclusive run fails. Writes OUT/NAME/summary.json
    and returns it (report.summary). The first attempt of a repeated one stays in
    OUT/NAME.attempt1."""
    if make_scenario is None:
        from .runner import Scenario as make_scenario
    stream = stream or sys.stderr  # at the call: sys.stderr may have been replaced since
    try:
        spec = scen.load(path)
    except scen.ScenarioError as e:
        print(f"tclf-hil {os.path.basename(path)}: ERROR {e}", file=stream)
        return _error_entry(path, str(e))
    out = os.path.join(out_root, spec["name"])
    attempts = []
    while True:
        s, sc = _attempt(spec, out, bins, interface, probe_log, make_scenario, plots,
                         rt_priority)
        if s["verdict"] != "inconclusive" or attempts:
            break
        attempts.append(report.summary(s))
        print(f"tclf-hil {spec['name']}: INCONCLUSIVE ({s['inconclusive']}); once more",
              file=stream)
        first = out + ".attempt1"
        shutil.rmtree(first, ignore_errors=True)
        os.rename(out, first)
    if s["verdict"] == "inconclusive":  # twice: no evidence either way is a failure
        s["verdict"] = "fail"
        s["inconclusive"] = f"inconclusive twice: {s['inconclusive']}"
    s["attempts"] = attempts
    entry = report.summary(s)
    with open(os.path.join(out, "summary.json"), "w", encoding="utf-8") as f:
        json.dump(entry, f, indent=2)
    results = s["results"]
    line = ", ".join(f"{r['name']}={'ok' if r['passed'] else ('INCONCLUSIVE' if r.get('inconclusive') else 'FAIL')}"
                     f"({r['measured']})" for r in results)
    sc.progress.done(f"tclf-hil {spec['name']}: {s['verdict'].upper()} in "
                     f"{s['duration_s']:.1f} s on {sc.iface}"
                     + (" (attempt 2; the first was inconclusive)" if attempts else "")
                     + (f" - {s['error']}" if s["error"] else "") + _stall_line(entry)
                     + (f"\n  {line}" if line else ""))
    return entry


def interfaces_for(args):
    """The interfaces to shard over: --interfaces, or vcan0..vcan{N-1} for --shards N, or
    [None] (each scenario's own interface)."""
    if args.interfaces:
        return [i for i in args.interfaces.split(",") if i]
    if args.shards > 1:
        return [f"vcan{k}" for k in range(args.shards)]
    return [None]


def ensure_interfaces(names, run_cmd=subprocess.run):
    """Each interface exists and is up; a missing vcanN is created (the guest's PID 1 makes
    them, tools/uml/init.sh; a host with CAN gets them here). Returns the problems."""
    problems = []
    for name in names:
        if name is None:
            continue
        if run_cmd(["ip", "link", "show", name], capture_output=True).returncode != 0:
            if not name.startswith("vcan") or run_cmd(
                    ["ip", "link", "add", "dev", name, "type", "vcan"],
                    capture_output=True).returncode != 0:
                problems.append(f"{name}: no such interface, and it cannot be added")
                continue
        run_cmd(["ip", "link", "set", name, "up"], capture_output=True)
    return problems


def probe_priority(paths):
    """The DUT's SCHED_FIFO priority ([loop] rt_priority of the first scenario's config)."""
    for path in paths:
        try:
            config, _ = scen.build_config(scen.load(path), TOP)
        except (scen.ScenarioError, OSError):
            continue
        return int(config.get("loop", {}).get("rt_priority", 80))
    return 80


def _shard_worker(queue, lock, iface, args, bins, probe_log, entries):
    """Runs scenarios from the queue on one interface until it is empty (a thread per shard:
    in a one-CPU guest, threads cost less than a Python process per scenario, and a scenario's
    own processes, files and sockets are its Scenario's)."""
    while True:
        with lock:
            if not queue:
                return
            path = queue.pop(0)
        try:
            entry = run_one(path, args.out, bins, iface, probe_log, plots=False,
                            rt_priority=args.rt_priority)
        except Exception as e:  # noqa: BLE001  (a runner bug is an error, never a pass)
            entry = _error_entry(path, f"{type(e).__name__}: {e}")
        with lock:
            entries[path] = entry


def without(paths, features, stream=None):
    """The scenarios that need none of `features` (the build lacks them); says which it left
    out. A scenario that does not load stays in: it is reported as an error."""
    kept = []
    for path in paths:
        try:
            needs = [n for n in scen.load(path)["needs"] if n in features]
        except scen.ScenarioError:
            needs = []
        if needs:
            print(f"tclf-hil: {os.path.basename(path)} left out: needs "
                  f"{', '.join(scen.FEATURES[n] for n in needs)}, which this build lacks",
                  file=stream or sys.stderr)
        else:
            kept.append(path)
    return kept


def cmd_run(args):
    bins = find_bins(args.bin)
    args.scenarios = without(args.scenarios, set(getattr(args, "without", None) or ()))
    os.makedirs(args.out, exist_ok=True)
    ifaces = interfaces_for(args)
    problems = ensure_interfaces(ifaces)
    if problems:
        print("tclf-hil: " + "; ".join(problems), file=sys.stderr)
        return 3
    t_begin = time.monotonic()
    entries = {}
    probe_path = os.path.join(args.out, "probe.log")
    with probe_running(probe_path, probe_priority(args.scenarios), not args.no_probe) as probe:
        # Longest first, to whichever interface is free: the shards end close together.
        def length(p):
            try:
                return -float(scen.load(p)["duration_s"])
            except scen.ScenarioError:
                return 0.0
        queue = sorted(args.scenarios, key=length) if len(ifaces) > 1 else list(args.scenarios)
        lock = threading.Lock()
        workers = [threading.Thread(target=_shard_worker,
                                    args=(queue, lock, i, args, bins, probe, entries))
                   for i in ifaces]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
    done = [entries[p] for p in args.scenarios]
    status = finish(args.out, done, time.monotonic() - t_begin, ifaces)
    if not args.no_plots:  # at the end: nothing else runs then
        draw(args.out, [e for e in done if e.get("frames")], bins)
    return status


def finish(out, done, wall_s, ifaces):
    """Exit status, junit.xml and results.json of a run; the summary line."""
    if any(e["verdict"] == "error" for e in done):
        status = 3
    elif all(e["verdict"] in report.GOOD for e in done):
        status = 0
    else:
        status = 1
    report.junit(os.path.join(out, "junit.xml"), done)
    report.write_json(os.path.join(out, "results.json"), done, status,
                      wall_s=round(wall_s, 1), interfaces=[i for i in ifaces if i])
    counts = {}
    for e in done:
        counts[e["verdict"]] = counts.get(e["verdict"], 0) + 1
    retried = sum(1 for e in done if e.get("attempts"))
    print(f"tclf-hil: {len(done)} scenarios in {wall_s:.1f} s on "
          f"{', '.join(i for i in ifaces if i) or 'their own interfaces'}: " +
          ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) +
          (f" ({retried} run twice: inconclusive once)" if retried else "") +
          f"; exit {status}; report {os.path.join(out, 'junit.xml')}")
    return status


def recorded_run(d, entry, bins):
    """(spec, checks.Run) of a recorded scenario run DIR/NAME from its bus.log, its entry of
    DIR/results.json and DIR/probe.log, as the runner judged it."""
    from . import bus as busmod
    from . import runner
    from . import stalls as stallmod
    spec = scen.load(entry["file"])
    decoder = busmod.Dbc()
    frames = busmod.read_candump_log(os.path.join(d, "bus.log"), decoder)
    injected = {(e["id"], e["data"]) for e in entry["events"].values()
                if e.get("action") == "replay"}
    for f in frames:  # only replays can be re-tagged from the log; traffic kinds stay untagged
        f.injected = (f.can_id, f.data.hex()) in injected
    sc = runner.Scenario(spec, d, bins, TOP, interface=entry.get("interface"))
    sc.config_path = os.path.join(d, "config.toml")
    config, _ = scen.build_config(spec, TOP)
    profiles.apply(spec, config)
    sc.layout = profiles.setup(spec, config, sc.config_path, sc.bins)
    effective = profiles.effective_config(sc.config_path, sc.bins)
    sc.effective, sc.config = effective, config  # for the bounds they give (drives_stop)
    sc.timeouts = runner.timeouts_of(effective, sc.layout.profile, config)
    judged = effective
    if "constraint_from" in spec:
        judged, _ = scen.build_config({"config": {"base": spec["constraint_from"]},
                                       "interface": sc.iface}, TOP)
    sc.constraint = Constraint(judged)
    sc.events, sc.t_start = entry["events"], entry["t0_epoch"]
    stalls = stallmod.read_probe(os.path.join(os.path.dirname(d), "probe.log"))
    return spec, sc._run(frames, frames[-1].t if frames else sc.t_start, stalls)


def _results_of(d):
    with open(os.path.join(os.path.dirname(d), "results.json"), encoding="utf-8") as f:
        res = json.load(f)
    name = os.path.basename(d)
    return next(s for s in res["scenarios"] if s["name"] == name)


def cmd_judge(args):
    """Judge a recorded run again from its bus.log, its events in results.json and the probe's
    log of that run."""
    d = args.dir.rstrip("/")
    spec, run = recorded_run(d, _results_of(d), find_bins(getattr(args, "bin", None)))
    bad = 0
    for a in spec["assert"]:
        r = profiles.judge(run, a)
        bad += not r["passed"]
        tag = "ok  " if r["passed"] else ("INCONCLUSIVE" if r.get("inconclusive") else "FAIL")
        print(f"{tag} {r['name']}: {r['message']}")
    return 1 if bad else 0


def cmd_plot(args):
    """The timeline.png of every scenario of a run (DIR/results.json), drawn from the recorded
    bus: `run --no-plots` leaves them to this, e.g. on the host after a guest's run."""
    with open(os.path.join(args.dir, "results.json"), encoding="utf-8") as f:
        res = json.load(f)
    return draw(args.dir, res["scenarios"], find_bins(getattr(args, "bin", None)))


def draw(out, entries, bins):
    """Each entry's timeline.png from its recorded run; 1 when one could not be drawn."""
    bad = 0
    for entry in entries:
        d = os.path.join(out, entry["name"])
        if not os.path.exists(os.path.join(d, "bus.log")):
            continue
        try:
            spec, run = recorded_run(d, entry, bins)
            t0 = entry["t0_epoch"]
            results = [dict(r, window=(t0 + r["window_s"][0], t0 + r["window_s"][1])
                            if r.get("window_s") and None not in r["window_s"] else None)
                       for r in entry["assertions"]]
            report.png(os.path.join(d, "timeline.png"),
                       {"spec": spec, "run": run, "results": results,
                        "verdict": entry["verdict"], "error": entry["error"]})
        except Exception as e:  # noqa: BLE001  (a missing plot is not a verdict)
            bad += 1
            print(f"tclf-hil plot {entry['name']}: no timeline.png ({type(e).__name__}: {e})",
                  file=sys.stderr)
    return 1 if bad else 0


def cmd_replay(args):
    from . import replay
    return replay.run_replay(args, find_bins(args.bin), TOP)


def cmd_config(args):
    """The merged controller/sim config of a scenario (what `run` gives the processes)."""
    spec = scen.load(args.scenario)
    config, _ = scen.build_config(spec, TOP)
    text = scen.dump_toml(config)
    if args.output:
        with open(args.output, "w", encoding="utf-8") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    return 0


def cmd_list(args):
    paths = args.scenarios or sorted(glob.glob(os.path.join(TOP, "tools/hil/scenarios/[!_]*.toml")))
    for p in paths:
        s = scen.load(p)
        print(f"{s['name']:28s} expect={s['expect']:4s} {s['duration_s']:5.1f} s  "
              + ", ".join(a["name"] for a in s["assert"]))
    return 0


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(HELP, end="")
        return 0 if argv else 2
    parser = argparse.ArgumentParser(prog="tclf-hil", description=HELP,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run scenarios")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO.toml")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--bin", metavar="DIR", help="where tclf-controller, tclf-robot-sim and "
                   "tclf-supervisor are (default: $TCLF_HIL_BIN, build/{ci,release}/bin, "
                   "PATH)")
    p.add_argument("--shards", type=int, default=1, metavar="N",
                   help="run N scenarios at once, on vcan0..vcan{N-1} (each scenario's "
                   "interface is replaced by its shard's; default 1: one after another on "
                   "each scenario's own interface)")
    p.add_argument("--interfaces", metavar="A,B,...", help="shard over these interfaces")
    p.add_argument("--rt-priority", type=int, default=95, metavar="N",
                   help="play each timeline SCHED_FIFO N when permitted (its thread, candump "
                   "and tclf-supervisor; default %(default)s: above the DUT's 80 and the sim's "
                   "90; set-up and judging run SCHED_OTHER; 0: all SCHED_OTHER)")
    p.add_argument("--without", action="append", default=[], choices=sorted(scen.FEATURES),
                   help="leave out the scenarios that need this (a build without it)")
    p.add_argument("--no-plots", action="store_true",
                   help="no timeline.png (draw them later with tclf-hil plot DIR, e.g. outside "
                   "a slow guest)")
    p.add_argument("--no-probe", action="store_true",
                   help="do not run the stall probe (no stall is then measured: verdicts judge "
                   "the bus's silences only)")
    p = sub.add_parser("plot", help="draw the timeline.png of a recorded run")
    p.add_argument("dir", metavar="DIR")
    p.add_argument("--bin", metavar="DIR")
    p = sub.add_parser("judge", help="re-judge a recorded run")
    p.add_argument("dir", metavar="DIR/NAME")
    p = sub.add_parser("replay", help="replay a recorded candump -L log into a controller",
                       description=REPLAY_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", metavar="LOG", help="candump -L log (a tclf-hil bus.log, a field "
                   "log, or tclf-sil --candump FILE)")
    p.add_argument("--config", required=True, metavar="FILE",
                   help="the controller's config, as in the recorded run")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--name", help="report name (default: the log's file name)")
    p.add_argument("--interface", default="vcan0", metavar="IFACE")
    p.add_argument("--dut", default="{controller} --config {config} --can {iface}",
                   metavar="CMD", help="the controller's command line, or \"external\" "
                   "(default: %(default)s)")
    p.add_argument("--bin", metavar="DIR", help="where tclf-controller is (as for run)")
    p.add_argument("--tolerances", metavar="FILE.toml",
                   help="[replay] table of tolerances (e.g. tools/hil/replay_guest.toml)")
    p.add_argument("--command-radps", type=float, help="per-wheel command tolerance")
    p.add_argument("--time-ms", type=float, help="time window to match a command in")
    p.add_argument("--transition-ms", type=float, help="state change time tolerance")
    p.add_argument("--unmatched-fraction", type=float,
                   help="share of recorded commands allowed without a replayed one")
    p.add_argument("--from-s", type=float, help="replay from this time of the log (s after "
                   "its first frame)")
    p.add_argument("--to-s", type=float, help="... to this one")
    p.add_argument("--ready-s", type=float, default=10.0,
                   help="wait this long for the DUT's first ControllerStatus")
    p = sub.add_parser("config", help="write a scenario's merged config")
    p.add_argument("scenario", metavar="SCENARIO.toml")
    p.add_argument("-o", "--output", metavar="FILE", help="default: stdout")
    p = sub.add_parser("list", help="list scenarios")
    p.add_argument("scenarios", nargs="*")
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return 2 if e.code else 0
    return {"run": cmd_run, "judge": cmd_judge, "plot": cmd_plot, "list": cmd_list,
            "replay": cmd_replay, "config": cmd_config}[args.command](args)
