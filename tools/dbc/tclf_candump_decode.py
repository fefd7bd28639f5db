#!/usr/bin/python3
"""Decode candump output with the tclf DBC (standard library only).

    candump -L vcan0 | tools/dbc/tclf_candump_decode.py
    candump -c -a vcan0 | tools/dbc/tclf_candump_decode.py firmware/protocol/tclf.dbc
    tools/dbc/tclf_candump_decode.py --strict < log.txt   # exit 1 on any bad or unknown frame

Reads the DBC's BO_/SG_/VAL_ lines and the E2EDataID attribute, checks each frame's E2E CRC
(CRC-8 SAE J1850 over Data ID low byte, high byte, then bytes 1..7) and alive counter, and prints
one line per frame: name, E2E result, then signal=value (value-table names where defined).
Handles the `candump -L` form "(time) vcan0 110#0102..." and the default/-a/-c form
"vcan0  110   [8]  01 02 ...". A 29-bit identifier (8 hex digits: 00000110#...) never matches
an 11-bit message of the DBC (a DBC marks 29-bit messages with bit 31 of the BO_ ID): tclf uses
11-bit IDs only, so such a frame is shown as an extended frame that is not tclf's. An RTR frame
(110#R, 110#R4) is shown as an RTR request, never decoded as data. Only little-endian (Intel)
signals, which is all tclf uses; multiplexed messages (M / mN signals) print the signals of the
frame's page, and a page the DBC does not define is a bad frame (unknown-page), as DBC tools
such as cantools refuse it.

Library use (tools/hil, tools/demo.sh, the CANopen and ODrive decoders):
    messages = parse_dbc(DEFAULT_DBC)
    frame = parse_candump_frame(line)     # Frame(iface, can_id, data, extended, rtr, fd, ...)
    name, status, fields = decode(messages, frame.can_id, frame.data, frame.extended, frame.rtr)
"""
import argparse
import os
import re
import sys
from typing import NamedTuple

HERE = os.path.dirname(os.path.abspath(__file__))
# The source tree's DBC, else the installed one (package tclf-tools: /usr/share/tclf/tools/ holds
# this script, /usr/share/tclf/dbc/ the DBCs).
DEFAULT_DBC = next((path for path in (os.path.join(HERE, "..", "..", "firmware", "protocol", "tclf.dbc"),
                                      os.path.join(HERE, "..", "dbc", "tclf.dbc"))
                    if os.path.exists(path)),
                   os.path.join(HERE, "..", "..", "firmware", "protocol", "tclf.dbc"))

# DBC BO_ IDs: bit 31 set = 29-bit identifier (the DBC convention, e.g. Vector CANdb++).
DBC_EXTENDED_FLAG = 0x80000000
# SocketCAN error frames carry CAN_ERR_FLAG in the printed 8-digit ID (linux/can.h).
CAN_ERR_FLAG = 0x20000000
# The node of tclf.dbc whose link a drive profile (cia402, odrive) replaces by its own messages.
DRIVE_NODE = "DRIVE"


def crc8_sae_j1850(data, crc=0xFF):
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def parse_dbc(path):
    """{BO_ ID: message}; a 29-bit message's key has bit 31 set, as in the DBC."""
    messages = {}
    current = None
    bo = re.compile(r"^BO_ (\d+) (\w+): (\d+) (\w+)")
    sg = re.compile(r"^ SG_ (\w+)(?: (M|m\d+))? : (\d+)\|(\d+)@([01])([+-]) \(([^,]+),([^)]+)\) "
                    r"\[([^|]+)\|([^\]]+)\] \"([^\"]*)\"\s*(.*)$")
    ba = re.compile(r'^BA_ "E2EDataID" BO_ (\d+) (\d+);')
    val = re.compile(r"^VAL_ (\d+) (\w+) (.*) ;")
    with open(path, encoding="ascii") as dbc:
        for line in dbc:
            line = line.rstrip("\n")
            if m := bo.match(line):
                current = {"name": m[2], "signals": [], "data_id": None, "values": {},
                           "dlc": int(m[3]), "sender": m[4], "receivers": set()}
                messages[int(m[1])] = current
            elif (m := sg.match(line)) and current is not None:
                if m[5] != "1":
                    raise SystemExit(f"{m[1]}: big-endian signals are not supported")
                receivers = {r for r in re.split(r"[,\s]+", m[12].strip()) if r}
                current["receivers"] |= receivers
                current["signals"].append({
                    "name": m[1], "multiplex": m[2] or "", "start": int(m[3]),
                    "length": int(m[4]), "signed": m[6] == "-", "scale": float(m[7]),
                    "offset": float(m[8]), "minimum": float(m[9]), "maximum": float(m[10]),
                    "unit": m[11]})
            elif m := ba.match(line):
                messages[int(m[1])]["data_id"] = int(m[2])
            elif m := val.match(line):
                table = dict((int(raw), name) for raw, name in re.findall(r'(-?\d+) "([^"]*)"', m[3]))
                messages[int(m[1])]["values"][m[2]] = table
            elif not line.strip():
                current = None
    return messages


def controller_messages(messages):
    """The messages of tclf.dbc that stay on the bus whatever the drive profile: those neither
    sent nor received by the DRIVE node (ControllerStatus, telemetry, SupervisorCommand, ...).
    {11-bit ID: message}: the CANopen and ODrive decoders name these frames instead of calling
    them unknown."""
    return {cid: m for cid, m in messages.items()
            if not cid & DBC_EXTENDED_FLAG and m["sender"] != DRIVE_NODE
            and DRIVE_NODE not in m["receivers"]}


class Frame(NamedTuple):
    iface: str
    can_id: int       # without flags: 11 or 29 bits (error frames: the error class bits)
    data: bytes       # empty for an RTR frame
    extended: bool = False
    rtr: bool = False
    fd: bool = False
    error: bool = False
    dlc: int = 0      # the length field: the data length, or the length an RTR frame asks for


ANSI = re.compile(r"\x1b\[[0-9;]*m")
# candump -L / log form (can-utils lib.c snprintf_canframe): ID#DATA, ID#R[len], ID##<flags>DATA,
# an optional _<raw DLC> after 8 data bytes, and " T" / " R" with candump -x.
LOG_FORM = re.compile(r"^\(\S+\)\s+(\S+)\s+([0-9A-Fa-f]+)#(#?)(R[0-9A-Fa-f]?|[0-9A-Fa-f.]*)"
                      r"(?:_[0-9A-Fa-f])?(?:\s+[TR])?\s*$")
# Default / -a / -c / -t / -x form (snprintf_long_canframe): "iface  ID   [len]  AA BB ...",
# "iface  ID   [len]  remote request"; CAN FD prints the length in two digits ("[12]"), -8
# prints the raw DLC in braces ("{F}"), -x puts "RX - -" before the ID.
TEXT_FORM = re.compile(r"^\s*(?:\(\S+\)\s+)?(\S+)\s+(?:[RT]X\s+[-A-Z]\s+[-A-Z]\s+)?"
                       r"([0-9A-Fa-f]+)\s+(\[\d{1,2}\]|\{[0-9A-Fa-f]\})"
                       r"\s+(remote request|(?:[0-9A-Fa-f]{2}\s*)*)")


def _frame(iface, ident, data, rtr=False, fd=False, dlc=None):
    value = int(ident, 16)
    extended = len(ident) > 3  # candump prints 3 digits for 11-bit, 8 for 29-bit identifiers
    error = extended and bool(value & CAN_ERR_FLAG)
    can_id = value & 0x1FFFFFFF & ~CAN_ERR_FLAG if extended else value & 0x7FF
    return Frame(iface, can_id, data, extended and not error, rtr, fd, error,
                 len(data) if dlc is None else dlc)


def parse_candump_frame(line):
    """One line of candump output -> Frame, or None when the line holds no frame."""
    line = ANSI.sub("", line)
    if m := LOG_FORM.match(line):
        body = m[4]
        if body.startswith("R"):
            return _frame(m[1], m[2], b"", rtr=True, dlc=int(body[1:] or "0", 16))
        if m[3]:  # CAN FD: the first digit is the flags nibble
            return _frame(m[1], m[2], bytes.fromhex(body[1:].replace(".", "")), fd=True)
        return _frame(m[1], m[2], bytes.fromhex(body.replace(".", "")))
    if m := TEXT_FORM.match(line):
        fd = m[3].startswith("[") and len(m[3]) == 4  # "[08]": CAN FD
        length = min(int(m[3][1:-1], 16 if m[3].startswith("{") else 10), 64 if fd else 8)
        if m[4] == "remote request":
            return _frame(m[1], m[2], b"", rtr=True, dlc=length)
        data = bytes.fromhex("".join(m[4].split()))[:length]
        return _frame(m[1], m[2], data, fd=fd)
    return None


def parse_candump_line(line):
    """(iface, can_id, data) of a classic 11-bit data frame, else None (29-bit, RTR, CAN FD and
    error frames are left out: use parse_candump_frame for them)."""
    frame = parse_candump_frame(line)
    if frame is None or frame.extended or frame.rtr or frame.fd or frame.error:
        return None
    return frame.iface, frame.can_id, frame.data


def signal_values(msg, data):
    """(signal, raw, value) for each signal of msg in an 8-byte frame: value is the physical value
    raw * scale + offset, or the value-table name where the DBC names raw (e.g. "not_available").
    A multiplexed message's "mN" signals count only in frames whose "M" signal is N."""
    bits = int.from_bytes(data, "little")
    values = []
    page = "".join(f"m{(bits >> s['start']) & ((1 << s['length']) - 1)}"
                   for s in msg["signals"] if s["multiplex"] == "M")
    for s in msg["signals"]:
        if s["multiplex"] not in ("", "M", page):
            continue
        raw = (bits >> s["start"]) & ((1 << s["length"]) - 1)
        if s["signed"] and raw >> (s["length"] - 1):
            raw -= 1 << s["length"]
        name = msg["values"].get(s["name"], {}).get(raw)
        values.append((s, raw, name if name is not None else raw * s["scale"] + s["offset"]))
    return values


def page_defined(msg, data):
    """False when msg is multiplexed and the frame's "M" value is none of its "mN" pages."""
    bits = int.from_bytes(data, "little")
    pages = {s["multiplex"] for s in msg["signals"] if s["multiplex"] not in ("", "M")}
    mux = [s for s in msg["signals"] if s["multiplex"] == "M"]
    return not (mux and pages) or \
        f"m{(bits >> mux[0]['start']) & ((1 << mux[0]['length']) - 1)}" in pages


# Statuses of decode() that are no fault of the frame: --strict counts every other one.
GOOD_STATUSES = ("ok", "rtr")


def decode(messages, can_id, data, extended=False, rtr=False, fd=False):
    """(name or None, status, ["signal=value", ...]). status: ok, rtr (a remote request: no data
    to decode), unknown-id (an 11-bit ID the table lacks), extended-id (a 29-bit ID the table
    lacks: every one for tclf.dbc, whose messages are 11-bit), wrong-dlc, wrong-crc,
    invalid-counter, unknown-page (a multiplexed message's page the DBC does not define), fd-frame
    (tclf is classic CAN)."""
    msg = messages.get(can_id | DBC_EXTENDED_FLAG if extended else can_id)
    if msg is None:
        return None, "extended-id" if extended else "unknown-id", []
    if rtr:
        return msg["name"], "rtr", []
    if fd:
        return msg["name"], "fd-frame", []
    if len(data) != 8:
        return msg["name"], "wrong-dlc", []
    status = "ok"
    if msg["data_id"] is not None:
        did = msg["data_id"]
        if crc8_sae_j1850(bytes([did & 0xFF, did >> 8]) + data[1:]) != data[0]:
            status = "wrong-crc"
    if status == "ok" and (data[1] & 0x0F) == 15:
        status = "invalid-counter"
    if status == "ok" and not page_defined(msg, data):
        status = "unknown-page"
    fields = []
    for s, _, value in signal_values(msg, data):
        text = value if isinstance(value, str) else f"{value:.10g}" + (s["unit"] and f" {s['unit']}")
        fields.append(f"{s['name']}={text}")
    return msg["name"], status, fields


def frame_id_text(frame):
    """The ID as candump prints it: 3 hex digits for 11-bit, 8 for 29-bit identifiers."""
    if frame.error:
        return f"{frame.can_id | CAN_ERR_FLAG:08X}"
    return f"{frame.can_id:08X}" if frame.extended else f"{frame.can_id:03X}"


def decode_text(messages, frame):
    """(status, the text after the ID) of one frame, for this decoder's output lines."""
    if frame.error:
        return "error-frame", f"? [error-frame] {frame.data.hex().upper()}"
    name, status, fields = decode(messages, frame.can_id, frame.data, frame.extended, frame.rtr,
                                  frame.fd)
    if status == "rtr":
        return status, f"{name} [RTR request, {frame.dlc} bytes]"
    if status == "extended-id":
        why = ("not in the DBC" if any(cid & DBC_EXTENDED_FLAG for cid in messages) else
               "not a tclf frame (tclf uses 11-bit IDs)")
        what = "RTR request" if frame.rtr else frame.data.hex().upper()
        return status, f"? [extended-id] 29-bit frame, {why}: {what}"
    return status, " ".join([f"{name or '?'} [{status}]"] + fields)


def run_cli(main, argv=None):
    """Run a decoder's main(argv) -> exit status, quietly when the reader goes away (e.g.
    `... | grep -m 1 X`): no BrokenPipeError traceback, no error at exit."""
    try:
        status = main(sys.argv if argv is None else argv)
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        # Python's own advice (docs: signal, "Note on SIGPIPE"): point stdout at /dev/null so the
        # interpreter's final flush does not raise again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        return 130


def open_logs(paths):
    return [open(p, encoding="ascii", errors="replace") for p in paths] or [sys.stdin]


def main(argv):
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n", 1)[0],
        epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dbc", nargs="?", default=DEFAULT_DBC,
                        help="the DBC (default: firmware/protocol/tclf.dbc)")
    parser.add_argument("--log", action="append", default=[], metavar="FILE",
                        help="candump log to read (repeatable; default: stdin)")
    parser.add_argument("--strict", action="store_true",
                        help="exit 1 if any frame is unknown, malformed or fails its E2E check "
                             "(RTR requests do not count)")
    args = parser.parse_args(argv[1:])
    messages = parse_dbc(args.dbc)
    bad = 0
    for stream in open_logs(args.log):
        for line in stream:
            frame = parse_candump_frame(line)
            if frame is None:
                continue
            status, text = decode_text(messages, frame)
            bad += status not in GOOD_STATUSES
            print(f"{frame.iface} {frame_id_text(frame)} {text}", flush=True)
    return 1 if args.strict and bad else 0


if __name__ == "__main__":
    sys.exit(run_cli(main))
