"""Unit tests of tools/qemu/aarch64_hil.py (the plan for the emulated aarch64 machine and the
host's judge of its bus log), on synthetic run folders: no guest, no CAN.
    /usr/bin/python3 -m unittest discover -s tests/qemu -v
A healthy run of tools/qemu/aarch64_estop.toml passes; each defect of the DUT makes the verdict
FAIL (exit 1), and a run that left something out is an error (exit 3), never a pass."""
import contextlib
import io
import json
import os
import shutil
import sys
import tempfile
import tomllib
import unittest

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(TOP, "tools"))
sys.path.insert(0, os.path.join(TOP, "tools", "qemu"))
import aarch64_hil  # noqa: E402
from hil import bus, scenario  # noqa: E402

SCENARIO = os.path.join(TOP, "tools", "qemu", "aarch64_estop.toml")
DBC = bus.Dbc()
T0 = 1798000000.0
# The healthy timeline (epoch s): label, action, start, end, the SupervisorCommand's bus time.
EVENTS = [("enable", "enable", 1.5, 2.0, 1.6), ("tracking", "mark", 2.0, 2.0, None),
          ("estop", "estop", 12.0, 12.3, 12.1), ("reset", "reset", 14.3, 14.6, 14.4),
          ("re_enable", "enable", 15.6, 16.0, 15.7)]
T_END = 22.0
ACTIONS = {"enable": 1, "estop": 3, "reset": 4}


def state_at(t):
    """IDLE, TRACKING from the enable, FAULT from the e-stop, IDLE from the reset, TRACKING."""
    if t < 1.62:
        return 0
    if t < 12.11:
        return 1
    if t < 14.41:
        return 3
    return 0 if t < 15.72 else 1


class RunDir:
    """A run folder as tools/qemu/hil-guest.sh leaves it, with a synthetic bus."""

    def __init__(self, root, estop_ignored=False, silent_after_estop=False, drop_event=None,
                 drop_frame=None, status="0"):
        self.path = root
        os.makedirs(root, exist_ok=True)
        counters, lines = {}, []

        def add(t, name, **values):
            c = counters.get(name, 0)
            counters[name] = (c + 1) % 15
            cid, data = DBC.encode(name, alive_counter=c, **values)
            lines.append((T0 + t, bus.Frame(T0 + t, cid, data).candump("vcan0")))

        k = 0
        while k * 0.01 < T_END:
            t = k * 0.01
            s = state_at(t)
            in_estop = 12.11 <= t < 14.41
            quiet = silent_after_estop and in_estop
            moving = s == 1 or (estop_ignored and in_estop)
            if not quiet:
                add(t, "DriveCommand", enable=1 if s == 1 else 0,
                    left_wheel_speed=2.0 if moving else 0.0,
                    right_wheel_speed=2.5 if moving else 0.0)
                e = 0.4 if t < 7.0 else 0.05
                add(t + 0.003, "TelemetryError", e1=e, e2=0.0, e3=0.0)
                if k % 10 == 0:
                    add(t + 0.001, "ControllerStatus", controller_state=s,
                        fault_estop=1 if s == 3 else 0)
            add(t + 0.005, "WheelOdometry", left_ticks=k, right_ticks=k)
            k += 1
        with open(os.path.join(root, "events.txt"), "w") as f:
            for label, action, t, t_done, bus_t in EVENTS:
                if label == drop_event:
                    continue
                f.write(f"{label} {action} {T0 + t:.6f} {T0 + t_done:.6f} 0\n")
                if bus_t is not None and label != drop_frame:
                    add(bus_t, "SupervisorCommand", action=ACTIONS[action])
        lines.sort()
        with open(os.path.join(root, "bus.log"), "w") as f:
            f.write("".join(line + "\n" for _, line in lines))
        with open(os.path.join(root, "run.txt"), "w") as f:
            f.write(f"{T0:.6f} {T0 + T_END:.6f}\ntclf-controller exited with 0\n")
        spec = scenario.load(SCENARIO)
        config, _ = scenario.build_config(spec, TOP)
        with open(os.path.join(root, "effective.toml"), "w") as f:
            f.write(scenario.dump_toml(config))
        with open(os.path.join(root, "status"), "w") as f:
            f.write(status + "\n")


class JudgeTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="tclf-aarch64-hil-")
        self.addCleanup(shutil.rmtree, self.tmp)

    def judge(self, **defects):
        run = RunDir(os.path.join(self.tmp, "run"), **defects)
        out = os.path.join(self.tmp, "out")
        with contextlib.redirect_stdout(io.StringIO()) as text:
            rc = aarch64_hil.main(["judge", SCENARIO, run.path, "--out", out, "--no-plot"])
        with open(os.path.join(out, "results.json")) as f:
            s = json.load(f)["scenarios"][0]
        return rc, {a["name"]: a["passed"] for a in s["assertions"]}, s, text.getvalue()

    def test_healthy_run_passes_every_assertion(self):
        rc, verdicts, s, text = self.judge()
        self.assertEqual(rc, 0, text)
        self.assertEqual(s["verdict"], "pass")
        self.assertEqual(len(verdicts), len(scenario.load(SCENARIO)["assert"]))
        self.assertTrue(all(verdicts.values()), verdicts)
        # Each action sits where its SupervisorCommand was seen on the bus.
        self.assertAlmostEqual(s["events"]["estop"]["bus_t"], T0 + 12.1, places=3)

    def test_estop_not_obeyed_fails(self):
        rc, verdicts, _, _ = self.judge(estop_ignored=True)
        self.assertEqual(rc, 1)
        self.assertFalse(verdicts["zero_command_after_estop"])

    def test_silence_after_estop_is_no_zero_command(self):
        rc, verdicts, _, _ = self.judge(silent_after_estop=True)
        self.assertEqual(rc, 1)
        self.assertFalse(verdicts["zero_commands_sent_after_estop"])
        self.assertFalse(verdicts["zero_command_after_estop"])

    def test_left_out_action_is_an_error(self):
        rc, _, s, _ = self.judge(drop_event="reset")
        self.assertEqual(rc, 3)
        self.assertIn("actions never run: reset", s["error"])

    def test_action_not_seen_on_the_bus_is_an_error(self):
        rc, _, s, _ = self.judge(drop_frame="estop")
        self.assertEqual(rc, 3)
        self.assertIn("no SupervisorCommand frame of estop", s["error"])

    def test_guest_failure_is_an_error(self):
        rc, _, s, _ = self.judge(status="3")
        self.assertEqual(rc, 3)
        self.assertIn("exited with 3", s["error"])

    def test_no_log_is_an_error(self):
        run = RunDir(os.path.join(self.tmp, "run"))
        os.remove(os.path.join(run.path, "bus.log"))
        os.remove(os.path.join(run.path, "status"))
        out = os.path.join(self.tmp, "out")
        with contextlib.redirect_stdout(io.StringIO()):
            rc = aarch64_hil.main(["judge", SCENARIO, run.path, "--out", out, "--no-plot"])
        self.assertEqual(rc, 3)


class PlanTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="tclf-aarch64-plan-")
        self.addCleanup(shutil.rmtree, self.tmp)

    def test_timeline_of_the_scenario(self):
        self.assertEqual(aarch64_hil.main(["plan", SCENARIO, self.tmp]), 0)
        with open(os.path.join(self.tmp, "timeline.sh")) as f:
            steps = [line.split() for line in f if line.startswith("step ")]
        # enable at 1.5 s; the mark right after it returned; e-stop 10 s after the mark.
        self.assertEqual(steps[0][1:7], ["0", "enable", "enable", "at", "-", "150"])
        self.assertEqual(steps[1][1:7], ["1", "tracking", "mark", "now", "-", "0"])
        self.assertEqual(steps[2][1:7], ["2", "estop", "estop", "after", "1", "1000"])
        self.assertEqual(steps[0][7], "5")  # enable: 5 tries, as the runner
        with open(os.path.join(self.tmp, "plan.env")) as f:
            self.assertIn("duration_cs=2200", f.read())
        self.assertTrue(os.path.exists(os.path.join(self.tmp, "config.toml")))

    def test_ros2_start_config_turns_the_transport_on(self):
        self.assertEqual(aarch64_hil.main(["plan", SCENARIO, self.tmp, "--ros2-start-s", "3"]), 0)
        with open(os.path.join(self.tmp, "config-ros2.toml"), "rb") as f:
            ros2 = tomllib.load(f)
        with open(os.path.join(self.tmp, "config.toml"), "rb") as f:
            plain = tomllib.load(f)
        self.assertEqual(ros2["ros2"]["mode"], "on")
        self.assertNotEqual(plain.get("ros2", {}).get("mode"), "on")  # the scenario runs without
        del ros2["ros2"]["mode"]
        plain.setdefault("ros2", {}).pop("mode", None)
        self.assertEqual(ros2, plain)  # and nothing else differs
        with open(os.path.join(self.tmp, "plan.env")) as f:
            self.assertIn("ros2_cs=300", f.read())

    def test_no_ros2_start_without_the_option(self):
        self.assertEqual(aarch64_hil.main(["plan", SCENARIO, self.tmp]), 0)
        self.assertFalse(os.path.exists(os.path.join(self.tmp, "config-ros2.toml")))
        with open(os.path.join(self.tmp, "plan.env")) as f:
            self.assertIn("ros2_cs=0", f.read())

    def test_action_the_guest_cannot_play_is_refused(self):
        path = os.path.join(self.tmp, "bad.toml")
        with open(SCENARIO) as f:
            text = f.read()
        with open(path, "w") as f:
            f.write(text.replace('action = "reset"', 'action = "signal"\nsignal = "STOP"'))
        with contextlib.redirect_stderr(io.StringIO()) as err:
            self.assertEqual(aarch64_hil.main(["plan", path, self.tmp]), 2)
        self.assertIn("the guest plays only", err.getvalue())


if __name__ == "__main__":
    unittest.main()
