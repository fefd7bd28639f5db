"""Golden frames for tools/dbc/odrive_candump_decode.py and the generated ODrive DBCs
(tools/dbc/odrive_cansimple_dbc.py -> odrive_cansimple_fw0_5.dbc / _fw0_6.dbc), each frame
computed by hand from ODrive's CANSimple sources (derivations next to each frame), never produced
by the firmware's codec:
    /usr/bin/python3 -m unittest discover -s tests/tools -p 'test_odrive_decode.py' -v

CANSimple: 11-bit ID = node_id << 5 | cmd_id; little-endian; IEEE-754 single floats
(sign | 8-bit exponent, bias 127 | 23-bit fraction)."""
import json
import os
import re
import subprocess
import sys
import tempfile
import unittest

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(TOP, "tools", "dbc"))
import odrive_candump_decode as od  # noqa: E402
import odrive_cansimple_dbc as gen  # noqa: E402

DECODER = os.path.join(TOP, "tools", "dbc", "odrive_candump_decode.py")
GENERATOR = os.path.join(TOP, "tools", "dbc", "odrive_cansimple_dbc.py")


def frame(text, firmware="0.6", rtr=False):
    ident, _, body = text.partition("#")
    return od.decode_frame(int(ident, 16), bytes.fromhex(body), firmware,
                           extended=len(ident) > 3, rtr=rtr)


class Golden(unittest.TestCase):
    def test_set_input_vel_node1_2_rev_per_s(self):
        # ID = 1 << 5 | 0x0D = 0x2D. 2.0 = 1.0 x 2^1: sign 0, exponent 1 + 127 = 0x80, fraction 0
        # -> 0x40000000 -> LE 00 00 00 40; torque feed-forward 0.0 -> 00 00 00 00.
        for fw in od.FIRMWARES:
            d = frame("02D#0000004000000000", fw)
            self.assertEqual((d["node"], d["cmd_id"], d["name"], d["status"]),
                             (1, 0x0D, "Set_Input_Vel", "ok"))
            self.assertEqual(d["signals"], {"Input_Vel": 2.0, "Input_Torque_FF": 0.0})
            self.assertEqual(d["text"], "node 1 Set_Input_Vel Input_Vel=2 rev/s Input_Torque_FF=0 Nm")
        # Node 2: ID = 0x40 | 0x0D = 0x4D. -1.5 = -1.1b x 2^0: sign 1, exponent 0x7F, fraction
        # 0x400000 -> 1 01111111 1000...b = 0xBFC00000 -> 00 00 C0 BF.
        d = frame("04D#0000C0BF00000000")
        self.assertEqual((d["node"], d["signals"]["Input_Vel"]), (2, -1.5))

    def test_get_encoder_estimates(self):
        # ID = 1 << 5 | 0x09 = 0x29. Pos 1.5 rev = 0x3FC00000 -> 00 00 C0 3F; vel -0.25 rev/s =
        # -1.0 x 2^-2: sign 1, exponent 125 = 0x7D -> 1 01111101 0...b = 0xBE800000 -> 00 00 80 BE.
        d = frame("029#0000C03F000080BE")
        self.assertEqual((d["node"], d["name"], d["sender"]), (1, "Get_Encoder_Estimates", "ODrive"))
        self.assertEqual(d["signals"], {"Pos_Estimate": 1.5, "Vel_Estimate": -0.25})
        self.assertEqual(d["text"],
                         "node 1 Get_Encoder_Estimates Pos_Estimate=1.5 rev Vel_Estimate=-0.25 rev/s")
        # An empty data frame asks for the estimates too (0.5.6: `msg.rtr || msg.len == 0`).
        self.assertEqual(frame("029#")["status"], "request")

    def test_rtr_is_a_request_never_data(self):
        # candump prints an RTR as 029#R: a request of node 1's estimates, whatever its length.
        for fw in od.FIRMWARES:
            d = frame("029#", fw, rtr=True)
            self.assertEqual((d["status"], d["signals"], d["text"]),
                             ("request", {}, "node 1 Get_Encoder_Estimates request (RTR)"))
        # An RTR at a message the host sends asks for nothing: not ok, and never decoded.
        d = frame("02D#", rtr=True)
        self.assertEqual((d["name"], d["status"], d["signals"]), ("Set_Input_Vel", "rtr", {}))
        self.assertEqual(d["text"], "node 1 Set_Input_Vel RTR frame (nothing answers it)")
        # 0.5.6 runs a command that comes as RTR: do_command checks rtr only for Get_ messages
        # (ODrive Firmware/communication/can/can_simple.cpp:58-164 at fw-v0.5.6).
        self.assertEqual(frame("038#", "0.5", rtr=True)["text"],
                         "node 1 Clear_Errors RTR frame (fw 0.5.6 carries out the command all "
                         "the same)")

    def test_extended_ids_never_match(self):
        # 0x0000002D as a 29-bit ID has the numeric value of node 1 Set_Input_Vel: not CANSimple.
        for fw in od.FIRMWARES:
            d = frame("0000002D#0000004000000000", fw)
            self.assertEqual((d["status"], d["name"], d["node"], d["signals"]),
                             ("extended-id", None, None, {}))
        self.assertEqual(frame("12345678#00")["status"], "extended-id")

    def test_heartbeat_fw0_6_closed_loop(self):
        # ID = 0x21. Axis_Error u32 = 0 (00 00 00 00), Axis_State u8 = 8 CLOSED_LOOP_CONTROL,
        # Procedure_Result u8 = 0 SUCCESS, byte 6 bit 0 Trajectory_Done = 1, byte 7 reserved.
        d = frame("021#0000000008000100")
        self.assertEqual((d["node"], d["name"], d["status"]), (1, "Heartbeat", "ok"))
        self.assertEqual(d["signals"], {"Axis_Error": 0, "Axis_State": 8, "Procedure_Result": 0,
                                        "Trajectory_Done_Flag": 1})
        self.assertIn("Axis_State=CLOSED_LOOP_CONTROL", d["text"])

    def test_axis_states_per_firmware(self):
        # 5 (SENSORLESS_CONTROL of firmware 0.4) is in neither table; 14 ANTICOGGING_CALIBRATION
        # is 0.6 only. Heartbeat byte 4 = Axis_State.
        for fw in od.FIRMWARES:
            self.assertIn("Axis_State=5 (unknown)", frame("021#0000000005000000", fw)["text"])
        self.assertIn("Axis_State=ANTICOGGING_CALIBRATION", frame("021#000000000E000000")["text"])
        self.assertIn("Axis_State=14 (unknown)", frame("021#000000000E000000", "0.5")["text"])
        self.assertNotIn(5, gen.AXIS_STATE["0.5"])
        self.assertNotIn(5, gen.AXIS_STATE["0.6"])

    def test_heartbeat_watchdog_expired_per_firmware(self):
        # fw 0.6: ODrive.Error WATCHDOG_TIMER_EXPIRED = 0x01000000 -> 00 00 00 01; state 1 IDLE.
        d = frame("021#0000000101000000", "0.6")
        self.assertEqual(d["signals"]["Axis_Error"], 0x01000000)
        self.assertIn("Axis_Error=WATCHDOG_TIMER_EXPIRED Axis_State=IDLE", d["text"])
        # fw 0.5: Axis.Error WATCHDOG_TIMER_EXPIRED = 0x800 -> 00 08 00 00.
        d = frame("021#0008000001000000", "0.5")
        self.assertEqual(d["signals"]["Axis_Error"], 0x800)
        self.assertIn("Axis_Error=WATCHDOG_TIMER_EXPIRED Axis_State=IDLE", d["text"])
        # 0x03000000 = WATCHDOG_TIMER_EXPIRED | ESTOP_REQUESTED (a bit set).
        self.assertIn("Axis_Error=WATCHDOG_TIMER_EXPIRED|ESTOP_REQUESTED",
                      frame("021#0000000301000000")["text"])

    def test_heartbeat_layouts_differ_from_byte_5(self):
        # Bytes 40 00 00 00 | 01 | 01 | 01 | 80:
        # fw 0.6: Axis_Error 0x40 MISSING_INPUT, IDLE, Procedure_Result 1 BUSY, byte 6 bit 0
        #         Trajectory_Done 1, byte 7 reserved.
        # fw 0.5: Axis_Error 0x40 MOTOR_FAILED, IDLE, byte 5 motor flag 1, byte 6 encoder flag 1,
        #         byte 7 bit 0 controller flag 0, bit 7 trajectory done 1.
        d6 = frame("021#4000000001010180", "0.6")
        self.assertEqual(d6["signals"], {"Axis_Error": 0x40, "Axis_State": 1,
                                         "Procedure_Result": 1, "Trajectory_Done_Flag": 1})
        self.assertIn("Axis_Error=MISSING_INPUT", d6["text"])
        self.assertIn("Procedure_Result=BUSY", d6["text"])
        d5 = frame("021#4000000001010180", "0.5")
        self.assertEqual(d5["signals"], {"Axis_Error": 0x40, "Axis_State": 1, "Motor_Error_Flag": 1,
                                         "Encoder_Error_Flag": 1, "Controller_Error_Flag": 0,
                                         "Trajectory_Done_Flag": 1})
        self.assertIn("Axis_Error=MOTOR_FAILED", d5["text"])

    def test_clear_errors_per_firmware(self):
        # Clear_Errors: ID = 0x20 | 0x18 = 0x38.
        # 0.5.6: no data (can-protocol.csv), and any frame clears: do_command dispatches it
        # without looking at the length and the callback ignores the frame (ODrive
        # Firmware/communication/can/can_simple.cpp:143-144, 386-388 at fw-v0.5.6).
        for data in ("", "01", "0102030405060708"):
            d = frame(f"038#{data}", "0.5")
            self.assertEqual((d["name"], d["status"], d["signals"]), ("Clear_Errors", "ok", {}))
        # 0.6: byte 0 = Identify (ODriveArduino src/can_simple_messages.hpp:663-692,
        # msg_length = 1; ODriveResources examples/can_enumerate.py:53-59 sends 01 / 00 to
        # start / stop identifying), or no byte at all (ODriveResources
        # botwheel-explorer/bot_ctrl.py:91-95 sends data=b'').
        empty = frame("038#", "0.6")
        self.assertEqual((empty["name"], empty["status"], empty["signals"]),
                         ("Clear_Errors", "ok", {}))
        self.assertEqual(frame("038#00", "0.6")["status"], "ok")
        self.assertEqual(frame("038#01", "0.6")["signals"], {"Identify": 1})
        self.assertEqual(frame("038#0100", "0.6")["status"], "long")
        # The DBCs: 0 bytes for both, so DBC tools decode the empty frame too; Identify, an
        # optional signal, is in the message comment only.
        for fw in gen.FIRMWARES:
            self.assertIn("BO_ 56 Axis1_Clear_Errors: 0 Master\n\n",
                          gen.dbc_text(fw, gen.COMMITTED_NODES))

    def test_enable_sequence_commands(self):
        # Set_Controller_Mode node 2: ID = 2 << 5 | 0x0B = 0x4B; Control_Mode u32 = 2 VELOCITY,
        # Input_Mode u32 = 2 VEL_RAMP.
        d = frame("04B#0200000002000000")
        self.assertEqual((d["node"], d["signals"]), (2, {"Control_Mode": 2, "Input_Mode": 2}))
        self.assertIn("Control_Mode=VELOCITY_CONTROL Input_Mode=VEL_RAMP", d["text"])
        # Set_Axis_State node 1: ID = 0x27, Axis_Requested_State u32 = 8 CLOSED_LOOP_CONTROL, in 4
        # bytes (as tclf and ODrive's ROS node send it) or 8 (ODrive's DBC length).
        for data in ("08000000", "0800000000000000"):
            d = frame("027#" + data)
            self.assertEqual((d["name"], d["status"], d["signals"]["Axis_Requested_State"]),
                             ("Set_Axis_State", "ok", 8))
        self.assertEqual(frame("027#0800")["status"], "short")
        # Estop node 1: ID = 0x22, no data.
        self.assertEqual((frame("022#")["name"], frame("022#")["status"]), ("Estop", "ok"))

    def test_node_range_and_ids(self):
        # Node 63 heartbeat: 63 << 5 | 1 = 0x7E1; node 0 Set_Input_Vel: 0x00D.
        self.assertEqual(frame("7E1#0000000008000100")["node"], 63)
        self.assertEqual(frame("00D#0000004000000000")["node"], 0)
        cansimple = od.CanSimple("0.6")
        self.assertEqual(cansimple.can_id(1, "Set_Input_Vel"), 0x2D)
        self.assertEqual(cansimple.can_id(63, "Heartbeat"), 0x7E1)

    def test_version_specific_ids(self):
        # cmd 0x0A Get_Encoder_Count exists only in 0.5 (node 1: 0x2A); cmd 0x03 is Get_Error in
        # 0.6 and Get_Motor_Error (u64: can_simple.cpp sends 64 bits) in 0.5.
        self.assertEqual(frame("02A#0100000002000000", "0.6")["status"], "unknown-cmd")
        d = frame("02A#FFFFFFFF02000000", "0.5")
        self.assertEqual((d["name"], d["signals"]), ("Get_Encoder_Count",
                                                     {"Shadow_Count": -1, "Count_in_CPR": 2}))
        self.assertEqual(frame("023#0000000100000001", "0.6")["signals"],
                         {"Active_Errors": 0x01000000, "Disarm_Reason": 0x01000000})
        # Motor_Error bit 35 UNBALANCED_PHASES = 0x800000000 -> bytes 00 00 00 00 08 00 00 00.
        d = frame("023#0000000008000000", "0.5")
        self.assertEqual(d["signals"], {"Motor_Error": 0x800000000})
        self.assertIn("Motor_Error=UNBALANCED_PHASES", d["text"])
        # cmd 0x1F Enter_DFU_Mode is 0.6 only (node 1: 0x3F).
        self.assertEqual(frame("03F#", "0.6")["name"], "Enter_DFU_Mode")
        self.assertEqual(frame("03F#", "0.5")["status"], "unknown-cmd")

    def test_short_frames(self):
        self.assertEqual(frame("02D#00000040")["status"], "short")
        self.assertEqual(frame("02D#00000040")["signals"], {"Input_Vel": 2.0})
        self.assertEqual(frame("021#00000000")["status"], "short")


class GeneratedDbc(unittest.TestCase):
    """The committed DBCs are the generator's output, per node, with standard keywords only."""

    def test_committed_dbcs_are_the_generators_output(self):
        for fw in gen.FIRMWARES:
            with open(gen.committed_path(fw), encoding="ascii") as f:
                committed = f.read()
            self.assertEqual(committed, gen.dbc_text(fw, gen.COMMITTED_NODES),
                             f"{gen.committed_path(fw)} is stale: run "
                             "tools/dbc/odrive_cansimple_dbc.py --write")

    def test_every_message_once_per_node(self):
        # As ODrive's create_can_dbc.py: Axis<n>_<name> at n << 5 | cmd_id, sender
        # ODrive_Axis<n> or Master.
        for fw in gen.FIRMWARES:
            text = gen.dbc_text(fw, [1, 2, 63])
            bos = re.findall(r"^BO_ (\d+) Axis(\d+)_(\w+): (\d+) (\w+)$", text, re.M)
            self.assertEqual(len(bos), 3 * len(gen.MESSAGES[fw]))
            for fid, node, name, _, sender in bos:
                m = gen.MESSAGES[fw][int(fid) & 0x1F]
                self.assertEqual((int(fid) >> 5, name), (int(node), m.name))
                self.assertEqual(sender, f"ODrive_Axis{node}" if m.sender == "ODrive" else "Master")
            self.assertIn("BU_: Master ODrive_Axis1 ODrive_Axis2 ODrive_Axis63\n", text)

    def test_only_standard_keywords(self):
        # No attribute a DBC tool would not know (CANSimpleFirmware, SignalsOptional, BitSet):
        # the one attribute is Vector's GenMsgCycleTime, which cantools reads as cycle_time.
        for fw in gen.FIRMWARES:
            text = gen.dbc_text(fw, gen.COMMITTED_NODES)
            self.assertEqual(re.findall(r'^BA_DEF_ \w* *"(\w+)"', text, re.M), ["GenMsgCycleTime"])
            keywords = {line.split()[0] for line in text.splitlines()
                        if line and not line.startswith(" ")}
            self.assertLessEqual(keywords, {"VERSION", "NS_", "BS_:", "BU_:", "BO_", "CM_",
                                            "BA_DEF_", "BA_DEF_DEF_", "BA_", "VAL_",
                                            "SIG_VALTYPE_", "BO_TX_BU_"})

    def test_signals_fit_and_do_not_overlap(self):
        for fw in gen.FIRMWARES:
            for m in gen.MESSAGES[fw].values():
                used = 0
                for s in m.signals:
                    bits = ((1 << s.length) - 1) << s.start
                    self.assertFalse(used & bits, f"{m.name}.{s.name} overlaps")
                    self.assertLessEqual(s.start + s.length, 8 * m.length, s.name)
                    if s.kind == "f":
                        self.assertEqual(s.length, 32, s.name)
                    used |= bits
                self.assertLessEqual(m.length, m.longest, m.name)
                for s in m.optional:  # past the message's length, within its longest frame
                    bits = ((1 << s.length) - 1) << s.start
                    self.assertFalse(used & bits, f"{m.name}.{s.name} overlaps")
                    self.assertGreaterEqual(s.start, 8 * m.length, s.name)
                    self.assertLessEqual(s.start + s.length, 8 * m.longest, s.name)
                    used |= bits

    def test_generator_command_line(self):
        r = subprocess.run([sys.executable, GENERATOR, "--firmware", "0.5", "--nodes", "3"],
                           capture_output=True, text=True, check=False)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(r.stdout, gen.dbc_text("0.5", [3]))
        self.assertIn("BO_ 120 Axis3_Clear_Errors: 0 Master", r.stdout)  # 3 << 5 | 0x18
        r = subprocess.run([sys.executable, GENERATOR, "--nodes", "64"], capture_output=True,
                           text=True, check=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("expected 0..63", r.stderr)


class CommandLine(unittest.TestCase):
    LOG = ("(1765872000.000100) can0 038#00\n"
           "(1765872000.000200) can0 04B#0200000001000000\n"
           "(1765872000.000300) can0 027#08000000\n"
           "(1765872000.000400) can0 02D#0000004000000000\n"
           "(1765872000.000500) can0 021#0000000008000100\n"
           "(1765872000.000600) can0 029#R\n")

    def run_decoder(self, *args, log=None):
        with tempfile.NamedTemporaryFile("w", suffix=".log", delete=False) as f:
            f.write(log or self.LOG)
        try:
            return subprocess.run([sys.executable, DECODER, *args, f.name], capture_output=True,
                                  text=True, check=False)
        finally:
            os.unlink(f.name)

    def test_text_lines(self):
        r = self.run_decoder("--strict")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(r.stdout.splitlines(), [
            "can0 038 node 1 Clear_Errors Identify=0",
            "can0 04B node 2 Set_Controller_Mode Control_Mode=VELOCITY_CONTROL "
            "Input_Mode=PASSTHROUGH",
            "can0 027 node 1 Set_Axis_State Axis_Requested_State=CLOSED_LOOP_CONTROL",
            "can0 02D node 1 Set_Input_Vel Input_Vel=2 rev/s Input_Torque_FF=0 Nm",
            "can0 021 node 1 Heartbeat Axis_Error=NONE Axis_State=CLOSED_LOOP_CONTROL "
            "Procedure_Result=SUCCESS Trajectory_Done_Flag=1",
            "can0 029 node 1 Get_Encoder_Estimates request (RTR)"])

    def test_json_nodes_and_strict(self):
        r = self.run_decoder("--json", "--nodes", "2", "--firmware", "0.5")
        rows = [json.loads(line) for line in r.stdout.splitlines()]
        self.assertEqual([(row["node"], row["name"], row["firmware"]) for row in rows],
                         [(2, "Set_Controller_Mode", "0.5")])
        self.assertEqual(rows[0]["t"], 1765872000.0002)
        self.assertEqual(self.run_decoder("--strict", log="(1.0) can0 02D#0000\n").returncode, 1)
        # A 29-bit frame is not CANSimple: shown with its 8 digits, and bad under --strict.
        r = self.run_decoder("--strict", log="(1.0) can0 0000002D#0000004000000000\n")
        self.assertEqual((r.returncode, r.stdout), (1, "can0 0000002D 0000002D not CANSimple "
                                                       "(29-bit identifier) [extended-id]\n"))

    def test_controller_frames_in_a_mixed_log(self):
        # ControllerStatus 0x200 (in CANSimple: node 16 cmd 0, Get_Version), alive counter 1,
        # state idle: byte 1 = 0x01, bytes 2..7 = 0; byte 0 = CRC-8 SAE J1850 over the Data ID
        # 41472 = 0xA200 (tclf.dbc E2EDataID; low byte 00, high byte A2) and bytes 1..7 = 0x0C.
        # Named as the controller's own frame and not counted by --strict; with a wrong CRC it is.
        good = self.LOG + "(1765872000.000700) can0 200#0C01000000000000\n"
        r = self.run_decoder("--strict", log=good)
        self.assertEqual(r.returncode, 0, r.stdout)
        self.assertTrue(r.stdout.splitlines()[-1].startswith(
            "can0 200 tclf ControllerStatus [ok] crc=12 alive_counter=1 controller_state=idle"))
        bad = self.LOG + "(1765872000.000700) can0 200#0D01000000000000\n"
        r = self.run_decoder("--strict", log=bad)
        self.assertEqual(r.returncode, 1)
        self.assertIn("[wrong-crc]", r.stdout.splitlines()[-1])
        # --dbc none: CANSimple only, and so node 16's Get_Version.
        r = self.run_decoder("--dbc", "none", log=good)
        self.assertIn("node 16 Get_Version", r.stdout.splitlines()[-1])
        # --nodes leaves the controller's frames out, as every other node's.
        r = self.run_decoder("--nodes", "1", log=good)
        self.assertNotIn("ControllerStatus", r.stdout)

    def test_broken_pipe_is_quiet(self):
        # `decoder | head -n 1`: the reader goes away; no BrokenPipeError traceback.
        log = "".join(f"(1.{i:06d}) can0 02D#0000004000000000\n" for i in range(20000))
        with tempfile.NamedTemporaryFile("w", suffix=".log", delete=False) as f:
            f.write(log)
        try:
            p = subprocess.run(f"'{sys.executable}' '{DECODER}' '{f.name}' | head -n 1",
                               shell=True, capture_output=True, text=True, check=False)
        finally:
            os.unlink(f.name)
        self.assertEqual(p.stdout, "can0 02D node 1 Set_Input_Vel Input_Vel=2 rev/s "
                                   "Input_Torque_FF=0 Nm\n")
        self.assertEqual(p.stderr, "")

    def test_help(self):
        r = subprocess.run([sys.executable, DECODER, "--help"], capture_output=True, text=True,
                           check=False)
        self.assertEqual(r.returncode, 0)
        self.assertIn("--firmware", r.stdout)
        self.assertIn("node_id << 5 | cmd_id", r.stdout)


if __name__ == "__main__":
    unittest.main()
