#!/usr/bin/python3
"""Decode ODrive CANSimple frames from candump output.

    candump -L can0 | tools/dbc/odrive_candump_decode.py                  # firmware 0.6
    tools/dbc/odrive_candump_decode.py --firmware 0.5 --json log.txt     # ODrive v3.x
    tools/dbc/odrive_candump_decode.py --nodes 1,2 --strict < log.txt    # exit 1 on a bad frame

The messages of each firmware version are those of tools/dbc/odrive_cansimple_dbc.py (the data
the committed DBCs odrive_cansimple_fw0_5.dbc / _fw0_6.dbc are generated from). The 11-bit ID is
node_id << 5 | cmd_id, so a frame's message is cmd_id = ID & 0x1F at any node 0..63. A 29-bit
frame is never CANSimple here (ODrive 0.5 can be set to 29-bit IDs; tclf uses 11-bit ones). An
RTR frame, or a data frame of length 0, at a message ODrive sends is a request for it. A signal
the firmware reads only when the frame has its bytes (0.6 Clear_Errors' Identify) is decoded
when it is there; the DBCs, which have no optional signals, leave it out.
The controller's own frames (tools/dbc/tclf_candump_decode.py's controller_messages of
firmware/protocol/tclf.dbc: ControllerStatus, telemetry, SupervisorCommand) are named as such
and not counted by --strict unless they fail their own checks (--dbc none: CANSimple only).

Library use (tools/hil):
    import odrive_candump_decode as od
    d = od.decode_frame(0x02D, bytes.fromhex("0000004000000000"), firmware="0.6")
    d["node"], d["name"], d["signals"]["Input_Vel"], d["status"], d["text"]
"""
import argparse
import json
import os
import struct
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import odrive_cansimple_dbc as cansimple_dbc  # noqa: E402  (the message definitions)
import tclf_candump_decode as tclf_dbc  # noqa: E402  (candump parser, controller frames)
from canopen_candump_decode import frame_timestamp  # noqa: E402

FIRMWARES = cansimple_dbc.FIRMWARES
GOOD_STATUSES = ("ok", "request")


def _message_dict(m):
    """One Message as the dict tools/hil and this decoder read. Its optional signals (past the
    message's length, not in the DBC) come last, with "optional": True."""
    return {"name": m.name, "sender": m.sender, "dlc": m.length, "max_dlc": m.longest,
            "requestable": m.requestable,
            "signals": [{"name": s.name, "start": s.start, "length": s.length,
                         "signed": s.kind == "s", "float": s.kind == "f", "scale": s.scale,
                         "offset": 0.0, "unit": s.unit, "bitset": s.bitset,
                         "optional": s in m.optional}
                        for s in m.signals + m.optional],
            "values": {s.name: dict(s.choices) for s in m.signals + m.optional if s.choices}}


class CanSimple:
    """The message set of one firmware version."""

    def __init__(self, firmware="0.6"):
        if firmware not in FIRMWARES:
            raise ValueError(f"ODrive firmware {firmware!r}: expected one of {', '.join(FIRMWARES)}")
        self.firmware = firmware
        self.shift = cansimple_dbc.CMD_ID_BITS
        self.messages = {cid: _message_dict(m)
                         for cid, m in cansimple_dbc.MESSAGES[firmware].items()}
        self.by_name = {m["name"]: cid for cid, m in self.messages.items()}

    def can_id(self, node, name):
        return node << self.shift | self.by_name[name]

    def decode(self, can_id, data, extended=False, rtr=False):
        """One frame -> dict: node, cmd_id, name, status (ok, request, short, long, rtr,
        unknown-cmd, extended-id), signals {name: number}, raw {name: integer}, text."""
        data = bytes(data)
        out = {"can_id": can_id, "data": data.hex().upper(), "firmware": self.firmware,
               "extended": extended, "rtr": rtr, "signals": {}, "raw": {}}
        if extended or can_id > 0x7FF:
            out.update(node=None, cmd_id=None, name=None, status="extended-id",
                       text=f"{can_id:08X} not CANSimple (29-bit identifier)")
            return out
        node, cmd = can_id >> self.shift, can_id & ((1 << self.shift) - 1)
        out.update(node=node, cmd_id=cmd)
        msg = self.messages.get(cmd)
        if msg is None:
            out.update(name=None, status="unknown-cmd",
                       text=f"node {node} cmd 0x{cmd:02X} not in CANSimple fw {self.firmware}")
            return out
        out.update(name=msg["name"], sender=msg["sender"])
        asks = msg["sender"] == "ODrive" and msg["requestable"]
        if asks and (rtr or (not data and msg["dlc"])):
            out.update(status="request", text=f"node {node} {msg['name']} request "
                                              f"({'RTR' if rtr else 'empty frame'})")
            return out
        if rtr:  # at a message the host sends, or one ODrive sends only as an answer
            # 0.5.6 checks rtr for the Get_ messages only: it carries out a command sent as RTR
            # (ODrive Firmware/communication/can/can_simple.cpp:58-164 at fw-v0.5.6, do_command).
            why = ("fw 0.5.6 carries out the command all the same" if self.firmware == "0.5" and
                   msg["sender"] == "Host" else "nothing answers it")
            out.update(status="rtr", text=f"node {node} {msg['name']} RTR frame ({why})")
            return out
        status = "short" if len(data) < msg["dlc"] else "long" if len(data) > msg["max_dlc"] \
            else "ok"
        out.update(status=status, **self._values(msg, data, node))
        return out

    def _values(self, msg, data, node):
        bits = int.from_bytes(data, "little")
        signals, raws, parts = {}, {}, []
        for s in msg["signals"]:
            if s["start"] + s["length"] > 8 * len(data):
                continue  # not in this (short) frame
            raw = bits >> s["start"] & ((1 << s["length"]) - 1)
            if s["float"]:
                value = struct.unpack("<f", raw.to_bytes(4, "little"))[0]
            else:
                if s["signed"] and raw >> (s["length"] - 1):
                    raw -= 1 << s["length"]
                value = raw * s["scale"] if s["scale"] != 1 else raw
            signals[s["name"]], raws[s["name"]] = value, raw
            parts.append(f"{s['name']}={self._text(msg, s, raw, value)}")
        return {"signals": signals, "raw": raws,
                "text": " ".join([f"node {node} {msg['name']}"] + parts)}

    @staticmethod
    def _text(msg, s, raw, value):
        table = msg["values"].get(s["name"], {})
        if raw in table:
            return table[raw]
        if table and s["bitset"]:
            names = [table.get(1 << b, f"0x{1 << b:X}") for b in range(s["length"]) if raw >> b & 1]
            return "|".join(names)
        if table:
            return f"{raw} (unknown)"
        text = f"{value:.7g}" if isinstance(value, float) else str(value)
        return text + (f" {s['unit']}" if s["unit"] else "")


_SETS = {}


def decode_frame(can_id, data, firmware="0.6", extended=False, rtr=False):
    """One frame -> dict (see CanSimple.decode)."""
    if firmware not in _SETS:
        _SETS[firmware] = CanSimple(firmware)
    return _SETS[firmware].decode(can_id, data, extended, rtr)


def controller_frame(controller, frame):
    """The dict of a frame of the controller's own (tclf.dbc), or None."""
    if frame.extended or frame.error or frame.can_id not in controller:
        return None
    status, text = tclf_dbc.decode_text(controller, frame)
    return {"can_id": frame.can_id, "data": frame.data.hex().upper(), "node": None,
            "name": controller[frame.can_id]["name"], "service": "tclf",
            "status": "ok" if status in tclf_dbc.GOOD_STATUSES else status,
            "text": f"tclf {text}"}


def _parser():
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n", 1)[0], epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("files", nargs="*", help="candump logs (default: stdin)")
    parser.add_argument("--firmware", choices=FIRMWARES, default="0.6",
                        help="CANSimple version: 0.6 (ODrive Pro/S1, default) or 0.5 (ODrive v3.x)")
    parser.add_argument("--nodes", help="only these node IDs, e.g. 1,2 (every other frame, the "
                                        "controller's too, is skipped)")
    parser.add_argument("--dbc", default=tclf_dbc.DEFAULT_DBC,
                        help="the controller's DBC for its own frames (default "
                             "firmware/protocol/tclf.dbc; 'none': CANSimple only)")
    parser.add_argument("--json", action="store_true", help="one JSON object per frame")
    parser.add_argument("--strict", action="store_true",
                        help="exit 1 if any decoded frame is not ok or a request")
    return parser


def main(argv):
    parser = _parser()
    args = parser.parse_args(argv[1:])
    nodes = None
    if args.nodes:
        try:
            nodes = set(cansimple_dbc.parse_nodes(args.nodes))
        except ValueError as e:
            parser.error(str(e))
    controller = {}
    if args.dbc != "none" and (args.dbc != tclf_dbc.DEFAULT_DBC or os.path.exists(args.dbc)):
        controller = tclf_dbc.controller_messages(tclf_dbc.parse_dbc(args.dbc))
    cansimple = CanSimple(args.firmware)
    bad = 0
    for stream in tclf_dbc.open_logs(args.files):
        for line in stream:
            frame = tclf_dbc.parse_candump_frame(line)
            if frame is None:
                continue
            d = None if nodes is not None else controller_frame(controller, frame)
            if d is None and frame.error:
                d = {"can_id": frame.can_id, "node": None, "name": None, "status": "error-frame",
                     "text": f"error frame {frame.data.hex().upper()}"}
            if d is None:
                d = cansimple.decode(frame.can_id, frame.data, frame.extended, frame.rtr)
                if nodes is not None and d["node"] not in nodes:
                    continue
            bad += d["status"] not in GOOD_STATUSES
            if args.json:
                d.update(iface=frame.iface, t=frame_timestamp(line))
                print(json.dumps(d, sort_keys=True), flush=True)
            else:
                flag = "" if d["status"] in GOOD_STATUSES else f" [{d['status']}]"
                print(f"{frame.iface} {tclf_dbc.frame_id_text(frame)} {d['text']}{flag}",
                      flush=True)
    return 1 if args.strict and bad else 0


if __name__ == "__main__":
    sys.exit(tclf_dbc.run_cli(main))
