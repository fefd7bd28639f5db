"""Unit tests of tclf-hil's command line (tools/hil/cli.py) without a bus: argument parsing and
exit statuses, the run of a scenario list (fake scenarios), the inconclusive retry, sharding,
and re-judging a recorded run from its bus.log (a synthetic one). From the repository's top:
    /usr/bin/python3 -m unittest discover -s tests/hil -p test_hil_cli.py -v
"""
import argparse
import contextlib
import io
import json
import os
import shutil
import subprocess
import tempfile
import time
import tomllib
import unittest
import unittest.mock
import xml.etree.ElementTree as ET

from tools.hil import bus, cli, report, runner, scenario

DBC = bus.Dbc()


def quiet():
    """stdout and stderr of the command line, captured: (stack, out, err)."""
    stack = contextlib.ExitStack()
    out, err = io.StringIO(), io.StringIO()
    stack.enter_context(unittest.mock.patch("sys.stdout", out))
    stack.enter_context(unittest.mock.patch("sys.stderr", err))
    return stack, out, err


class FakeScenario:
    """What cli.run_one needs of runner.Scenario: run() -> (run, results, error, why)."""

    outcomes = []

    def __init__(self, spec, out, bins, top, interface=None, probe_log=None):
        self.iface = interface or spec["interface"]
        self.progress = runner.Progress(spec["name"], 1.0, stream=io.StringIO())
        self.out = out

    def run(self):
        kind = FakeScenario.outcomes.pop(0)
        r = {"name": "a", "kind": "state_absent", "passed": kind == "pass", "measured": 0,
             "bound": 0, "unit": "", "message": kind, "figures": {},
             "inconclusive": kind == "inconclusive"}
        with open(os.path.join(self.out, "runner.log"), "w") as f:
            f.write(kind)
        return None, [r], None, None


class RunOneTest(unittest.TestCase):
    def run_one(self, outcomes):
        FakeScenario.outcomes = list(outcomes)
        d = tempfile.mkdtemp()
        self.addCleanup(shutil.rmtree, d, True)
        path = os.path.join(d, "x.toml")
        with open(path, "w") as f:
            f.write('[[assert]]\nkind = "g_le_0"\n')
        entry = cli.run_one(path, d, {}, "vcan3", None, make_scenario=FakeScenario,
                            stream=io.StringIO())
        return entry, d

    def test_inconclusive_once_then_the_retry_decides(self):
        entry, d = self.run_one(["inconclusive", "pass"])
        self.assertEqual(entry["verdict"], "pass")
        self.assertEqual(len(entry["attempts"]), 1)
        self.assertEqual(entry["attempts"][0]["verdict"], "inconclusive")
        self.assertTrue(os.path.isdir(os.path.join(d, "x.attempt1")))  # the first kept
        self.assertEqual(entry["interface"], "vcan3")
        with open(os.path.join(d, "x", "summary.json")) as f:
            self.assertEqual(json.load(f)["verdict"], "pass")
        entry, _ = self.run_one(["inconclusive", "fail"])
        self.assertEqual(entry["verdict"], "fail")

    def test_inconclusive_twice_fails(self):
        entry, _ = self.run_one(["inconclusive", "inconclusive"])
        self.assertEqual(entry["verdict"], "fail")
        self.assertIn("inconclusive twice", entry["inconclusive"])
        self.assertNotIn(entry["verdict"], report.GOOD)

    def test_a_conclusive_result_is_not_run_again(self):
        for kind in ("fail", "pass"):
            FakeScenario.outcomes = []
            entry, _ = self.run_one([kind])
            self.assertEqual(entry["verdict"], kind)
            self.assertEqual(entry["attempts"], [])

    def test_junit_has_the_stall_figures_and_the_second_verdict(self):
        entry, d = self.run_one(["inconclusive", "inconclusive"])
        entry["stalls"] = {"probe": {"stalled_ms": 812.5, "max_ms": 410.0, "stalls": 3}}
        path = os.path.join(d, "junit.xml")
        report.junit(path, [entry])
        root = ET.parse(path).getroot()
        props = {p.get("name"): p.get("value") for p in root.iter("property")}
        self.assertEqual(props["stall.probe.max_ms"], "410.0")
        self.assertEqual(props["attempts"], "2")
        self.assertEqual(root.get("failures"), "2")  # the assertion and "conclusive"


class CliTest(unittest.TestCase):
    def test_usage_is_exit_status_2(self):
        stack, out, err = quiet()
        with stack:
            self.assertEqual(cli.main([]), 2)  # no command: the help, and a usage error
            self.assertEqual(cli.main(["--help"]), 0)
            self.assertIn("Exit status: 0 only if every scenario", out.getvalue())
            self.assertEqual(cli.main(["run"]), 2)  # no scenario, no --out
            self.assertEqual(cli.main(["run", "x.toml"]), 2)  # no --out
            self.assertEqual(cli.main(["teleport"]), 2)
            self.assertEqual(cli.main(["run", "x.toml", "--out", "d", "--shards", "two"]), 2)
            self.assertEqual(cli.main(["replay", "log"]), 2)  # no --config, no --out
        self.assertIn("--out", err.getvalue())

    def test_interfaces_and_their_creation(self):
        ns = argparse.Namespace(interfaces=None, shards=3)
        self.assertEqual(cli.interfaces_for(ns), ["vcan0", "vcan1", "vcan2"])
        self.assertEqual(cli.interfaces_for(argparse.Namespace(interfaces="can0,can1",
                                                               shards=1)), ["can0", "can1"])
        self.assertEqual(cli.interfaces_for(argparse.Namespace(interfaces=None, shards=1)),
                         [None])
        have = {"vcan0"}
        calls = []

        def run_cmd(argv, **kw):
            calls.append(argv)
            if argv[:3] == ["ip", "link", "show"]:
                return subprocess.CompletedProcess(argv, 0 if argv[3] in have else 1)
            if argv[:3] == ["ip", "link", "add"]:
                have.add(argv[4])
            return subprocess.CompletedProcess(argv, 0)
        self.assertEqual(cli.ensure_interfaces(["vcan0", "vcan1", None], run_cmd), [])
        self.assertIn("vcan1", have)
        problems = cli.ensure_interfaces(["can7"], run_cmd)
        self.assertEqual(len(problems), 1)

    def test_sharded_run_keeps_the_order_and_uses_every_interface(self):
        d = tempfile.mkdtemp()
        self.addCleanup(shutil.rmtree, d, True)
        paths = []
        for k in range(5):
            p = os.path.join(d, f"s{k}.toml")
            with open(p, "w") as f:
                f.write(f'duration_s = {k + 1}\n[[assert]]\nkind = "g_le_0"\n')
            paths.append(p)
        seen = []

        def fake_run_one(path, out, bins, iface, probe, plots=True, rt_priority=0):
            seen.append(iface)
            time.sleep(0.05)
            spec = scenario.load(path)
            return report.summary({"spec": spec, "results": [], "error": None, "run": None,
                                   "duration_s": 0.0, "verdict": "pass", "interface": iface})
        args = argparse.Namespace(
            scenarios=paths, out=os.path.join(d, "out"), bin=None, shards=2, interfaces=None,
            no_probe=True, rt_priority=0, no_plots=True)
        with unittest.mock.patch.object(cli, "run_one", fake_run_one), \
                unittest.mock.patch.object(cli, "ensure_interfaces", lambda names: []), \
                unittest.mock.patch("sys.stdout", io.StringIO()):
            rc = cli.cmd_run(args)
        self.assertEqual(rc, 0)
        self.assertEqual(set(seen), {"vcan0", "vcan1"})
        with open(os.path.join(d, "out", "results.json")) as f:
            res = json.load(f)
        self.assertEqual([s["name"] for s in res["scenarios"]], [f"s{k}" for k in range(5)])
        self.assertEqual(res["interfaces"], ["vcan0", "vcan1"])


def entry(name, verdict, expect="pass", error=None):
    spec = {"name": name, "path": f"/x/{name}.toml", "expect": expect}
    r = {"name": "a", "kind": "g_le_0", "passed": verdict in ("pass", "xpass"), "measured": 0,
         "bound": 0, "unit": "", "message": verdict, "figures": {}}
    return report.summary({"spec": spec, "results": [] if error else [r], "error": error,
                           "run": None, "duration_s": 1.0, "verdict": verdict})


class ExitStatusTest(unittest.TestCase):
    def finish(self, entries):
        d = tempfile.mkdtemp()
        self.addCleanup(shutil.rmtree, d, True)
        stack, out, _ = quiet()
        with stack:
            status = cli.finish(d, entries, 1.0, [None])
        with open(os.path.join(d, "results.json")) as f:
            self.assertEqual(json.load(f)["exit_status"], status)
        ET.parse(os.path.join(d, "junit.xml"))  # written, well formed
        self.assertIn(f"exit {status}", out.getvalue())
        return status

    def test_0_only_when_every_verdict_is_the_expected_one(self):
        self.assertEqual(self.finish([entry("a", "pass"), entry("b", "xfail", "fail")]), 0)
        # A broken-DUT check that passed (xpass) is as bad as a failed scenario.
        self.assertEqual(self.finish([entry("a", "pass"), entry("b", "xpass", "fail")]), 1)
        self.assertEqual(self.finish([entry("a", "fail"), entry("b", "pass")]), 1)

    def test_3_when_a_scenario_could_not_run_whatever_the_others_did(self):
        self.assertEqual(self.finish([entry("a", "fail"), entry("b", "error", error="boom")]),
                         3)
        self.assertEqual(self.finish([entry("a", "pass"), entry("b", "error", error="boom")]),
                         3)

    def test_run_of_a_scenario_that_does_not_load_is_3_with_its_reason(self):
        d = tempfile.mkdtemp()
        self.addCleanup(shutil.rmtree, d, True)
        bad = os.path.join(d, "typo.toml")
        with open(bad, "w") as f:
            f.write('[[timeline]]\naction = "enable"\nretry = 3\n[[assert]]\nkind = "g_le_0"\n')
        stack, _, err = quiet()
        with stack:
            status = cli.main(["run", bad, os.path.join(d, "missing.toml"), "--out",
                               os.path.join(d, "out"), "--no-probe", "--no-plots"])
        self.assertEqual(status, 3)
        with open(os.path.join(d, "out", "results.json")) as f:
            res = json.load(f)
        self.assertEqual([s["verdict"] for s in res["scenarios"]], ["error", "error"])
        self.assertIn("unknown key 'retry'", res["scenarios"][0]["error"])
        self.assertIn("missing.toml", err.getvalue())

    def test_run_refuses_interfaces_it_cannot_make(self):
        stack, _, err = quiet()
        with stack, unittest.mock.patch.object(cli, "ensure_interfaces",
                                               lambda names: ["can7: no such interface"]):
            self.assertEqual(cli.main(["run", "x.toml", "--out", tempfile.gettempdir(),
                                       "--interfaces", "can7"]), 3)
        self.assertIn("can7", err.getvalue())


def recorded_bus(t0, bad_at=None):
    """2 s of a tracking DUT: DriveCommand at 100 Hz (1 rad/s per wheel; 40 rad/s, outside U,
    at bad_at), ControllerStatus TRACKING at 10 Hz."""
    frames = []
    for k in range(200):
        t = t0 + k * 0.01
        speed = 40.0 if bad_at is not None and abs(t - t0 - bad_at) < 0.005 else 1.0
        cid, data = DBC.encode("DriveCommand", alive_counter=k % 15, enable=1,
                               left_wheel_speed=speed, right_wheel_speed=speed)
        frames.append(bus.Frame(t, cid, data))
        if k % 10 == 0:
            cid, data = DBC.encode("ControllerStatus", alive_counter=(k // 10) % 15,
                                   controller_state=1, challenge=0x1234)
            frames.append(bus.Frame(t + 0.001, cid, data))
    return frames


JUDGED = """
[config]
base = "firmware/deploy/wheelchair.toml"
[[timeline]]
at_s = 0.0
action = "mark"
label = "start_mark"
[[assert]]
kind = "g_le_0"
[[assert]]
kind = "state_reached"
state = "tracking"
after = "start_mark"
within_ms = 500
"""


class JudgeTest(unittest.TestCase):
    """tclf-hil judge DIR/NAME: the recorded bus.log judged again as the runner did."""

    def recorded(self, bad_at=None):
        d = tempfile.mkdtemp()
        self.addCleanup(shutil.rmtree, d, True)
        path = os.path.join(d, "judged.toml")
        with open(path, "w") as f:
            f.write(JUDGED)
        spec = scenario.load(path)
        run_dir = os.path.join(d, "run", "judged")
        os.makedirs(run_dir)
        config, _ = scenario.build_config(spec, cli.TOP)
        with open(os.path.join(run_dir, "config.toml"), "w") as f:
            f.write(scenario.dump_toml(config))
        t0 = 1.7e9
        bus.write_candump_log(os.path.join(run_dir, "bus.log"), recorded_bus(t0, bad_at),
                              "vcan0")
        events = {"start_mark": {"label": "start_mark", "action": "mark", "t": t0,
                                 "t_done": t0}}
        e = report.summary({"spec": spec, "results": [], "error": None, "run": None,
                            "duration_s": 2.0, "verdict": "pass", "interface": "vcan0"})
        e.update(events=events, t0_epoch=t0)
        with open(os.path.join(d, "run", "results.json"), "w") as f:
            json.dump({"scenarios": [e]}, f)
        return run_dir

    def judge(self, run_dir):
        def effective(path, _bins):  # tclf-config-doc --effective, for a config it was given
            with open(path, "rb") as f:
                return tomllib.load(f)
        stack, out, _ = quiet()
        with stack, unittest.mock.patch.object(cli.profiles, "effective_config", effective):
            status = cli.main(["judge", run_dir])
        return status, out.getvalue()

    def test_a_good_run_judged_again_passes(self):
        status, text = self.judge(self.recorded())
        self.assertEqual(status, 0, text)
        self.assertIn("ok   g_le_0", text)
        self.assertIn("ok   state_reached", text)

    def test_a_command_outside_u_in_the_log_fails_the_judgement(self):
        status, text = self.judge(self.recorded(bad_at=1.0))
        self.assertEqual(status, 1, text)
        self.assertIn("FAIL g_le_0", text)
        self.assertIn("ok   state_reached", text)


if __name__ == "__main__":
    unittest.main()


class WithoutTest(unittest.TestCase):
    """run --without F: a build without a feature leaves out the scenarios that need it."""

    def test_a_scenario_that_needs_dds_is_left_out_only_without_dds(self):
        paths = [os.path.join(cli.TOP, "tools/hil/scenarios", n)
                 for n in ("mission.toml", "normal_wheelchair.toml")]
        err = io.StringIO()
        self.assertEqual(cli.without(paths, {"dds"}, stream=err), paths[1:])
        self.assertIn("mission.toml left out: needs TCLF_WITH_DDS", err.getvalue())
        self.assertEqual(cli.without(paths, set(), stream=err), paths)

    def test_an_unknown_need_is_a_scenario_error(self):
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "x.toml")
            with open(path, "w", encoding="utf-8") as f:
                f.write('needs = ["ros3"]\n[[assert]]\nkind = "g_le_0"\n')
            with self.assertRaisesRegex(scenario.ScenarioError, "needs = \\['ros3'\\]"):
                scenario.load(path)
