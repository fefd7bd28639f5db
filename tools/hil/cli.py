"""tclf-hil command line."""
import argparse
import glob
import os
import shutil
import sys
import time

from . import report
from . import scenario as scen

TOP = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
BINARIES = {"controller": "tclf-controller", "robot_sim": "tclf-robot-sim",
            "supervisor": "tclf-supervisor"}

HELP = """\
tclf-hil: run HIL bench scenarios against tclf-controller over SocketCAN and judge them from
the bus alone (DBC decoder tools/dbc/tclf_candump_decode.py; never the firmware's codec).

  tclf-hil run SCENARIO.toml... --out DIR [--bin DIR]   run scenarios, write DIR/
  tclf-hil judge DIR/NAME                                re-judge a recorded run (bus.log)
  tclf-hil list [SCENARIO.toml...]                       list scenarios and their assertions

Per run DIR/ holds junit.xml (one testcase per assertion, measured figure and bound in the
message), results.json (every figure), and per scenario DIR/NAME/: bus.log (candump -L, replay
with canplayer -I bus.log), timeline.png, config.toml (the merged controller/sim config),
runner.log and the processes' logs. Exit status: 0 only if every scenario gave its expected
verdict (expect = "pass": every assertion passed; expect = "fail": at least one failed);
1 a verdict differed; 2 usage; 3 a scenario could not run (an error is never a pass).
On vcan0 without kernel CAN: tools/with-vcan tools/tclf-hil run ... Scenario format:
tools/hil/scenario.py and tools/hil/README.md.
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


def cmd_run(args):
    from . import runner
    bins = find_bins(args.bin)
    os.makedirs(args.out, exist_ok=True)
    done = []
    for path in args.scenarios:
        t_begin = time.time()
        try:
            spec = scen.load(path)
        except scen.ScenarioError as e:
            spec = {"name": os.path.splitext(os.path.basename(path))[0],
                    "path": os.path.abspath(path), "expect": "pass"}
            done.append({"spec": spec, "results": [], "error": str(e), "run": None,
                         "duration_s": 0.0, "verdict": "error"})
            print(f"tclf-hil {spec['name']}: ERROR {e}", file=sys.stderr)
            continue
        out = os.path.join(args.out, spec["name"])
        shutil.rmtree(out, ignore_errors=True)
        os.makedirs(out)
        sc = runner.Scenario(spec, out, bins, TOP)
        try:
            run, results, error = sc.run()
        except Exception as e:  # noqa: BLE001  (set-up failed: an error, never a pass)
            run, results, error = None, [], f"{type(e).__name__}: {e}"
        s = {"spec": spec, "results": results, "error": error, "run": run,
             "duration_s": time.time() - t_begin}
        s["verdict"] = report.verdict(spec, results, error)
        if run is not None:
            try:
                report.png(os.path.join(out, "timeline.png"), s)
            except Exception as e:  # noqa: BLE001  (a missing plot is not a verdict)
                print(f"tclf-hil {spec['name']}: no timeline.png ({e})", file=sys.stderr)
        done.append(s)
        summary = ", ".join(f"{r['name']}={'ok' if r['passed'] else 'FAIL'}({r['measured']})"
                            for r in results)
        sc.progress.done(f"tclf-hil {spec['name']}: {s['verdict'].upper()} in "
                         f"{s['duration_s']:.1f} s" + (f" - {error}" if error else "")
                         + (f"\n  {summary}" if summary else ""))
    if any(s["verdict"] == "error" for s in done):
        status = 3
    elif all(s["verdict"] in report.GOOD for s in done):
        status = 0
    else:
        status = 1
    report.junit(os.path.join(args.out, "junit.xml"), done)
    report.write_json(os.path.join(args.out, "results.json"), done, status)
    counts = {}
    for s in done:
        counts[s["verdict"]] = counts.get(s["verdict"], 0) + 1
    print(f"tclf-hil: {len(done)} scenarios: " +
          ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) +
          f"; exit {status}; report {os.path.join(args.out, 'junit.xml')}")
    return status


def cmd_judge(args):
    """Judge a recorded run again from its bus.log and results.json events."""
    import json
    from . import bus as busmod
    from . import checks
    from .constraint import Constraint
    res = json.load(open(os.path.join(os.path.dirname(args.dir.rstrip("/")), "results.json")))
    name = os.path.basename(args.dir.rstrip("/"))
    entry = next(s for s in res["scenarios"] if s["name"] == name)
    spec = scen.load(entry["file"])
    config, _ = scen.build_config(spec, TOP)
    frames = busmod.read_candump_log(os.path.join(args.dir, "bus.log"), busmod.Dbc())
    t0 = entry["t0_epoch"]
    events = entry["events"]
    injected = {(e["id"], e["data"]) for e in events.values() if e.get("action") == "replay"}
    for f in frames:  # only replays can be re-tagged from the log; traffic kinds stay untagged
        f.injected = (f.can_id, f.data.hex()) in injected
    run = checks.Run(frames, events, t0, frames[-1].t if frames else t0, Constraint(config),
                     names=busmod.Dbc().by_name)
    bad = 0
    for a in spec["assert"]:
        r = checks.judge(run, a)
        bad += not r["passed"]
        print(f"{'ok  ' if r['passed'] else 'FAIL'} {r['name']}: {r['message']}")
    return 1 if bad else 0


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
    p = sub.add_parser("judge", help="re-judge a recorded run")
    p.add_argument("dir", metavar="DIR/NAME")
    p = sub.add_parser("list", help="list scenarios")
    p.add_argument("scenarios", nargs="*")
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return 2 if e.code else 0
    return {"run": cmd_run, "judge": cmd_judge, "list": cmd_list}[args.command](args)
