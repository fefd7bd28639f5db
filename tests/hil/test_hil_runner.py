"""Unit tests of tclf-hil's runner (tools/hil/runner.py, actions.py, bus.Sender, stalls.py)
without a bus: fake python-can sockets, a fake recorder that plays a synthetic bus, fake
processes and a fake tclf-supervisor (the command line: test_hil_cli.py). From the repository's
top:
    /usr/bin/python3 -m unittest discover -s tests/hil -p test_hil_runner.py -v
"""
import errno
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
import unittest
import unittest.mock

from tools.hil import actions, bus, report, runner, scenario, supervisor_session
from tools.hil import stalls as stallmod

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
DBC = bus.Dbc()


def _socket_error(code):
    """Raise a socket error as python-can 4's socketcan send does: CanOperationError with the
    errno as error_code, raised inside `except OSError` (socketcan.py _send_once)."""
    import can
    try:
        raise OSError(code, os.strerror(code))
    except OSError as error:
        raise can.CanOperationError(f"Failed to transmit: {error.strerror}", error.errno)


def new_world(**kw):
    """The fake interface: gone (deleted), down, its ifindex (a new one each time it is added),
    the sockets opened on it and the frames that went out."""
    return dict({"gone": False, "down": False, "ifindex": 1, "opened": 0, "frames": []}, **kw)


class FakeCanBus:
    """A python-can socket bound to the interface as it was when opened (its ifindex), as a
    SocketCAN raw socket is: once the interface is deleted it stays dead, also after the
    interface is added again under the same name (raw_sendmsg: ENXIO, or gone_errno); a link
    that is down refuses with ENETDOWN until it is up; a closed socket raises ValueError (select
    on fd -1)."""

    def __init__(self, world):
        self.world, self.ifindex, self.sent, self.closed = world, world["ifindex"], [], False

    def send(self, msg, timeout=None):
        if self.closed:
            raise ValueError("file descriptor cannot be a negative integer (-1)")
        if self.world["gone"] or self.ifindex != self.world["ifindex"]:
            _socket_error(self.world.get("gone_errno", errno.ENXIO))
        if self.world["down"]:
            _socket_error(errno.ENETDOWN)
        self.sent.append((msg.arbitration_id, bytes(msg.data)))
        self.world["frames"].append((msg.arbitration_id, bytes(msg.data)))

    def shutdown(self):
        self.closed = True


def opener(world):
    def open_(iface):
        if world["gone"]:  # bind() to a missing interface
            raise OSError(errno.ENODEV, "No such device")
        world["opened"] += 1
        return FakeCanBus(world)
    return open_


class SenderTest(unittest.TestCase):
    def test_a_deleted_interface_is_a_counted_failure_then_a_new_socket(self):
        for gone_errno in (errno.ENXIO, errno.ENODEV):
            world = new_world(gone_errno=gone_errno)
            s = bus.Sender("vcan9", opener=opener(world), reopen_s=0.0)
            self.assertTrue(s.send(0x050, b"\x01"))
            world["gone"] = True  # ip link del vcan9
            self.assertFalse(s.send(0x050, b"\x02"))  # no exception: an expected event
            self.assertFalse(s.send(0x050, b"\x03"))
            self.assertEqual(s.failures, {"interface gone": 2})
            world.update(gone=False, ifindex=2)  # ip link add vcan9: a new ifindex
            self.assertTrue(s.send(0x050, b"\x04"))  # on a new socket, without reopen()
            self.assertEqual(world["opened"], 2)
            self.assertEqual([d for _, d in world["frames"]], [b"\x01", b"\x04"])
            s.close()
            self.assertFalse(s.send(0x050, b"\x05"))  # after close: refused, not raised
            self.assertEqual(s.failures["sender closed"], 1)

    def test_a_link_that_is_down_is_a_counted_failure_on_the_same_socket(self):
        world = new_world()
        s = bus.Sender("vcan9", opener=opener(world), reopen_s=0.0)
        world["down"] = True  # ip link set vcan9 down
        self.assertFalse(s.send(0x050, b"\x01"))
        self.assertFalse(s.send(0x050, b"\x02"))
        self.assertEqual(s.failures, {"interface down": 2})
        world["down"] = False
        self.assertTrue(s.send(0x050, b"\x03"))
        self.assertEqual(world["opened"], 1)  # the socket survives a link down
        s.close()


def status_frame(t, state, counter, **flags):
    _, data = DBC.encode("ControllerStatus", alive_counter=counter % 15, controller_state=state,
                         challenge=0x1234, **flags)
    return DBC.decode(bus.Frame(t, DBC.by_name["ControllerStatus"], data))


def synthetic_bus(t0, t1, state=lambda t: 1, stall=None, stop_at=None):
    """The DUT at 100 Hz (DriveCommand), its status at 10 Hz, the sim's odometry at 100 Hz,
    all silent during stall = (a, b); from stop_at the DUT reports STOPPING with
    fault_odometry_timeout."""
    frames, k = [], 0
    counters = {}

    def add(t, name, **v):
        c = counters.get(name, 0)
        counters[name] = c + 1
        cid, data = DBC.encode(name, alive_counter=c % 15, **v)
        frames.append(DBC.decode(bus.Frame(t, cid, data)))
    t = t0
    while t < t1:
        if stall is None or not stall[0] <= t < stall[1]:
            stopping = stop_at is not None and t >= stop_at
            add(t, "DriveCommand", enable=0 if stopping else int(state(t) == 1),
                left_wheel_speed=0.0 if stopping else 1.0, right_wheel_speed=0.0 if stopping
                else 1.0)
            add(t + 0.002, "WheelOdometry", left_ticks=k, right_ticks=k)
            if k % 10 == 0:
                add(t + 0.001, "ControllerStatus", controller_state=2 if stopping else state(t),
                    fault_odometry_timeout=1 if stopping else 0)
        k += 1
        t = t0 + k * 0.01
    frames.sort(key=lambda f: f.t)
    return frames


class FakeRecorder(bus._Tagger):
    """Plays a synthetic bus: frames appear (and reach on_frame) as their time passes."""

    def __init__(self, frames, on_frame):
        super().__init__()
        self.pending, self.frames, self.on_frame = list(frames), [], on_frame
        self.stopped = False
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._play, daemon=True)

    def _play(self):
        while not self._halt.is_set():
            now = time.time()
            while self.pending and self.pending[0].t <= now:
                f = self.pending.pop(0)
                self.tag(f)
                with self.lock:
                    self.frames.append(f)
                self.on_frame(f)
            self._halt.wait(0.01)

    def snapshot(self):
        with self.lock:
            return list(self.frames)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._halt.set()
        self._thread.join()
        self.stopped = True


class FakeProcess:
    def __init__(self, argv, stdout=None, **kw):
        self.argv, self.stdout, self.returncode = argv, stdout, None
        self.pid = os.getpid()  # signals go to a real pid: see kill below
        self.terminated = False

    def poll(self):
        return self.returncode

    def terminate(self):
        self.terminated = True
        self.returncode = -15

    def kill(self):
        self.returncode = -9

    def wait(self, timeout=None):
        return self.returncode


class Harness:
    """A Scenario wired to fakes: the supervisor answers `answers` (exit codes, in turn), ip
    link succeeds, the bus is synthetic_bus(...) from the start of the run."""

    def __init__(self, test, spec_text, answers=(0,), bus_kw=None, world=None):
        self.dir = tempfile.TemporaryDirectory()
        test.addCleanup(self.dir.cleanup)
        path = os.path.join(self.dir.name, "s.toml")
        with open(path, "w", encoding="utf-8") as f:
            f.write(spec_text)
        self.spec = scenario.load(path)
        self.out = os.path.join(self.dir.name, "out")
        os.makedirs(self.out)
        self.answers, self.calls, self.procs = list(answers), [], []
        self.world = world or new_world()
        self.bus_kw = bus_kw or {}
        self.recorder = None

    def run_cmd(self, argv, **kw):
        self.calls.append(argv)
        rc = 0
        if any("tclf-supervisor" in a for a in argv):
            rc = self.answers.pop(0) if len(self.answers) > 1 else self.answers[0]
        elif argv[:3] == ["ip", "link", "del"]:
            self.world["gone"] = True
        elif argv[:3] == ["ip", "link", "add"]:
            self.world.update(gone=False, ifindex=self.world["ifindex"] + 1)
        elif argv[:3] == ["ip", "link", "set"]:
            self.world["down"] = argv[-1] == "down"
        text = "tclf-supervisor: enable refused, controller in FAULT (faults 0x0001)" \
            if rc == actions.SUPERVISOR_REFUSED else "ok"
        return subprocess.CompletedProcess(argv, rc, stdout=text, stderr="")

    def popen(self, argv, **kw):
        p = FakeProcess(argv, **kw)
        self.procs.append(p)
        return p

    def make_recorder(self, sc):
        def make(log_path):
            now = time.time()
            kw = dict(self.bus_kw)
            rel = kw.pop("stall_rel", None)
            probe = kw.pop("probe", None)
            if rel is not None:  # a stall of the whole guest, rel = (from, to) s from now
                stall = (now + rel[0], now + rel[1])
                kw.update(stop_at=stall[1] + 0.02, stall=stall if kw.pop("silent") else None)
                if probe:  # what the probe would have written
                    with open(probe, "w") as f:
                        f.write("# tclf-hil probe period_ms=5 priority=80 policy=fifo\n"
                                f"S {stall[0]:.6f} {(stall[1] - stall[0]) * 1e3:.3f}\n"
                                f"A {now + 5:.6f} 1000 400.0\n")
            self.recorder = FakeRecorder(synthetic_bus(now, now + 30, **kw), sc.on_frame)
            return self.recorder
        return make

    def scenario(self):
        bins = {"controller": "tclf-controller", "robot_sim": "tclf-robot-sim",
                "supervisor": "/bin/tclf-supervisor"}

        def effective(path, _bins):
            with open(path, "rb") as f:
                return tomllib.load(f)
        sc = runner.Scenario(self.spec, self.out, bins, TOP, popen=self.popen,
                             run_cmd=self.run_cmd, effective=effective,
                             make_supervisor=lambda argv: supervisor_session.Calls(
                                 self.run_cmd, argv, self.out),
                             make_sender=lambda iface: bus.Sender(iface, opener(self.world),
                                                                  reopen_s=0.0))
        sc._make_recorder = self.make_recorder(sc)
        return sc


SPEC = """
duration_s = 0.6
[config]
base = "firmware/deploy/wheelchair.toml"
[dut]
command = ["{python}", "-c", "pass"]
[sim]
command = ["{python}", "-c", "pass"]
[[timeline]]
at_s = 0.1
action = "enable"
label = "enable"
[[timeline]]
after = "enable"
delay_s = 0.1
action = "mark"
label = "later"
[[assert]]
kind = "g_le_0"
[[assert]]
kind = "state_reached"
state = "tracking"
after = "enable"
within_ms = 1000
"""



def flood_spec(rate_hz, flood_s, run_s, after=""):
    """SPEC with a flood of 0x050 frames at rate_hz for flood_s after the enable (then the
    timeline steps `after`), the scenario run_s long."""
    flood = f"""[[timeline]]
after = "enable"
action = "flood"
id = "0x050"
rate_hz = {rate_hz}
duration_s = {flood_s}
data = "FF"
label = "flood"
"""
    mark = ('[[timeline]]\nafter = "enable"\ndelay_s = 0.1\naction = "mark"\n'
            'label = "later"')
    return SPEC.replace(mark, flood + after).replace("duration_s = 0.6\n[config]",
                                                     f"duration_s = {run_s}\n[config]")

class ScenarioRunTest(unittest.TestCase):
    def test_a_run_judges_and_closes_everything(self):
        h = Harness(self, SPEC)
        sc = h.scenario()
        run, results, error, why = sc.run()
        self.assertIsNone(error, error)
        self.assertTrue(all(r["passed"] for r in results), [r["message"] for r in results])
        self.assertTrue(sc.log.closed)
        self.assertTrue(all(p.stdout.closed for p in h.procs))  # dut.log, sim.log
        self.assertTrue(all(p.terminated for p in h.procs))
        self.assertTrue(h.recorder.stopped)
        sup = [c for c in h.calls if any("tclf-supervisor" in a for a in c)]
        self.assertEqual(sup[0][-1], "enable")
        # events on the bus's clock, scheduled on the monotonic one
        ev = sc.events["later"]
        self.assertAlmostEqual(ev["t"] - sc.events["enable"]["t_done"], 0.1, delta=0.08)

    def test_a_refused_enable_is_an_error_and_still_closes_everything(self):
        h = Harness(self, SPEC, answers=(actions.SUPERVISOR_REFUSED,))
        h.spec["timeline"][0]["retries"] = 2
        h.spec["timeline"][0]["retry_s"] = 0.0
        sc = h.scenario()
        run, results, error, why = sc.run()
        self.assertIn("exit status 3 after 2 tries", error)
        self.assertIn("refused, controller in FAULT", error)
        self.assertIsNone(why)  # no measured stall explains it
        self.assertTrue(sc.log.closed)
        self.assertTrue(all(p.stdout.closed and p.terminated for p in h.procs))

    def test_a_failure_half_way_through_set_up_closes_what_was_opened(self):
        h = Harness(self, SPEC)
        sc = h.scenario()

        def no_socket(iface):
            raise OSError(19, f"{iface}: No such device")
        sc._make_sender = no_socket  # the recorder is open, the sender cannot be
        run, results, error, why = sc.run()
        self.assertIn("No such device", error)
        self.assertTrue(sc.log.closed)
        self.assertTrue(h.recorder.stopped)
        self.assertEqual(h.procs, [])  # nothing started after it

    def test_a_process_that_exits_early_is_an_error_and_the_others_are_stopped(self):
        h = Harness(self, SPEC.replace("duration_s = 0.6", "duration_s = 2.0"))
        sc = h.scenario()
        popen = h.popen

        def dying_sim(argv, **kw):
            p = popen(argv, **kw)
            if len(h.procs) == 1:  # the sim: gone with status 1 at once
                p.returncode = 1
            return p
        sc.popen = dying_sim
        run, results, error, why = sc.run()
        self.assertIn("sim exited early with status 1", error)
        self.assertTrue(sc.log.closed)
        self.assertTrue(all(p.stdout.closed for p in h.procs))
        self.assertTrue(h.procs[1].terminated)  # the DUT
        self.assertTrue(h.recorder.stopped)

    def test_traffic_across_a_deleted_interface_does_not_kill_the_sender(self):
        spec = flood_spec(200, 0.6, 1.2, '''[[timeline]]
after = "flood"
delay_s = 0.15
action = "link"
state = "del"
label = "del"
[[timeline]]
after = "del"
delay_s = 0.15
action = "link"
state = "add"
label = "add"''')
        h = Harness(self, spec)
        sc = h.scenario()
        run, results, error, why = sc.run()
        self.assertIsNone(error, error)
        sent = sc.events["flood"]["sent"]
        self.assertGreater(sent["failed"], 0)  # sends while the interface was gone
        self.assertGreater(sent["n"], sent["failed"])  # before and after it
        self.assertGreaterEqual(h.world["opened"], 2)  # a new socket after `add`
        flood = [f for f in h.world["frames"] if f[0] == 0x050]
        self.assertEqual(len(flood), sent["n"])

    def test_a_flood_the_sender_cannot_keep_up_with_ends_at_its_duration(self):
        spec = flood_spec(1000, 0.3, 1.0)
        h = Harness(self, spec)
        sc = h.scenario()
        inject = sc.inject

        def slow_inject(*args, **kw):  # a guest that sends 500 frames/s, not 1000
            time.sleep(0.002)
            return inject(*args, **kw)
        sc.inject = slow_inject
        run, results, error, why = sc.run()
        self.assertIsNone(error, error)
        ev = sc.events["flood"]
        self.assertEqual(ev["count"], 300)
        # About 0.3 s at 500/s, not all 300 frames over 0.6 s and beyond the window.
        self.assertLess(ev["sent"]["n"], 250)
        self.assertGreater(ev["sent"]["n"], 50)

    def test_a_fault_after_a_measured_stall_is_inconclusive(self):
        spec = SPEC.replace("duration_s = 0.6", "duration_s = 1.6") + """
[config.set.timeouts]
odometry_ms = 300
[[assert]]
kind = "state_absent"
name = "no_stop"
state = "stopping"
after = "enable"
"""
        d = tempfile.mkdtemp()
        self.addCleanup(shutil.rmtree, d, True)
        probe = os.path.join(d, "probe.log")
        cases = (  # (probe log, bus silent in the stall?, verdict)
            (probe, True, "inconclusive"),    # the probe measured it
            (None, True, "inconclusive"),     # the whole bus fell silent: the guest stalled
            (None, False, "fail"),            # odometry kept coming: the DUT's own doing
        )
        for probe_log, silent, verdict in cases:
            # 400 ms without the guest running, longer than odometry_ms = 300; the DUT then
            # reports STOPPING with fault_odometry_timeout.
            h = Harness(self, spec, bus_kw={"stall_rel": (0.6, 1.0), "silent": silent,
                                      "probe": probe_log})
            sc = h.scenario()
            sc.probe_log = probe_log
            run, results, error, why = sc.run()
            got = report.verdict(h.spec, results, error, why)
            r = next(r for r in results if r["name"] == "no_stop")
            self.assertEqual(got, verdict, r["message"])
            if verdict == "inconclusive":
                self.assertIn("the host starved the guest", r["message"])


    def test_a_sim_fault_before_the_enable_makes_a_failure_inconclusive(self):
        spec = SPEC + """
[config.set.sim]
faults = [{ kind = "drive_fault", at_s = 0.05, duration_s = 1.0 }]
[[assert]]
kind = "state_absent"
name = "never_tracking"   # fails: the synthetic DUT tracks
state = "tracking"
after = "enable"
"""
        h = Harness(self, spec)
        sc = h.scenario()
        run, results, error, why = sc.run()
        r = next(r for r in results if r["name"] == "never_tracking")
        self.assertTrue(r["inconclusive"], r["message"])
        self.assertIn("the timeline slipped", r["message"])


class ClockTest(unittest.TestCase):
    def test_the_schedule_runs_on_the_monotonic_clock_whatever_the_wall_clock_does(self):
        mono, wall = [100.0], [1.7e9]

        def sleep(s):  # each wait: the monotonic clock runs on, NTP steps the wall clock back
            mono[0] += max(s, 0.001)
            wall[0] -= 5.0
            if mono[0] > 110.0:
                raise AssertionError("wait_until did not end on the monotonic clock")
        clock = runner.Clock(mono=lambda: mono[0], wall=lambda: wall[0])
        sc = runner.Scenario(Harness(self, SPEC).spec, tempfile.gettempdir(), {}, TOP,
                             clock=clock)
        with unittest.mock.patch.object(runner.time, "sleep", sleep):
            sc.t0 = clock.now()
            sc.wait_until(1.0)
        self.assertAlmostEqual(mono[0], 101.0, delta=sc.POLL_S)
        # Stamps are the wall clock as read once at the start, carried on by the monotonic one.
        self.assertAlmostEqual(clock.wall(), 1.7e9 + 1.0, delta=sc.POLL_S)
        self.assertLess(wall[0], 1.7e9 - 5.0)


class ActionTableTest(unittest.TestCase):
    def test_one_table_for_the_file_format_the_runner_and_the_manual(self):
        self.assertEqual(set(actions.SUPERVISOR_ACTIONS), {"enable", "disable", "estop",
                                                           "reset", "select"})
        names = DBC.values("SupervisorCommand", "action").values()
        for verb, value in actions.SUPERVISOR_ACTIONS.items():
            self.assertIn(value, names)  # every verb sends an action the DBC names
            self.assertIs(actions.ACTIONS[verb].run, actions.supervisor)
        with open(os.path.join(TOP, "tools/hil/README.md"), encoding="utf-8") as f:
            readme = f.read()
        def documented(key):  # `key` or `key = ...`
            return re.search(r"`" + re.escape(key) + r"[` ]", readme) is not None
        for key in actions.STEP_KEYS:
            self.assertTrue(documented(key), f"tools/hil/README.md does not document {key}")
        for name, action in actions.ACTIONS.items():
            self.assertIn(f"`{name}`", readme, f"tools/hil/README.md does not document {name}")
            self.assertTrue(set(action.required) <= set(action.keys), name)
            for key, what in action.keys.items():
                self.assertTrue(documented(key), f"tools/hil/README.md: {name}'s {key}")
                self.assertTrue(what, f"{name}.{key} says nothing")

    def load(self, timeline):
        with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
            f.write(timeline + '[[assert]]\nkind = "g_le_0"\n')
        self.addCleanup(os.unlink, f.name)
        return scenario.load(f.name)

    def test_the_loader_refuses_what_no_action_reads(self):
        for text, why in (('action = "teleport"', "teleport"),
                          ('action = "enable"\nretry = 3', "unknown key 'retry'"),
                          ('action = "sleep"\nat_s = 1\ndelay_ms = 500', "'delay_ms'"),
                          ('action = "flood"\nrate_hz = 100', "flood: needs 'id'"),
                          ('action = "select"', "needs 'index'")):
            with self.assertRaises(scenario.ScenarioError, msg=text) as e:
                self.load("[[timeline]]\n" + text + "\n")
            self.assertIn(why, str(e.exception))
        s = self.load('[[timeline]]\naction = "flood"\nid = "0x050"\nbackground = false\n'
                      '[[timeline]]\nafter = "flood#0"\ndelay_s = 0.5\naction = "mark"\n')
        self.assertEqual([st["label"] for st in s["timeline"]], ["flood#0", "mark#1"])

    def test_every_library_scenario_uses_only_keys_its_actions_read(self):
        for path in glob.glob(os.path.join(TOP, "tools/hil/scenarios/[!_]*.toml")) + \
                glob.glob(os.path.join(TOP, "tools/hil/pending/*.toml")):
            scenario.load(path)  # raises on a key no action reads


class StallsTest(unittest.TestCase):
    def test_probe_file_and_overlap(self):
        with tempfile.NamedTemporaryFile("w", delete=False) as f:
            f.write("# tclf-hil probe period_ms=5 priority=80 policy=fifo record_ms=2\n"
                    "S 100.000000 3.0\nS 101.000000 250.0\nS 101.200000 100.0\n"
                    "A 102.0 400 250.0\n")
        st = stallmod.read_probe(f.name)
        os.unlink(f.name)
        self.assertEqual(st.source, "probe")
        self.assertEqual(len(st.intervals), 1)  # 3 ms is jitter; 250 + 100 overlap: merged
        self.assertAlmostEqual(st.stalled_s(100.0, 102.0), 0.3, places=6)
        self.assertAlmostEqual(st.stalled_s(101.1, 101.15), 0.05, places=6)
        ok, got, _ = stallmod.stall_explains(st, 101.35, 300.0)
        self.assertTrue(ok)
        ok, got, _ = stallmod.stall_explains(st, 101.35, 2000.0)
        self.assertFalse(ok)  # 300 ms of stall cannot explain a 2 s timeout
        self.assertFalse(stallmod.read_probe("/nonexistent").measured)


# A stand-in for `tclf-supervisor ... batch`: answers each line as the program does (its output,
# then "tclf-supervisor: exit N"): enable is refused once, then accepted; "hang" never answers.
FAKE_BATCH = r"""
import os, sys
refused = False
for line in sys.stdin:
    verb = line.split()[0]
    if verb == "hang":
        sys.stdout.flush()
        continue
    if verb == "enable" and not refused:
        refused = True
        print("tclf-supervisor: enable refused, controller in IDLE", flush=True)
        print("tclf-supervisor: exit 3", flush=True)
        continue
    print(f"tclf-supervisor: {verb} accepted (pid {os.getpid()})", flush=True)
    print("tclf-supervisor: exit 0", flush=True)
"""


class SupervisorBatchTest(unittest.TestCase):
    def batch(self):
        b = supervisor_session.Batch(subprocess.Popen, [sys.executable, "-c", FAKE_BATCH],
                                     cwd=None)
        self.addCleanup(b.close)
        return b

    def test_one_process_answers_every_command_in_turn(self):
        b = self.batch()
        self.assertEqual(b.argv[-1], "batch")
        rc, text = b.command(["enable"], timeout=10)
        self.assertEqual((rc, text), (3, "tclf-supervisor: enable refused, controller in IDLE"))
        rc1, text1 = b.command(["enable"], timeout=10)
        rc2, text2 = b.command(["select", "2"], timeout=10)
        self.assertEqual((rc1, rc2), (0, 0))
        self.assertIn("enable accepted", text1)
        self.assertIn("select accepted", text2)
        # the same process: nothing was started for the second and third command
        self.assertEqual(text1.split("pid ")[1], text2.split("pid ")[1])

    def test_no_answer_is_a_timeout_and_an_ended_process_an_error(self):
        b = self.batch()
        with self.assertRaises(subprocess.TimeoutExpired):
            b.command(["hang"], timeout=0.3)
        b.p.stdin.close()  # it ends
        b.p.wait(timeout=10)
        with self.assertRaises(RuntimeError):
            b.command(["enable"], timeout=10)


if __name__ == "__main__":
    unittest.main()
