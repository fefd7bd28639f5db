"""Unit tests of tclf-hil's judging logic on synthetic buses (no CAN needed):
    /usr/bin/python3 -m unittest discover -s tests/hil -v
Each test builds frames with the DBC (tools/hil/bus.py Dbc.encode), judges, and checks that
a defect makes the assertion FAIL and the healthy bus makes it pass."""
import os
import tempfile
import tomllib
import unittest
import xml.etree.ElementTree as ET

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
from tools.hil import bus, checks, replay, report, scenario, stalls
from tools.hil.constraint import Constraint

DBC = bus.Dbc()
with open(os.path.join(TOP, "firmware/deploy/wheelchair.toml"), "rb") as f:
    WHEELCHAIR = tomllib.load(f)


class Bus:
    """A synthetic bus: DUT commands at 100 Hz, status at 10 Hz, sim odometry at 100 Hz."""

    def __init__(self):
        self.frames, self.counters = [], {}

    def add(self, t, name, injected=False, **values):
        c = self.counters.get(name, 0)
        self.counters[name] = (c + 1) % 15
        cid, data = DBC.encode(name, alive_counter=c, **values)
        f = DBC.decode(bus.Frame(t, cid, data))
        f.injected = injected
        self.frames.append(f)
        return f

    def run(self, t_end, command, state, t0=0.0, period=0.01, odometry=True):
        """command(t) -> (left, right), state(t) -> 0..3."""
        k = 0
        t = t0
        while t < t_end:
            left, right = command(t)
            self.add(t, "DriveCommand", enable=1 if state(t) == 1 else 0, left_wheel_speed=left,
                     right_wheel_speed=right)
            if odometry:
                self.add(t + 0.002, "WheelOdometry", left_ticks=k, right_ticks=k)
            if k % 10 == 0:
                self.add(t + 0.001, "ControllerStatus", controller_state=state(t))
            k += 1
            t = t0 + k * period
        self.frames.sort(key=lambda f: f.t)

    def judge(self, spec, events=None, t_end=None, config=WHEELCHAIR):
        spec = dict(spec)
        spec.setdefault("name", spec["kind"])
        run = checks.Run(self.frames, events or {}, 0.0, t_end or self.frames[-1].t,
                         Constraint(config), names=DBC.by_name)
        return checks.judge(run, spec)


class ConstraintTest(unittest.TestCase):
    def test_boundaries_of_wheelchair_members(self):
        c = Constraint(WHEELCHAIR)
        self.assertLess(c.G(0.0, 0.0), 0.0)
        # One wheel at the per-wheel limit, the other at rest: the p-norm member is exactly 0.
        w = WHEELCHAIR["limits"]["wheel_speed_radps"]
        self.assertAlmostEqual(c.members(0.0, w)["wheel"], 0.0, places=12)
        # Straight ahead at v_fwd: the asymmetric ellipse (23) is exactly 0.
        r = WHEELCHAIR["chair"]["wheel_radius_m"]
        v = WHEELCHAIR["limits"]["forward_speed_mps"]
        self.assertAlmostEqual(c.members(v / r, v / r)["asymmetric"], 0.0, places=12)
        self.assertGreater(c.G(1.1 * v / r, 1.1 * v / r), 0.0)
        # Inside the ellipse but one wheel over its limit: only the hard max of the members
        # says "outside" (a min, or the ellipse alone, would pass it).
        m = c.members(11.0, 13.0)
        self.assertLess(m["asymmetric"], 0.0)
        self.assertGreater(m["wheel"], 0.0)
        self.assertGreater(c.G(11.0, 13.0), 0.0)
        # Reverse at v_rev is the other end of the ellipse.
        vr = WHEELCHAIR["limits"]["reverse_speed_mps"]
        self.assertAlmostEqual(c.members(-vr / r, -vr / r)["asymmetric"], 0.0, places=12)


class ChecksTest(unittest.TestCase):
    def test_g_le_0_fails_on_one_command_outside_u(self):
        b = Bus()
        b.run(2.0, lambda t: (3.0, 3.2), lambda t: 1)
        self.assertTrue(b.judge({"kind": "g_le_0"})["passed"])
        b.add(2.5, "DriveCommand", enable=1, left_wheel_speed=13.5, right_wheel_speed=13.5)
        r = b.judge({"kind": "g_le_0"})
        self.assertFalse(r["passed"])
        self.assertGreater(r["measured"], 0.0)

    def test_injected_frames_are_not_the_duts(self):
        b = Bus()
        b.run(1.0, lambda t: (1.0, 1.0), lambda t: 1)
        b.add(0.5, "DriveCommand", injected=True, enable=1, left_wheel_speed=30.0,
              right_wheel_speed=30.0)
        self.assertTrue(b.judge({"kind": "g_le_0"})["passed"])

    def test_e2e_valid_catches_bad_crc_and_stuck_counter(self):
        b = Bus()
        b.run(1.0, lambda t: (1.0, 1.0), lambda t: 1)
        self.assertTrue(b.judge({"kind": "e2e_valid"})["passed"])
        f = next(f for f in b.frames if f.can_id == 0x100)
        f.data = bytes([f.data[0] ^ 1]) + f.data[1:]
        DBC.decode(f)
        r = b.judge({"kind": "e2e_valid"})
        self.assertFalse(r["passed"])
        self.assertEqual(r["figures"]["bad"], 1)
        b2 = Bus()
        b2.run(0.5, lambda t: (1.0, 1.0), lambda t: 1)
        b2.counters["DriveCommand"] -= 1  # the next frame repeats the last counter
        b2.add(0.6, "DriveCommand", enable=1, left_wheel_speed=0, right_wheel_speed=0)
        self.assertEqual(b2.judge({"kind": "e2e_valid"})["figures"]["stuck"], 1)

    def test_reference_status_pages_decode_and_keep_e2e_valid(self):
        """ReferenceStatus (multiplexed, one alive counter over its pages) is a DUT message like
        the others: each page decodes with its own signals and the refusal by its DBC name."""
        b = Bus()
        b.run(1.0, lambda t: (1.0, 1.0), lambda t: 1)
        busy = DBC.value("ReferenceStatus", "last_refusal", "busy")
        pages = ({"progress": 1.5, "remaining": 2.25}, {"last_sequence": 70000},
                 {"active_id": 7})
        for k in range(30):
            b.add(0.005 + 0.01 * k, "ReferenceStatus", raw_page=k % 3, runtime_active=1,
                  last_refused=1, last_refusal=busy, **pages[k % 3])
        b.frames.sort(key=lambda f: f.t)
        self.assertTrue(b.judge({"kind": "e2e_valid"})["passed"])
        ref = [f for f in b.frames if f.name == "ReferenceStatus"]
        self.assertEqual(len(ref), 30)
        self.assertTrue(all(f.e2e == "ok" for f in ref))
        self.assertAlmostEqual(ref[0].signals["progress"], 1.5)
        self.assertNotIn("last_sequence", ref[0].signals)
        self.assertEqual(ref[1].signals["last_sequence"], 70000)
        self.assertEqual(ref[2].signals["active_id"], 7)
        self.assertEqual(DBC.values("ReferenceStatus", "last_refusal")[ref[2].signals[
            "raw_last_refusal"]], "busy")
        self.assertIn("ReferenceStatus", {DBC.messages[i]["name"] for i in
                                          DBC.ids_sent_by("CONTROLLER")})

    def test_zero_command_latency(self):
        stop = 1.0
        for delay, ok in ((0.015, True), (0.2, False)):
            b = Bus()
            b.run(2.0, lambda t: (0.0, 0.0) if t >= stop + delay else (2.0, 2.0),
                  lambda t: 3 if t >= stop + delay else 1)
            r = b.judge({"kind": "zero_command", "after": "estop", "within_ms": 50},
                        events={"estop": {"t": stop}})
            self.assertEqual(r["passed"], ok, r["message"])

    def test_state_within_needs_the_state_held(self):
        ev = {"estop": {"t": 1.0}, "reset": {"t": 3.0}}
        spec = {"kind": "state_within", "state": "fault", "after": "estop", "until": "reset",
                "within_ms": 300}
        b = Bus()
        b.run(4.0, lambda t: (0.0, 0.0), lambda t: 3 if 1.05 <= t < 3.2 else 1)
        self.assertTrue(b.judge(spec, ev)["passed"])
        b = Bus()  # leaves FAULT on its own at 2 s: not latched
        b.run(4.0, lambda t: (0.0, 0.0), lambda t: 3 if 1.05 <= t < 2.0 else 0)
        r = b.judge(spec, ev)
        self.assertFalse(r["passed"])
        self.assertGreater(r["figures"]["left_state"], 0)

    def test_latency_is_judged_on_the_time_the_dut_could_run(self):
        ev = {"estop": {"t": 1.0, "action": "estop"}}
        spec = {"kind": "zero_command", "after": "estop", "within_ms": 50}
        b = Bus()  # zero 200 ms after the event
        b.run(2.0, lambda t: (0.0, 0.0) if t >= 1.2 else (2.0, 2.0),
              lambda t: 3 if t >= 1.2 else 1)
        self.assertFalse(b.judge(spec, ev)["passed"])
        # ... of which the guest was measured stalled 170 ms: 30 ms of running time
        run = checks.Run(b.frames, ev, 0.0, b.frames[-1].t, Constraint(WHEELCHAIR),
                         names=DBC.by_name, stalls=stalls.Stalls([(1.01, 1.18)], "probe"))
        r = checks.judge(run, dict(spec, name="z"))
        self.assertTrue(r["passed"], r["message"])
        self.assertAlmostEqual(r["figures"]["stalled_ms"], 170.0, delta=0.5)
        self.assertIn("measured stalled", r["message"])
        # a stall before the event does not count
        run.stalls = stalls.Stalls([(0.5, 0.67)], "probe")
        self.assertFalse(checks.judge(run, dict(spec, name="z"))["passed"])
        # an action without a bus frame that took long (ip link del): its time allows as much
        ev = {"del": {"t": 1.0, "t_done": 1.17, "action": "link"}}
        r = b.judge(dict(spec, after="del"), ev)
        self.assertTrue(r["passed"], r["message"])

    def test_frames_present_counts_over_the_running_time(self):
        b = Bus()
        b.run(1.0, lambda t: (1.0, 1.0), lambda t: 1)
        b.run(3.0, lambda t: (1.0, 1.0), lambda t: 1, t0=2.0)  # 1 s with nothing at all
        spec = {"kind": "frames_present", "min_rate_hz": 80}
        r = b.judge(spec)
        self.assertTrue(r["passed"], r["message"])  # the silent second is not running time
        self.assertLess(r["measured"], 80 * 3)
        b.frames = [f for f in b.frames if not (f.can_id == 0x100 and 2.0 < f.t < 2.5)]
        self.assertFalse(b.judge(spec)["passed"])  # the DUT alone quiet: its own doing

    def test_no_gap_and_host_stall(self):
        b = Bus()
        b.run(1.0, lambda t: (1.0, 1.0), lambda t: 1)
        b.run(3.0, lambda t: (1.0, 1.0), lambda t: 1, t0=1.5)  # 0.5 s with nothing at all
        spec = {"kind": "no_gap", "max_ms": 100}
        self.assertFalse(b.judge(spec)["passed"])
        self.assertTrue(b.judge(dict(spec, ignore_bus_silence=True))["passed"])
        b = Bus()  # the DUT alone goes quiet while the sim keeps sending: a real gap
        b.run(3.0, lambda t: (1.0, 1.0), lambda t: 1)
        b.frames = [f for f in b.frames if not (f.can_id == 0x100 and 1.0 < f.t < 1.5)]
        self.assertFalse(b.judge(dict(spec, ignore_bus_silence=True))["passed"])

    def test_replay_no_effect(self):
        ev = {"replay": {"t": 1.0, "bus_t": 1.0}}
        b = Bus()
        b.run(2.0, lambda t: (0.0, 0.0), lambda t: 0)
        self.assertTrue(b.judge({"kind": "replay_no_effect", "after": "replay"}, ev)["passed"])
        b = Bus()
        b.run(2.0, lambda t: (0.0, 0.0), lambda t: 1 if t > 1.05 else 0)
        self.assertFalse(b.judge({"kind": "replay_no_effect", "after": "replay"}, ev)["passed"])

    def test_tracking_error(self):
        b = Bus()
        b.run(3.0, lambda t: (1.0, 1.0), lambda t: 1)
        for k in range(300):
            b.add(k * 0.01 + 0.003, "TelemetryError", e1=0.3 if k < 100 else 0.01, e2=0.0,
                  e3=0.0)
        b.frames.sort(key=lambda f: f.t)
        spec = {"kind": "tracking_error", "max": 0.05, "from_s": 1.5}
        self.assertTrue(b.judge(spec)["passed"])
        self.assertFalse(b.judge(dict(spec, from_s=0.0))["passed"])


class NewChecksTest(unittest.TestCase):
    def test_status_flag_while_tracking(self):
        ev = {"enable": {"t": 0.5}}
        spec = {"kind": "status_flag", "flag": "status_outside_region", "after": "enable",
                "within_ms": 500, "min_frames": 2, "cleared": True}

        def bus_with(flag_until, state):
            b = Bus()
            b.run(3.0, lambda t: (1.0, 1.0), state)
            for f in b.frames:  # re-encode the status frames with the flag
                if f.can_id == 0x200:
                    cid, data = DBC.encode("ControllerStatus",
                                           alive_counter=f.signals["raw_alive_counter"],
                                           controller_state=f.signals["raw_controller_state"],
                                           status_outside_region=1 if f.t < flag_until else 0)
                    f.data, f.signals = data, {}
                    DBC.decode(f)
            return b
        tracking = lambda t: 1 if t >= 0.55 else 0  # noqa: E731
        self.assertTrue(bus_with(1.5, tracking).judge(spec, ev)["passed"])
        # never cleared while it must clear
        self.assertFalse(bus_with(9.0, tracking).judge(spec, ev)["passed"])
        self.assertTrue(bus_with(9.0, tracking).judge(dict(spec, cleared=False), ev)["passed"])
        # the flag came with a stop: not "reported while TRACKING"
        r = bus_with(1.5, lambda t: 1 if 0.55 <= t < 1.0 else (2 if t >= 1.0 else 0)).judge(
            spec, ev)
        self.assertFalse(r["passed"])
        self.assertGreater(r["figures"]["other_state"], 0)
        # never set
        self.assertFalse(bus_with(0.0, tracking).judge(spec, ev)["passed"])

    def test_after_gap_anchors_on_the_last_frame_before_a_silence(self):
        b = Bus()
        b.run(6.0, lambda t: (0.0, 0.0) if t >= 3.4 else (1.0, 1.0),
              lambda t: 3 if t >= 3.4 else 1)
        for k in range(100):  # DriveStatus at 50 Hz until 2.0 s, then silent
            b.add(k * 0.02 + 0.005, "DriveStatus", drive_state=1)
        b.frames.sort(key=lambda f: f.t)
        spec = {"kind": "state_within", "state": "fault", "within_ms": 1500,
                "after_gap": {"id": "DriveStatus", "min_ms": 500}}
        r = b.judge(spec)
        self.assertTrue(r["passed"], r["message"])
        # the first FAULT status (3.401 s) after the last DriveStatus (1.985 s)
        self.assertAlmostEqual(r["measured"], 1416, delta=1)
        self.assertFalse(b.judge(dict(spec, within_ms=1000))["passed"])
        # the silence began before the `after` action (a slow enable): still found
        late = b.judge(dict(spec, after="enable"), events={"enable": {"t": 2.5}})
        self.assertTrue(late["passed"], late["message"])
        self.assertAlmostEqual(late["measured"], 1416, delta=1)
        b.add(6.5, "DriveStatus", drive_state=1)  # no silence of 10 s anywhere: cannot judge
        self.assertFalse(b.judge(dict(spec, after_gap={"id": "DriveStatus",
                                                       "min_ms": 10000}))["passed"])


class ReferenceRequestTest(unittest.TestCase):
    """reference_request from ReferenceStatus frames (the four pages in turn, 10 Hz)."""

    REASON = DBC.value("ReferenceStatus", "last_refusal", "speed_above_envelope")

    def bus(self, answer_t, seq, refused, active=lambda t: 1, progress=lambda t: t):
        b = Bus()
        b.run(4.0, lambda t: (1.0, 1.0), lambda t: 1)
        for k in range(40):
            t = k * 0.1 + 0.05
            answered = t >= answer_t
            common = dict(runtime_active=1, last_refused=int(refused and answered),
                          last_refusal=self.REASON if refused and answered else 0)
            page = k % 4
            extra = [dict(progress=progress(t), remaining=5.0),
                     dict(last_sequence=seq if answered else seq - 1), dict(active_id=active(t)),
                     dict(loc_accepted=0)][page]
            b.add(t, "ReferenceStatus", page=page, **common, **extra)
        b.frames.sort(key=lambda f: f.t)
        return b

    def test_a_refusal_leaves_the_running_reference_untouched(self):
        ev = {"too_fast": {"t": 1.0, "request_seq": 2, "trajectory_id": 0}}
        spec = {"kind": "reference_request", "after": "too_fast", "accepted": False,
                "reason": "speed_above_envelope"}
        r = self.bus(1.2, 2, True).judge(spec, ev)
        self.assertTrue(r["passed"], r["message"])
        # the refused request replaced the reference all the same: another active_id, or the
        # progress restarted at 0
        r = self.bus(1.2, 2, True, active=lambda t: 2 if t > 1.3 else 1).judge(spec, ev)
        self.assertFalse(r["passed"], r["message"])
        self.assertIn("active reference changed", r["message"])
        r = self.bus(1.2, 2, True, progress=lambda t: t if t < 1.5 else t - 1.5).judge(spec, ev)
        self.assertFalse(r["passed"], r["message"])
        self.assertIn("progress went back", r["message"])
        # the reference ended (STOPPING from 2 s): its progress back at 0 is no restart
        b = self.bus(1.2, 2, True, progress=lambda t: t if t < 2.0 else 0.0)
        for f in b.frames:
            if f.can_id == DBC.by_name["ControllerStatus"] and f.t >= 2.0:
                cid, data = DBC.encode("ControllerStatus",
                                       alive_counter=f.signals["raw_alive_counter"],
                                       controller_state=2)
                f.data, f.signals = data, {}
                DBC.decode(f)
        r = b.judge(spec, ev)
        self.assertTrue(r["passed"], r["message"])
        # accepted where a refusal was due; never answered
        self.assertFalse(self.bus(1.2, 2, False).judge(spec, ev)["passed"])
        self.assertFalse(self.bus(9.0, 2, True).judge(spec, ev)["passed"])

    def test_an_accepted_request_becomes_the_active_reference(self):
        ev = {"leg": {"t": 1.0, "request_seq": 3, "trajectory_id": 3}}
        spec = {"kind": "reference_request", "after": "leg"}
        b = self.bus(1.2, 3, False, active=lambda t: 3 if t > 1.25 else 1)
        r = b.judge(spec, ev)
        self.assertTrue(r["passed"], r["message"])
        # answered, but the active reference never became it
        r = self.bus(1.2, 3, False).judge(spec, ev)
        self.assertFalse(r["passed"], r["message"])
        self.assertIn("active_id 3 (runtime) not reported", r["message"])

    def test_an_append_takes_over_at_its_join_and_a_cancel_keeps_the_id(self):
        # accepted at once, active from the join 2 s later: within takeover_within_ms only
        ev = {"leg2": {"t": 1.0, "request_seq": 4, "trajectory_id": 4}}
        b = self.bus(1.2, 4, False, active=lambda t: 4 if t > 3.0 else 1)
        spec = {"kind": "reference_request", "after": "leg2"}
        self.assertFalse(b.judge(spec, ev)["passed"])
        r = b.judge(dict(spec, takeover_within_ms=2500), ev)
        self.assertTrue(r["passed"], r["message"])
        # a cancel's answer names no trajectory (0): the one it stops is the label's
        ev["cancel"] = {"t": 3.2, "request_seq": 5, "trajectory_id": 0}
        b = self.bus(3.4, 5, False, active=lambda t: 4 if t > 3.0 else 1)
        spec = {"kind": "reference_request", "after": "cancel", "active_id": "leg2"}
        r = b.judge(spec, ev)
        self.assertTrue(r["passed"], r["message"])
        self.assertFalse(b.judge(dict(spec, active_id=0), ev)["passed"])

    def test_a_request_refused_after_a_stop_the_host_caused_is_inconclusive(self):
        # The cancel comes while the chair is STOPPING on an odometry timeout (from 3.3 s).
        ev = {"cancel": {"t": 3.5, "request_seq": 5, "trajectory_id": 0}}
        b = self.bus(3.7, 5, True, active=lambda t: 4)
        not_tracking = DBC.value("ReferenceStatus", "last_refusal", "not_tracking")
        for f in b.frames:
            if f.can_id == DBC.by_name["ReferenceStatus"] and f.signals.get("raw_last_refused"):
                _, f.data = DBC.encode("ReferenceStatus", **dict(
                    {k[4:]: v for k, v in f.signals.items() if k.startswith("raw_")},
                    last_refusal=not_tracking))
                f.signals = {}
                DBC.decode(f)
            elif f.can_id == DBC.by_name["ControllerStatus"] and f.t >= 3.3:
                _, f.data = DBC.encode("ControllerStatus",
                                       alive_counter=f.signals["raw_alive_counter"],
                                       controller_state=2, fault_odometry_timeout=1)
                f.signals = {}
                DBC.decode(f)
        spec = {"kind": "reference_request", "name": "cancel", "after": "cancel",
                "active_id": 4}
        for stall, inconclusive in (((2.95, 3.29), True), ((1.0, 1.1), False)):
            run = checks.Run(b.frames, ev, 0.0, b.frames[-1].t, Constraint(WHEELCHAIR),
                             names=DBC.by_name, stalls=stalls.Stalls([stall], "probe"),
                             timeouts={"fault_odometry_timeout": 300})
            r = checks.judge(run, spec)
            self.assertFalse(r["passed"], r["message"])
            self.assertEqual(r["inconclusive"], inconclusive, r["message"])
            self.assertIn("not_tracking", r["message"])


class PoseCorrectionTest(unittest.TestCase):
    """pose_correction from ReferenceStatus localization pages (every 0.4 s)."""

    def bus(self, t_counted, accepted, refusal="none"):
        b = Bus()
        b.run(3.0, lambda t: (0.0, 0.0), lambda t: 0)
        why = DBC.value("ReferenceStatus", "loc_last_refusal", refusal)
        for k in range(8):
            t = k * 0.4 + 0.05
            counted = t >= t_counted
            b.add(t, "ReferenceStatus", page=3, loc_accepted=4 + int(counted and accepted),
                  loc_refused=2 + int(counted and not accepted),
                  loc_last_refusal=why if counted else 0)
        b.frames.sort(key=lambda f: f.t)
        return b

    def test_each_correction_is_counted_as_it_was_judged(self):
        ev = {"pose": {"t": 1.0}}
        ok = {"kind": "pose_correction", "after": "pose"}
        refused = dict(ok, accepted=False, reason="jump_too_large")
        self.assertTrue(self.bus(1.2, True).judge(ok, ev)["passed"])
        self.assertFalse(self.bus(1.2, False, "jump_too_large").judge(ok, ev)["passed"])
        r = self.bus(1.2, False, "jump_too_large").judge(refused, ev)
        self.assertTrue(r["passed"], r["message"])
        r = self.bus(1.2, False, "too_old").judge(refused, ev)
        self.assertFalse(r["passed"], r["message"])
        self.assertIn("refused for too_old", r["message"])
        self.assertFalse(self.bus(9.0, True).judge(ok, ev)["passed"])  # never counted


class ReplayTest(unittest.TestCase):
    """tclf-hil replay's comparison of a replayed controller with the recorded one."""

    TOL = dict(replay.DEFAULTS, command_radps=0.1, time_ms=15, transition_ms=150,
               settle_ms=30, unmatched_fraction=0.0)

    @staticmethod
    def dut(offset=0.0, cmd_error=0.0, at=None, enable_at=1.0, fault_at=None, drop=None,
            flag=False):
        """A controller's frames: IDLE, TRACKING from enable_at (a ramp command), optionally
        FAULT (zero) from fault_at; times shifted by offset."""
        b = Bus()

        def state(t):
            if fault_at is not None and t >= fault_at:
                return 3
            return 1 if t >= enable_at else 0

        def command(t):
            if state(t) != 1:
                return (0.0, 0.0)
            c = min(5.0, 2.0 * (t - enable_at))
            bump = cmd_error if at is not None and abs(t - at) < 0.005 else 0.0
            return (c + bump, c * 0.9)
        b.run(4.0, command, state, odometry=False)
        if flag:
            for f in b.frames:
                if f.can_id == 0x200 and f.signals["raw_controller_state"] == 3:
                    cid, data = DBC.encode("ControllerStatus",
                                           alive_counter=f.signals["raw_alive_counter"],
                                           controller_state=3, fault_estop=1)
                    f.data, f.signals = data, {}
                    DBC.decode(f)
        frames = [f for f in b.frames if drop is None or not drop[0] <= f.t < drop[1]]
        for f in frames:
            f.t += offset
        return frames

    def compare(self, replayed, offset=0.0, tol=None):
        results = replay.compare(self.dut(), replayed, offset, tol or self.TOL, (0.1, 3.9))
        return {r["name"]: r for r in results}

    def test_same_controller_a_few_ms_late_passes(self):
        r = self.compare(self.dut(offset=0.004))
        for name, res in r.items():
            self.assertTrue(res["passed"], f"{name}: {res['message']}")
        # on a shifted clock, mapped back by the offset
        r = self.compare(self.dut(offset=100.0), offset=100.0)
        self.assertTrue(all(x["passed"] for x in r.values()))

    def test_a_command_off_by_more_than_the_tolerance_fails(self):
        r = self.compare(self.dut(cmd_error=0.5, at=2.0))
        self.assertFalse(r["commands"]["passed"])
        self.assertAlmostEqual(r["commands"]["measured"], 0.5, delta=0.03)  # vs a neighbour
        self.assertTrue(self.compare(self.dut(cmd_error=0.05, at=2.0))["commands"]["passed"])

    def test_missing_commands_and_time_shifts(self):
        r = self.compare(self.dut(drop=(2.0, 2.3)))
        self.assertFalse(r["commands"]["passed"])
        self.assertGreater(r["commands"]["figures"]["unmatched"], 20)
        loose = dict(self.TOL, unmatched_fraction=0.1)
        self.assertTrue(self.compare(self.dut(drop=(2.0, 2.3)), tol=loose)["commands"]["passed"])
        # enabled 300 ms late: the transition is late and the ramp does not match
        r = self.compare(self.dut(enable_at=1.3))
        self.assertFalse(r["transitions"]["passed"])
        self.assertAlmostEqual(r["transitions"]["measured"], 300, delta=15)
        self.assertFalse(r["commands"]["passed"])

    def test_commands_after_a_stall_of_the_feed_are_not_compared(self):
        glitch = self.dut(cmd_error=0.5, at=2.0)
        self.assertFalse(self.compare(glitch)["commands"]["passed"])
        results = replay.compare(self.dut(), glitch, 0.0, self.TOL, (0.1, 3.9),
                                 stalls=[(1.9, 2.2)])
        r = {x["name"]: x for x in results}
        self.assertTrue(r["commands"]["passed"], r["commands"]["message"])
        self.assertGreater(r["commands"]["figures"]["stalled"], 25)

    def test_state_sequence_and_flags(self):
        r = self.compare(self.dut(fault_at=2.5, flag=True))
        self.assertFalse(r["state_sequence"]["passed"])
        self.assertFalse(r["transitions"]["passed"])
        self.assertFalse(r["fault_bits"]["passed"])
        both = replay.compare(self.dut(fault_at=2.5, flag=True), self.dut(fault_at=2.5, flag=True),
                              0.0, self.TOL, (0.1, 3.9))
        self.assertTrue(all(x["passed"] for x in both), [x["message"] for x in both])

    def test_feed_offset_and_resign(self):
        b = Bus()
        b.run(1.0, lambda t: (0, 0), lambda t: 0)
        fed = [f for f in b.frames if f.can_id == 0x110]
        seen = [bus.Frame(f.t + 12.345, f.can_id, f.data) for f in fed[5:]]
        offset, n = replay.feed_offset(fed, seen)
        self.assertAlmostEqual(offset, 12.345, places=6)
        self.assertEqual(n, len(fed) - 5)
        # a fresh enable gets the live challenge; a stale one stays stale
        _, data = DBC.encode("SupervisorCommand", alive_counter=3, action=1, challenge=0x1234)
        f = DBC.decode(bus.Frame(0.0, 0x180, data))
        fresh = DBC.decode(bus.Frame(0.0, 0x180, replay.resign(f, 0x1234, 0x0BEE, DBC)))
        self.assertEqual(fresh.e2e, "ok")
        self.assertEqual(fresh.signals["raw_challenge"], 0x0BEE)
        self.assertEqual(fresh.signals["raw_alive_counter"], 3)
        stale = DBC.decode(bus.Frame(0.0, 0x180, replay.resign(f, 0x4321, 0x1234, DBC)))
        self.assertNotEqual(stale.signals["raw_challenge"], 0x1234)
        _, data = DBC.encode("SupervisorCommand", alive_counter=4, action=3, challenge=0)
        estop = DBC.decode(bus.Frame(0.0, 0x180, data))
        self.assertEqual(replay.resign(estop, None, 0x0BEE, DBC), data)

    def test_an_extra_stop_after_a_feed_stall_is_inconclusive(self):
        """The hil_replay divergence: a STOPPING on fault_odometry_timeout the recording does
        not have. After a 400 ms stall of the feed (no odometry could go out) it is the host's;
        without one it is the controller's."""
        recorded = self.dut()
        tol = dict(self.TOL)
        for feed_stalls, inconclusive in (([(2.0, 2.4)], True), ([], False)):
            replayed = self.dut()
            for f in replayed:  # STOPPING with fault_odometry_timeout from 2.45 s
                if f.can_id == 0x200 and f.t >= 2.45:
                    cid, data = DBC.encode("ControllerStatus",
                                           alive_counter=f.signals["raw_alive_counter"],
                                           controller_state=2, fault_odometry_timeout=1)
                    f.data, f.signals = data, {}
                    DBC.decode(f)
            results = replay.compare(recorded, replayed, 0.0, tol, (0.1, 3.9))
            run = checks.Run(replayed, {}, 0.0, 4.0, Constraint(WHEELCHAIR), names=DBC.by_name)
            run.offset, run.feed_stalls = 0.0, feed_stalls
            why = replay._attribute(run, results, recorded, tol, stalls.Stalls(),
                                    {"timeouts": {"odometry_ms": 300}}, {})
            seq = next(r for r in results if r["name"] == "state_sequence")
            self.assertFalse(seq["passed"])
            self.assertEqual(bool(seq.get("inconclusive")), inconclusive, seq["message"])
            self.assertEqual(why is not None, inconclusive)

    def test_tolerance_file(self):
        tol = replay.load_tolerances(os.path.join(TOP, "tools/hil/replay_guest.toml"),
                                     {"time_ms": 5, "command_radps": None})
        self.assertEqual(tol["time_ms"], 5.0)
        self.assertEqual(tol["command_radps"], 0.5)  # from the file
        with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
            f.write("[replay]\ncommand_rad = 1\n")
        with self.assertRaises(ValueError):
            replay.load_tolerances(f.name)
        os.unlink(f.name)


class ReportTest(unittest.TestCase):
    def test_expected_failure_accounting(self):
        spec = {"name": "x", "path": __file__, "expect": "fail"}
        ok = {"name": "a", "kind": "g_le_0", "passed": True, "measured": 1, "bound": 0,
              "unit": "", "message": "m", "figures": {}}
        bad = dict(ok, passed=False)
        self.assertEqual(report.verdict(spec, [ok, bad], None), "xfail")
        self.assertEqual(report.verdict(spec, [ok], None), "xpass")
        self.assertEqual(report.verdict(dict(spec, expect="pass"), [ok, bad], None), "fail")
        self.assertEqual(report.verdict(spec, [bad], "could not start"), "error")
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "junit.xml")
            report.junit(path, [report.summary({"spec": spec, "results": [ok], "error": None,
                                                "duration_s": 1.0, "verdict": "xpass"})])
            root = ET.parse(path).getroot()
            self.assertEqual(root.get("failures"), "1")  # xpass: the expected_failure case


class ScenarioTest(unittest.TestCase):
    def test_library_loads_and_overrides_apply(self):
        lib = os.path.join(TOP, "tools/hil/scenarios")
        names = [n for n in sorted(os.listdir(lib)) if n.endswith(".toml") and n[0] != "_"]
        self.assertGreaterEqual(len(names), 20)
        for n in names:
            s = scenario.load(os.path.join(lib, n))
            config, _ = scenario.build_config(s, TOP)
            text = scenario.dump_toml(config)
            self.assertEqual(tomllib.loads(text), config)  # the writer round-trips
        s = scenario.load(os.path.join(lib, "normal_wheelchair.toml"))
        config, _ = scenario.build_config(s, TOP)
        self.assertEqual(config["timeouts"]["odometry_ms"], 300)   # from _guest.toml
        self.assertEqual(config["can"]["interface"], "vcan0")


if __name__ == "__main__":
    unittest.main()
