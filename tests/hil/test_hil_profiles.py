"""Unit tests of tclf-hil's drive-profile judging (tools/hil/profiles.py) on synthetic buses:
CiA 402 RPDO1 and ODrive Set_Input_Vel setpoints decoded into wheel speeds, paired per cycle and
judged by the same assertions as DriveCommand. No CAN needed:
    /usr/bin/python3 -m unittest tests/hil/test_hil_profiles.py -v
Each defect on the bus (a setpoint outside U, a nonzero setpoint a drive would run after a
fault, a malformed setpoint, a bad E2E frame) must make its assertion FAIL."""
import math
import os
import stat
import struct
import tempfile
import tomllib
import unittest

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
from tools.hil import bus, checks, profiles, scenario
from tools.hil.constraint import Constraint

DBC = bus.Dbc()
with open(os.path.join(TOP, "firmware/deploy/wheelchair.toml"), "rb") as f:
    WHEELCHAIR = tomllib.load(f)

# The [drive] table as `tclf-config-doc --effective` prints it (the schema's defaults).
CIA402 = {"profile": "cia402", "left_node_id": 1, "right_node_id": 2, "left_sign": 1,
          "right_sign": -1, "gear_ratio": 1.0, "encoder_increments_per_rev": 4096,
          "velocity_unit": "rpm", "rpdo_cob_id_base": 512, "tpdo_cob_id_base": 384,
          "master_node_id": 127, "cia402_monitoring": "required",
          "odrive_firmware": "0.6"}
ODRIVE = dict(CIA402, profile="odrive")
ENABLE_OPERATION, QUICK_STOP = 0x000F, 0x0002
RPM_PER_RADPS = 60.0 / (2.0 * math.pi)


class ServoBus:
    """A synthetic bus of one servo profile: the controller's setpoints at 100 Hz (left, then
    right 0.1 ms later), its ControllerStatus at 10 Hz."""

    def __init__(self, drive):
        self.layout = profiles.Layout(drive)
        self.frames, self.counter = [], 0

    def raw(self, t, can_id, data):
        f = DBC.decode(bus.Frame(t, can_id, bytes(data)))
        self.frames.append(f)
        return f

    def status(self, t, state):
        cid, data = DBC.encode("ControllerStatus", alive_counter=self.counter,
                               controller_state=state)
        self.counter = (self.counter + 1) % 15
        return self.raw(t, cid, data)

    def rpdo(self, t, node, controlword, rpm):
        return self.raw(t, 0x200 + node, struct.pack("<Hi", controlword, int(rpm)))

    def input_vel(self, t, node, turns_per_s):
        return self.raw(t, node << 5 | 0x0D, struct.pack("<ff", turns_per_s, 0.0))

    def wheels(self, t, left_radps, right_radps, controlword=ENABLE_OPERATION, skip=()):
        """One cycle's setpoints for wheel speeds in rad/s, in the drives' units and signs."""
        lay = self.layout
        for w, (node, radps) in enumerate(zip(lay.nodes, (left_radps, right_radps))):
            if w in skip:
                continue
            motor_turns = radps * lay.gear_ratio * lay.signs[w] / (2.0 * math.pi)
            if lay.profile == "cia402":
                self.rpdo(t + 1e-4 * w, node, controlword, round(motor_turns * 60.0))
            else:
                self.input_vel(t + 1e-4 * w, node, motor_turns)

    def run(self, t0, t1, command, state, **kw):
        k = 0
        while t0 + k * 0.01 < t1:
            t = t0 + k * 0.01
            left, right = command(t)
            self.wheels(t, left, right, **kw)
            if k % 10 == 0:
                self.status(t + 0.001, state(t))
            k += 1

    def judge(self, spec, events=None):
        self.frames.sort(key=lambda f: f.t)
        spec = dict(spec)
        spec.setdefault("name", spec["kind"])
        run = checks.Run(self.frames, events or {}, 0.0, self.frames[-1].t,
                         Constraint(WHEELCHAIR), names=DBC.by_name)
        profiles.adapt(run, self.layout)
        return profiles.judge(run, spec), run


def ev(t):
    return {"fault": {"label": "fault", "action": "mark", "t": t}}


class LayoutTest(unittest.TestCase):
    def test_ids_of_each_profile(self):
        co = profiles.Layout(CIA402)
        self.assertEqual(co.setpoint_ids, {0x201: 0, 0x202: 1})
        self.assertEqual(co.command_id, 0x201)
        self.assertNotIn(0x100, co.dut_ids)  # no DriveCommand in the servo profiles
        # NMT, SYNC, RPDO1, SDO requests and the controller's own heartbeat 0x700 + 127.
        self.assertTrue({0x000, 0x080, 0x200, 0x601, 0x77F}.issubset(co.dut_ids))
        self.assertFalse({0x181, 0x701, 0x581}.intersection(co.dut_ids))  # the drives' frames
        od = profiles.Layout(ODRIVE)
        self.assertEqual(od.setpoint_ids, {0x02D: 0, 0x04D: 1})
        self.assertIn(0x027, od.dut_ids)  # Set_Axis_State of node 1 (host)
        self.assertFalse({0x021, 0x029}.intersection(od.dut_ids))  # Heartbeat, encoder (axis)
        self.assertEqual(profiles.Layout({"profile": "tclf"}).dut_ids,
                         {0x100, 0x200, 0x280, 0x300, 0x380, 0x480})  # ReferenceStatus, FirmwareVersion

    def test_stop_event_ids_hold_every_frame_that_stops_or_starts_a_drive(self):
        """The runner decodes live only the IDs stop_event_ids names (runner.live_ids): a
        drive's boot-up, an NMT stop, an axis out of closed loop must be among them, and no
        other ID may change whether a drive runs its setpoints."""
        co = profiles.Layout(CIA402)
        self.assertEqual(co.stop_event_ids(), {0x000, 0x701, 0x702})  # NMT, the heartbeats
        od = profiles.Layout(ODRIVE)
        # Heartbeat 0x01, Estop 0x02, Set_Axis_State 0x07 of axes 1 and 2 (CANSimple)
        self.assertEqual(od.stop_event_ids(), {0x021, 0x022, 0x027, 0x041, 0x042, 0x047})
        closed_loop = struct.pack("<IBBBB", 0, 8, 0, 0, 0)
        samples = (b"", b"\x00", b"\x05", b"\x7f", b"\x01\x00", b"\x02\x01", b"\x80\x00",
                   struct.pack("<I", 8), struct.pack("<I", 1), bytes(8), closed_loop)
        for lay in (co, od):
            ids = lay.stop_event_ids()
            for cid in range(0x800):
                events = [lay.stop_event(cid, d) for d in samples]
                if cid not in ids:
                    self.assertFalse(any(events), f"{lay.profile}: 0x{cid:03X} {events}")
        self.assertEqual(co.stop_event(0x701, b"\x00"), {0: False})  # boot-up
        self.assertEqual(od.stop_event(0x047, struct.pack("<I", 1)), {1: False})  # IDLE
        self.assertEqual(od.stop_event(0x021, closed_loop), {0: True})

    def test_units_gear_and_sign(self):
        co = profiles.Layout(dict(CIA402, gear_ratio=10.0))
        # 600 motor rpm at gear 10 = 1 wheel turn/s; the right drive is mirrored.
        self.assertAlmostEqual(co.motor_to_wheel_radps(600, 0), 2 * math.pi)
        self.assertAlmostEqual(co.motor_to_wheel_radps(600, 1), -2 * math.pi)
        inc = profiles.Layout(dict(CIA402, velocity_unit="increments_per_s"))
        self.assertAlmostEqual(inc.motor_to_wheel_radps(4096, 0), 2 * math.pi)
        od = profiles.Layout(dict(ODRIVE, gear_ratio=2.0))
        self.assertAlmostEqual(od.motor_to_wheel_radps(-1.0, 1), math.pi)

    def test_scenario_profile_key_goes_into_the_config(self):
        config = {"drive": {"profile": "tclf"}}
        self.assertEqual(profiles.apply({"profile": "odrive"}, config), "odrive")
        self.assertEqual(config["drive"]["profile"], "odrive")
        config = {}
        self.assertEqual(profiles.apply({}, config), "tclf")
        self.assertEqual(config, {})  # a tclf scenario's config is left as it was
        with self.assertRaises(profiles.ProfileError):
            profiles.apply({"profile": "canopen"}, {})

    def test_effective_config_from_the_tool(self):
        with tempfile.TemporaryDirectory() as d:
            tool = os.path.join(d, "tclf-config-doc")
            with open(tool, "w") as f:
                f.write("#!/bin/sh\n[ \"$1\" = --effective ] || exit 2\n"
                        "printf '[drive]\\nprofile = \"cia402\"\\nleft_node_id = 5\\n"
                        "right_node_id = 6\\nleft_sign = 1\\nright_sign = 1\\n"
                        "gear_ratio = 2.0\\nencoder_increments_per_rev = 4096\\n"
                        "velocity_unit = \"rpm\"\\nrpdo_cob_id_base = 512\\n"
                        "tpdo_cob_id_base = 384\\nmaster_node_id = 127\\n'\n")
            os.chmod(tool, os.stat(tool).st_mode | stat.S_IXUSR)
            lay = profiles.setup({"profile": "cia402"}, {}, "unused.toml",
                                 {"controller": os.path.join(d, "tclf-controller")})
            self.assertEqual(lay.setpoint_ids, {0x205: 0, 0x206: 1})
            with self.assertRaises(profiles.ProfileError):  # the tool says another profile
                profiles.setup({"profile": "odrive"}, {}, "unused.toml",
                               {"controller": os.path.join(d, "tclf-controller")})

    def test_profile_scenarios_load(self):
        for name, profile in (("scenarios/normal_wheelchair_cia402", "cia402"),
                              ("scenarios/normal_wheelchair_odrive", "odrive"),
                              ("scenarios/cia402_drive_reboot", "cia402"),
                              ("scenarios/odrive_watchdog", "odrive"),
                              ("scenarios/cia402_heartbeat_stop", "cia402"),
                              ("pending/cia402_enable_refusal_reason", "cia402")):
            s = scenario.load(os.path.join(TOP, "tools/hil", name + ".toml"))
            config, _ = scenario.build_config(s, TOP)
            self.assertEqual(profiles.apply(s, config), profile)
            self.assertLessEqual(s["duration_s"], 15, name)


class Cia402Test(unittest.TestCase):
    def test_setpoints_in_u_pass_and_one_outside_fails(self):
        b = ServoBus(CIA402)
        b.run(0.0, 2.0, lambda t: (3.0, 4.0), lambda t: 1)
        r, run = b.judge({"kind": "g_le_0"})
        self.assertTrue(r["passed"], r["message"])
        self.assertEqual(len(run.commands), 200)
        left, right = run.commands[10][1:3]  # rpm-quantised, signs undone
        self.assertAlmostEqual(left, round(3.0 * RPM_PER_RADPS) / RPM_PER_RADPS)
        self.assertAlmostEqual(right, round(4.0 * RPM_PER_RADPS) / RPM_PER_RADPS)
        b.wheels(1.005, 3.0, 13.5)  # above wheel_speed_radps = 12.6
        r, _ = b.judge({"kind": "g_le_0"})
        self.assertFalse(r["passed"], r["message"])
        self.assertIn("RPDO1", r["message"])

    def test_mirrored_right_drive_is_read_with_its_sign(self):
        # 4 rad/s forward on the right wheel is -38 rpm on its mirrored drive; read without the
        # sign the chair would turn on the spot at -4 rad/s and the reverse limit would not hold.
        b = ServoBus(CIA402)
        b.run(0.0, 0.5, lambda t: (4.0, 4.0), lambda t: 1)
        _, run = b.judge({"kind": "g_le_0"})
        self.assertGreater(min(c[2] for c in run.commands), 3.9)
        self.assertTrue(any(f.can_id == 0x202 and struct.unpack("<Hi", f.data)[1] < 0
                            for f in b.frames))

    def test_zero_command_by_quick_stop_or_zero_velocity(self):
        b = ServoBus(CIA402)
        b.run(0.0, 1.0, lambda t: (3.0, 3.0), lambda t: 1)
        b.run(1.05, 2.0, lambda t: (3.0, 3.0), lambda t: 3, controlword=QUICK_STOP)
        r, _ = b.judge({"kind": "zero_command", "after": "fault", "within_ms": 100},
                       ev(1.0))
        self.assertTrue(r["passed"], r["message"])  # the drive runs no velocity in quick stop

    def test_nonzero_velocity_with_enable_operation_after_fault_fails(self):
        b = ServoBus(CIA402)
        b.run(0.0, 1.0, lambda t: (3.0, 3.0), lambda t: 1)
        b.run(1.05, 2.0, lambda t: (0.0, 0.0), lambda t: 3)
        b.wheels(1.5, 0.0, 2.0)  # one late nonzero setpoint the drive would run
        r, _ = b.judge({"kind": "zero_command", "after": "fault", "within_ms": 100},
                       ev(1.0))
        self.assertFalse(r["passed"], r["message"])

    def test_rebooted_node_counts_as_stopped_until_it_is_operational_again(self):
        b = ServoBus(CIA402)
        b.run(0.0, 1.0, lambda t: (3.0, 3.0), lambda t: 1)
        b.raw(1.0, 0x701, b"\x00")  # boot-up of the left drive: no RPDO1 to it any more
        b.run(1.01, 2.0, lambda t: (0.0, 0.0), lambda t: 3, skip=(0,))
        spec = {"kind": "zero_command", "after": "enable", "within_ms": 100,
                "after_frame": {"id": "0x701", "signal": "nmt_state", "value": 0}}
        events = {"enable": {"label": "enable", "action": "enable", "t": 0.0}}
        r, run = b.judge(spec, events)
        self.assertTrue(r["passed"], r["message"])
        self.assertTrue(run.commands[-1][1] == 0.0 and run.commands[-1][3] == 0)
        b.raw(1.5, 0x701, b"\x05")  # operational again, and the right drive still runs 2 rad/s
        b.wheels(1.6, 0.0, 2.0, skip=(0,))
        r, _ = b.judge(spec, events)
        self.assertFalse(r["passed"], r["message"])

    def test_nmt_stop_makes_the_held_setpoint_zero(self):
        b = ServoBus(CIA402)
        b.run(0.0, 1.0, lambda t: (3.0, 3.0), lambda t: 1)
        b.raw(1.0, 0x000, b"\x02\x00")  # NMT stop remote node, all nodes: no more RPDOs
        b.status(1.5, 3)
        r, _ = b.judge({"kind": "zero_command", "after": "fault", "within_ms": 50}, ev(0.995))
        self.assertTrue(r["passed"], r["message"])

    def test_e2e_valid_covers_tclf_frames_and_setpoint_form(self):
        b = ServoBus(CIA402)
        b.run(0.0, 1.0, lambda t: (1.0, 1.0), lambda t: 1)
        r, _ = b.judge({"kind": "e2e_valid"})
        self.assertTrue(r["passed"], r["message"])
        b.raw(0.505, 0x201, struct.pack("<Hh", ENABLE_OPERATION, 10))  # 4 bytes: wrong length
        r, _ = b.judge({"kind": "e2e_valid"})
        self.assertFalse(r["passed"], r["message"])
        self.assertIn("1 of", r["message"])
        b = ServoBus(CIA402)
        b.run(0.0, 1.0, lambda t: (1.0, 1.0), lambda t: 1)
        f = b.status(0.555, 1)
        f.data = bytes([f.data[0] ^ 0xFF]) + f.data[1:]
        DBC.decode(f)  # a ControllerStatus with a wrong CRC
        r, _ = b.judge({"kind": "e2e_valid"})
        self.assertFalse(r["passed"], r["message"])

    def test_no_gap_on_the_left_rpdo(self):
        b = ServoBus(CIA402)
        b.run(0.0, 1.0, lambda t: (1.0, 1.0), lambda t: 1)
        b.run(1.3, 2.0, lambda t: (1.0, 1.0), lambda t: 1)
        r, _ = b.judge({"kind": "no_gap", "max_ms": 100})
        self.assertFalse(r["passed"], r["message"])
        self.assertIn("0x201", r["message"])
        r, _ = b.judge({"kind": "no_gap", "max_ms": 400})
        self.assertTrue(r["passed"], r["message"])


class OdriveTest(unittest.TestCase):
    def test_setpoints_in_u_and_outside(self):
        b = ServoBus(ODRIVE)
        b.run(0.0, 1.0, lambda t: (2.0, -1.0), lambda t: 1)
        r, run = b.judge({"kind": "g_le_0"})
        self.assertTrue(r["passed"], r["message"])
        self.assertAlmostEqual(run.commands[5][1], 2.0, places=5)
        self.assertAlmostEqual(run.commands[5][2], -1.0, places=5)
        b.wheels(0.505, 13.0, 13.0)
        r, _ = b.judge({"kind": "g_le_0"})
        self.assertFalse(r["passed"], r["message"])

    def test_axis_idle_is_a_zero_command_and_closed_loop_rearms(self):
        b = ServoBus(ODRIVE)
        b.run(0.0, 1.0, lambda t: (2.0, 2.0), lambda t: 1)
        for node in (1, 2):  # Set_Axis_State IDLE, while the velocity stays
            b.raw(1.0, node << 5 | 0x07, struct.pack("<II", 1, 0))
        b.run(1.01, 1.5, lambda t: (2.0, 2.0), lambda t: 3)
        spec = {"kind": "zero_command", "after": "fault", "within_ms": 50}
        r, _ = b.judge(spec, ev(0.995))
        self.assertTrue(r["passed"], r["message"])
        b.raw(1.5, 1 << 5 | 0x07, struct.pack("<II", 8, 0))  # CLOSED_LOOP_CONTROL again
        b.run(1.51, 1.6, lambda t: (2.0, 2.0), lambda t: 3)
        r, _ = b.judge(spec, ev(0.995))
        self.assertFalse(r["passed"], r["message"])

    def test_one_axis_dropping_out_is_not_a_command_outside_u(self):
        # The left axis leaves closed loop (its watchdog) while the right one still follows:
        # the chair turns, but the controller kept sending a pair inside U. g_le_0 judges what
        # was sent; the driven pair is what zero_command sees.
        b = ServoBus(ODRIVE)
        b.run(0.0, 1.0, lambda t: (8.0, 8.0), lambda t: 1)  # 1.06 m/s straight: inside U
        b.raw(1.0, 0x021, struct.pack("<IBBBB", 0x800, 1, 0, 0, 0))  # axis 1: IDLE
        b.run(1.01, 1.2, lambda t: (8.0, 8.0), lambda t: 1)
        r, run = b.judge({"kind": "g_le_0"})
        self.assertTrue(r["passed"], r["message"])
        # Driven: (0, 8), a 2.1 rad/s turn outside U, which is the drive's doing.
        self.assertIn((0.0, 8.0), [(round(c[1], 5), round(c[2], 5)) for c in run.commands])
        b.wheels(1.205, 13.0, 13.0)  # and a pair really outside U still fails
        r, _ = b.judge({"kind": "g_le_0"})
        self.assertFalse(r["passed"], r["message"])

    def test_watchdog_heartbeat_starts_the_window(self):
        b = ServoBus(ODRIVE)
        b.run(0.0, 1.0, lambda t: (2.0, 2.0), lambda t: 1)
        # Heartbeat of axis 1: Axis_Error WATCHDOG_TIMER_EXPIRED, Axis_State IDLE.
        b.raw(1.0, 0x021, struct.pack("<IBBBB", 0x800, 1, 0, 0, 0))
        b.run(1.02, 1.5, lambda t: (0.0, 0.0), lambda t: 3)
        spec = {"kind": "state_within", "state": "fault", "within_ms": 100, "after": "start",
                "after_frame": {"id": "0x021", "signal": "Axis_State", "value": 1}}
        r, _ = b.judge(spec)
        self.assertTrue(r["passed"], r["message"])
        self.assertLess(r["measured"], 100)

    def test_nan_setpoint_is_malformed(self):
        b = ServoBus(ODRIVE)
        b.run(0.0, 1.0, lambda t: (1.0, 1.0), lambda t: 1)
        r, _ = b.judge({"kind": "e2e_valid"})
        self.assertTrue(r["passed"], r["message"])
        b.input_vel(0.505, 1, float("nan"))
        r, _ = b.judge({"kind": "e2e_valid"})
        self.assertFalse(r["passed"], r["message"])
        self.assertIn("nan", r["message"])


if __name__ == "__main__":
    unittest.main()
