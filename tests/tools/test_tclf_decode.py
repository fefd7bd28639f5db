"""tools/dbc/tclf_candump_decode.py: the candump forms, 29-bit and RTR frames, the controller's own
messages, the command line (--help, --strict, a reader that goes away). The E2E decoding of every
message is checked on the generator's sample log by tests/protocol/check_candump_decode.sh.
    /usr/bin/python3 -m unittest discover -s tests/tools -p 'test_tclf_decode.py' -v"""
import os
import subprocess
import sys
import tempfile
import unittest

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(TOP, "tools", "dbc"))
import tclf_candump_decode as tclf  # noqa: E402

DECODER = os.path.join(TOP, "tools", "dbc", "tclf_candump_decode.py")
# ControllerStatus 0x200, alive counter 1, state idle: byte 1 = 0x01, bytes 2..7 = 0, byte 0 =
# CRC-8 SAE J1850 over the Data ID 0xA200 (41472; low byte 00, high byte A2) and bytes 1..7:
# 0x0C (the CRC function is the one checked against the firmware's codec on the sample log).
STATUS = "0C01000000000000"


def run(*args, log=""):
    with tempfile.NamedTemporaryFile("w", suffix=".log", delete=False) as f:
        f.write(log)
    try:
        return subprocess.run([sys.executable, DECODER, *args, "--log", f.name],
                              capture_output=True, text=True, check=False)
    finally:
        os.unlink(f.name)


class Frames(unittest.TestCase):
    def test_candump_forms(self):
        p = tclf.parse_candump_frame
        f = p("(1.0) vcan0 110#0102030405060708")
        self.assertEqual((f.can_id, f.extended, f.rtr, f.data.hex()), (0x110, False, False,
                                                                       "0102030405060708"))
        # 8 hex digits: a 29-bit identifier, whatever its value.
        f = p("(1.0) vcan0 00000110#0102030405060708")
        self.assertEqual((f.can_id, f.extended), (0x110, True))
        f = p("  vcan0  00000110   [8]  01 02 03 04 05 06 07 08")
        self.assertEqual((f.can_id, f.extended), (0x110, True))
        # RTR: 110#R, 110#R8 (asks for 8 bytes), and "remote request" in the long form.
        self.assertEqual(p("(1.0) vcan0 110#R")[:6], ("vcan0", 0x110, b"", False, True, False))
        self.assertEqual(p("(1.0) vcan0 110#R8").dlc, 8)
        f = p("  vcan0  110   [8]  remote request")
        self.assertEqual((f.rtr, f.dlc, f.data), (True, 8, b""))
        # CAN FD (110##<flags><data>, "[08]") and error frames (CAN_ERR_FLAG 0x20000000).
        self.assertTrue(p("(1.0) vcan0 110##10102").fd)
        self.assertTrue(p("  vcan0  110  [08]  01 02 03 04 05 06 07 08").fd)
        self.assertTrue(p("(1.0) vcan0 20000004#0000000000000000").error)
        # candump -x: " R" after the frame, "RX - -" before the ID.
        self.assertEqual(p("(1.0) vcan0 110#0102 R").data, b"\x01\x02")
        self.assertEqual(p("  vcan0  RX - -  110   [2]  01 02").data, b"\x01\x02")
        self.assertIsNone(p("not a frame"))
        # The 3-tuple parser takes classic 11-bit data frames only.
        self.assertIsNone(tclf.parse_candump_line("(1.0) vcan0 00000110#0102030405060708"))
        self.assertIsNone(tclf.parse_candump_line("(1.0) vcan0 110#R"))
        self.assertEqual(tclf.parse_candump_line("(1.0) vcan0 110#01"), ("vcan0", 0x110, b"\x01"))

    def test_extended_and_rtr_never_decode(self):
        messages = tclf.parse_dbc(tclf.DEFAULT_DBC)
        data = bytes.fromhex(STATUS)
        self.assertEqual(tclf.decode(messages, 0x200, data)[:2], ("ControllerStatus", "ok"))
        # 0x110 is WheelOdometry's 11-bit ID: a 29-bit frame with the same number is not it.
        self.assertEqual(tclf.decode(messages, 0x110, data)[0], "WheelOdometry")
        self.assertEqual(tclf.decode(messages, 0x110, data, extended=True),
                         (None, "extended-id", []))
        self.assertEqual(tclf.decode(messages, 0x200, data, extended=True),
                         (None, "extended-id", []))
        self.assertEqual(tclf.decode(messages, 0x7FF, data), (None, "unknown-id", []))
        self.assertEqual(tclf.decode(messages, 0x200, b"", rtr=True), ("ControllerStatus", "rtr", []))

    def test_undefined_page_is_a_bad_frame(self):
        # FirmwareVersion 0x480 (Data ID 0xA480): page (byte 1, bits 4..7) 0..2 are the DBC's;
        # a frame with a right CRC and counter at page 5 is malformed, as cantools refuses it
        # ("expected multiplexer id 0, 1 or 2").
        messages = tclf.parse_dbc(tclf.DEFAULT_DBC)

        def frame(page):
            body = bytes([page << 4 | 1, 1, 2, 3, 0, 0, 0])
            return bytes([tclf.crc8_sae_j1850(bytes([0x80, 0xA4]) + body)]) + body

        name, status, fields = tclf.decode(messages, 0x480, frame(0))
        self.assertEqual((name, status), ("FirmwareVersion", "ok"))
        self.assertIn("version_patch=3", fields)
        name, status, fields = tclf.decode(messages, 0x480, frame(5))
        self.assertEqual((name, status), ("FirmwareVersion", "unknown-page"))
        self.assertFalse([f for f in fields if f.startswith("version_")], fields)
        self.assertEqual(run("--strict", log=f"(1.0) vcan0 480#{frame(5).hex()}\n").returncode, 1)

    def test_controller_messages(self):
        # What stays on the bus with any drive profile: no DRIVE sender or receiver.
        messages = tclf.parse_dbc(tclf.DEFAULT_DBC)
        own = tclf.controller_messages(messages)
        for cid in (0x180, 0x200, 0x300, 0x380):  # SupervisorCommand, ControllerStatus, telemetry
            self.assertIn(cid, own)
        for cid in (0x100, 0x110, 0x120, 0x400):  # DriveCommand, WheelOdometry, DriveStatus, sim
            self.assertIn(cid, messages)
            self.assertNotIn(cid, own)


class CommandLine(unittest.TestCase):
    def test_extended_rtr_and_strict(self):
        log = (f"(1.0) vcan0 200#{STATUS}\n"
               f"(1.1) vcan0 00000110#{STATUS}\n"
               "(1.2) vcan0 200#R\n"
               "(1.3) vcan0 110#R4\n")
        r = run(log=log)
        lines = r.stdout.splitlines()
        self.assertTrue(lines[0].startswith("vcan0 200 ControllerStatus [ok] crc=12 "), lines[0])
        self.assertEqual(lines[1], "vcan0 00000110 ? [extended-id] 29-bit frame, not a tclf frame "
                                   f"(tclf uses 11-bit IDs): {STATUS}")
        self.assertEqual(lines[2], "vcan0 200 ControllerStatus [RTR request, 0 bytes]")
        self.assertEqual(lines[3], "vcan0 110 WheelOdometry [RTR request, 4 bytes]")
        self.assertEqual(run("--strict", log=log).returncode, 1)  # the 29-bit frame
        self.assertEqual(run("--strict", log=log.replace("00000110", "200")).returncode, 0)

    def test_help(self):
        r = subprocess.run([sys.executable, DECODER, "--help"], capture_output=True, text=True,
                           check=False)
        self.assertEqual((r.returncode, r.stderr), (0, ""))
        self.assertIn("--strict", r.stdout)
        self.assertIn("29-bit", r.stdout)

    def test_broken_pipe_is_quiet(self):
        log = "".join(f"(1.{i:06d}) vcan0 200#{STATUS}\n" for i in range(20000))
        with tempfile.NamedTemporaryFile("w", suffix=".log", delete=False) as f:
            f.write(log)
        try:
            p = subprocess.run(f"'{sys.executable}' '{DECODER}' < '{f.name}' | grep -m 1 idle",
                               shell=True, capture_output=True, text=True, check=False)
        finally:
            os.unlink(f.name)
        self.assertIn("ControllerStatus [ok]", p.stdout)
        self.assertEqual(p.stderr, "")


if __name__ == "__main__":
    unittest.main()
