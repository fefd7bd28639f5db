"""Standard DBC tools against tclf's decoders: 1,000 random frames per DBC (tclf.dbc and the
generated ODrive DBCs of firmware 0.5 and 0.6, nodes 1 and 2), decoded by two third-party DBC
libraries and by tools/dbc/tclf_candump_decode.py / odrive_candump_decode.py; every signal's raw
and physical value and value-table name must agree, and 29-bit frames and RTR frames at the
same numeric IDs must NOT decode as the 11-bit messages.
    PYTHONPATH=tests/third_party/python \
        /usr/bin/python3 -m unittest discover -s tests/tools -p 'test_dbc_cross_decode.py' -v

The libraries; both are required (a missing one fails the test, it is never skipped):
  canmatrix  Debian python3-canmatrix (tools/lib/deps.sh installs it).
  cantools   not packaged by Debian 12: vendored in tests/third_party/python (its README says
             which version and why), reached through PYTHONPATH, which the CMake test sets.
             It loads every DBC with strict=True (overlapping signals and signals past the
             message's length are errors), and reads the generator's DBC back as the table.
Both read the DBC files themselves; tclf's decoders read tclf.dbc (tclf_candump_decode's own
parser) and ODrive's message data (odrive_cansimple_dbc.MESSAGES, which the DBCs are generated
from), so the check covers the DBC writer, the DBC text and the decoders at once."""
import math
import os
import random
import sys
import unittest

TOP = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(TOP, "tools", "dbc"))
import odrive_candump_decode as od  # noqa: E402
import odrive_cansimple_dbc as gen  # noqa: E402
import tclf_candump_decode as tclf  # noqa: E402

TCLF_DBC = os.path.join(TOP, "firmware", "protocol", "tclf.dbc")
FRAMES_PER_DBC = 1000
SEED = 20260601


class Refused(Exception):
    """The library refuses a frame of the message's length (cantools: an undefined page)."""


class Canmatrix:
    """canmatrix (Debian python3-canmatrix) behind the few calls the check needs."""

    def __init__(self):
        import logging
        logging.getLogger("canmatrix").setLevel(logging.ERROR)  # "ldf is not supported"
        import canmatrix
        import canmatrix.formats
        self.lib, self.formats = canmatrix, canmatrix.formats

    def load(self, path):
        return self.formats.loadp_flat(path)

    def lookup(self, db, can_id, extended):
        return db.frame_by_id(self.lib.ArbitrationId(can_id, extended=extended))

    @staticmethod
    def describe(msg):
        return msg.name, msg.size, {s.name: dict(s.values) for s in msg.signals}

    @staticmethod
    def decode(msg, data):
        """{signal: (raw, physical)}: the frame cut to the message's length (a DBC message of
        n bytes is in any frame of n bytes or more); None when the frame is shorter."""
        if len(data) < msg.size:
            return None
        return {k: (v.raw_value, float(v.phys_value)) for k, v in
                msg.decode(bytes(data[:msg.size])).items()}


class Cantools:
    """cantools (vendored, tests/third_party/python) behind the same calls."""

    def __init__(self):
        import cantools
        self.lib = cantools

    def load(self, path):
        return self.lib.database.load_file(path, strict=True)

    @staticmethod
    def lookup(db, can_id, extended):
        try:
            msg = db.get_message_by_frame_id(can_id)
        except KeyError:
            return None
        return msg if msg.is_extended_frame == extended else None

    @staticmethod
    def describe(msg):
        return msg.name, msg.length, {s.name: {int(k): str(v) for k, v in (s.choices or {}).items()}
                                      for s in msg.signals}

    @staticmethod
    def decode(msg, data):
        """As Canmatrix.decode: cantools cuts a longer frame to the message's length and refuses
        a shorter one (by default; 38.0.2 raises bitstruct's ValueError for it)."""
        if len(data) < msg.length:
            return None
        from cantools.database import DecodeError
        try:
            raw = msg.decode(bytes(data), decode_choices=False, scaling=False)
            phys = msg.decode(bytes(data), decode_choices=False, scaling=True)
        except DecodeError as e:
            raise Refused(str(e)) from None
        return {k: (raw[k], float(phys[k])) for k in raw}


def same_number(a, b):
    if isinstance(a, float) or isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b or math.isclose(a, b, rel_tol=1e-12)
    return a == b


# --- Frames ---------------------------------------------------------------------------------------
def random_data(rng, length, signals_with_choices):
    """Random bytes; half the time one signal holds one of its value-table raws."""
    data = bytearray(rng.randbytes(length))
    if signals_with_choices and rng.random() < 0.5:
        start, bits, raw = rng.choice(signals_with_choices)
        value = int.from_bytes(data, "little") & ~(((1 << bits) - 1) << start)
        value |= (raw & ((1 << bits) - 1)) << start
        value &= (1 << 8 * length) - 1  # a short frame keeps only its own bytes
        data = bytearray(value.to_bytes(length, "little"))
    return bytes(data)


def frames(rng, ids, lengths, choices, unknown_ids):
    """(kind, can_id, extended, rtr, data): 60 % data frames at the DBC's IDs (mostly of the
    message's length, some shorter or longer), 15 % the same numbers as 29-bit IDs, 15 % RTR
    frames at the DBC's IDs, 10 % 11-bit IDs the DBC does not have."""
    out = []
    for _ in range(FRAMES_PER_DBC):
        r = rng.random()
        cid = rng.choice(ids)
        length = lengths[cid]
        if r < 0.60:
            if rng.random() < 0.2:
                length = rng.randint(0, 8)
            out.append(("data", cid, False, False, random_data(rng, length, choices[cid])))
        elif r < 0.75:
            out.append(("extended", cid, True, False, rng.randbytes(max(length, 1))))
        elif r < 0.90:
            out.append(("rtr", cid, False, True, b""))
        else:
            out.append(("unknown", rng.choice(unknown_ids), False, False, rng.randbytes(8)))
    return out


def choice_bits(signals):
    """[(start, length, raw)] of every value-table entry of these (start, length, table)."""
    return [(start, length, raw) for start, length, table in signals for raw in table]


class CrossCheck:
    """The checks, for one reference library (a mixin: subclasses set REFERENCE and HOW, what
    to do when it cannot be imported)."""
    REFERENCE = None
    HOW = ""

    @classmethod
    def setUpClass(cls):
        try:
            cls.ref = cls.REFERENCE()
        except ImportError as e:  # required: a missing library is a failure, not a skip
            raise AssertionError(f"{e}: {cls.HOW}") from None

    def check_signals(self, where, ref_values, ref_choices, ours, our_tables):
        """ours: {signal: (raw, value, text)}; our_tables: the decoder's value tables."""
        self.assertEqual(set(ours), set(ref_values), where)
        self.assertEqual({k: v for k, v in ref_choices.items() if v}, our_tables, where)
        for name, (raw, phys) in ref_values.items():
            o_raw, o_value, o_text = ours[name]
            if isinstance(raw, float):  # an IEEE float signal: the libraries' raw is the float
                o_raw = o_value
            self.assertTrue(same_number(o_raw, raw), f"{where} {name}: raw {o_raw} != {raw}")
            self.assertTrue(same_number(o_value, phys), f"{where} {name}: {o_value} != {phys}")
            if raw in ref_choices.get(name, {}):
                self.assertEqual(o_text, ref_choices[name][raw], f"{where} {name}")

    def test_tclf_dbc(self):
        ours = tclf.parse_dbc(TCLF_DBC)
        db = self.ref.load(TCLF_DBC)
        ids = sorted(ours)
        lengths = {cid: ours[cid]["dlc"] for cid in ids}
        choices = {cid: choice_bits([(s["start"], s["length"], ours[cid]["values"].get(
            s["name"], {})) for s in ours[cid]["signals"]]) for cid in ids}
        unknown = [i for i in range(0x800) if i not in ours]
        seen = {"data": 0, "extended": 0, "rtr": 0, "unknown": 0, "compared": 0, "refused": 0}
        for kind, cid, ext, rtr, data in frames(random.Random(SEED), ids, lengths, choices,
                                                 unknown):
            seen[kind] += 1
            if kind == "data" and len(data) == 8 and ours[cid]["data_id"] is not None and \
                    data[7] & 1:  # half the E2E frames with a right CRC, so their status is seen
                did = ours[cid]["data_id"]
                data = bytes([tclf.crc8_sae_j1850(bytes([did & 0xFF, did >> 8]) + data[1:])]) + \
                    data[1:]
            where = f"tclf.dbc {kind} {cid:X}#{data.hex().upper()}"
            ref_msg = self.ref.lookup(db, cid, ext)
            name, status, _ = tclf.decode(ours, cid, data, ext, rtr)
            if kind in ("extended", "unknown"):
                self.assertIsNone(ref_msg, where)
                self.assertEqual((name, status),
                                 (None, "extended-id" if kind == "extended" else "unknown-id"),
                                 where)
                continue
            ref_name, ref_length, ref_choices = self.ref.describe(ref_msg)
            self.assertEqual(name, ref_name, where)
            if rtr:
                self.assertEqual(status, "rtr", where)  # an RTR frame carries no data
                continue
            if len(data) != 8:  # every tclf message is 8 bytes; the decoder takes no other
                self.assertEqual(status, "wrong-dlc", where)
                continue
            self.assertIn(status, ("ok", "wrong-crc", "invalid-counter", "unknown-page"), where)
            page_defined = tclf.page_defined(ours[cid], data)
            self.assertEqual(status == "unknown-page", not page_defined and status not in
                             ("wrong-crc", "invalid-counter"), where)
            try:
                ref_values = self.ref.decode(ref_msg, data)
            except Refused:  # cantools: a multiplexed message's page the DBC does not define
                self.assertFalse(page_defined, where)
                seen["refused"] += 1
                continue
            values = {s["name"]: (raw, value if not isinstance(value, str) else
                                  raw * s["scale"] + s["offset"], value)
                      for s, raw, value in tclf.signal_values(ours[cid], data)}
            self.check_signals(where, ref_values, ref_choices, values, ours[cid]["values"])
            seen["compared"] += 1
        self.assert_mix(seen)
        if isinstance(self.ref, Cantools):  # frames at undefined pages were refused
            self.assertGreaterEqual(seen["refused"], 20, seen)

    def assert_mix(self, seen):
        # The random mix did exercise each kind of frame.
        for kind, least in (("compared", 300), ("extended", 100), ("rtr", 100),
                            ("unknown", 50)):
            self.assertGreaterEqual(seen[kind], least, seen)

    def check_odrive(self, fw):
        path = gen.committed_path(fw)
        db = self.ref.load(path)
        table = gen.MESSAGES[fw]
        decoder_tables = {cid: m["values"] for cid, m in od.CanSimple(fw).messages.items()}
        ids = [n << 5 | cid for n in gen.COMMITTED_NODES for cid in table]
        lengths = {i: table[i & 0x1F].length for i in ids}
        choices = {i: choice_bits([(s.start, s.length, s.choices or {})
                                   for s in table[i & 0x1F].signals]) for i in ids}
        unknown = [n << 5 | c for n in gen.COMMITTED_NODES for c in range(32) if c not in table]
        seen = {"data": 0, "extended": 0, "rtr": 0, "unknown": 0, "compared": 0}
        for kind, cid, ext, rtr, data in frames(random.Random(SEED + len(fw)), ids, lengths,
                                                 choices, unknown):
            seen[kind] += 1
            where = f"fw {fw} {kind} {cid:X}#{data.hex().upper()}"
            ref_msg = self.ref.lookup(db, cid, ext)
            d = od.decode_frame(cid, data, fw, extended=ext, rtr=rtr)
            if kind == "extended":
                self.assertIsNone(ref_msg, where)
                self.assertEqual((d["status"], d["name"], d["signals"]),
                                 ("extended-id", None, {}), where)
                continue
            if kind == "unknown":
                self.assertIsNone(ref_msg, where)
                self.assertEqual(d["status"], "unknown-cmd", where)
                continue
            ref_name, ref_length, ref_choices = self.ref.describe(ref_msg)
            self.assertEqual(f"Axis{d['node']}_{d['name']}", ref_name, where)
            self.assertEqual(table[cid & 0x1F].length, ref_length, where)
            if rtr:
                self.assertIn(d["status"], ("request", "rtr"), where)
                self.assertEqual(d["signals"], {}, where)
                continue
            ref_values = self.ref.decode(ref_msg, data)
            if ref_values is None:  # shorter than the message
                self.assertIn(d["status"], ("short", "request"), where)
                continue
            if not data and d["status"] == "request":
                continue  # an empty frame at a message ODrive sends asks for it; no signals
            m = table[cid & 0x1F]
            self.assertEqual(d["status"], "ok" if len(data) <= m.longest else "long", where)
            texts = dict(part.split("=", 1) for part in d["text"].split()[3:] if "=" in part)
            values = {k: (d["raw"][k], v, texts[k]) for k, v in d["signals"].items()}
            # An optional signal (not in the DBC) is decoded exactly when the frame has it.
            self.assertEqual({s.name for s in m.optional if s.start + s.length <= 8 * len(data)},
                             {s.name for s in m.optional} & set(values), where)
            for s in m.optional:
                values.pop(s.name, None)
            self.check_signals(where, ref_values, ref_choices, values,
                               decoder_tables[cid & 0x1F])
            seen["compared"] += 1
        self.assert_mix(seen)

    def test_odrive_fw0_5_nodes_1_2(self):
        self.check_odrive("0.5")

    def test_odrive_fw0_6_nodes_1_2(self):
        self.check_odrive("0.6")

    def test_every_dbc_loads(self):
        for path in (TCLF_DBC, gen.committed_path("0.5"), gen.committed_path("0.6")):
            db = self.ref.load(path)
            self.assertIsNotNone(self.ref.lookup(db, 0x21 if "odrive" in path else 0x200, False))

    def test_empty_clear_errors(self):
        # Clear_Errors (0x18) at node 1 = 0x038: the empty frame is valid in 0.5.6 and 0.6
        # (odrive_cansimple_dbc.py names ODrive's sources), so the library decodes it, with no
        # signals, as does odrive_candump_decode; a 1-byte 0.6 frame adds Identify, which the
        # DBC, having no optional signals, leaves out.
        for fw in gen.FIRMWARES:
            db = self.ref.load(gen.committed_path(fw))
            msg = self.ref.lookup(db, 0x038, False)
            self.assertEqual(self.ref.describe(msg), ("Axis1_Clear_Errors", 0, {}), fw)
            for data in (b"", b"\x01"):
                self.assertEqual(self.ref.decode(msg, data), {}, fw)
            d = od.decode_frame(0x038, b"", fw)
            self.assertEqual((d["name"], d["status"], d["signals"]), ("Clear_Errors", "ok", {}))
            self.assertEqual(od.decode_frame(0x038, b"\x01", fw)["signals"],
                             {"Identify": 1} if fw == "0.6" else {})
            self.assertIsNone(self.ref.lookup(db, 0x038, True), fw)  # 29-bit: not CANSimple


class WithCanmatrix(CrossCheck, unittest.TestCase):
    REFERENCE = Canmatrix
    HOW = "install Debian's python3-canmatrix (tools/lib/deps.sh TCLF_BUILD_PACKAGES)"


class WithCantools(CrossCheck, unittest.TestCase):
    REFERENCE = Cantools
    HOW = ("run with PYTHONPATH=tests/third_party/python (the vendored cantools; ctest sets it) "
           "and Debian's python3-bitstruct, python3-diskcache, python3-can and "
           "python3-typing-extensions (tools/lib/deps.sh TCLF_BUILD_PACKAGES)")

    def test_strict_refuses_a_signal_past_the_length(self):
        # The strict load is what makes "loads" mean something: Identify written as a DBC
        # signal of the 0-byte Clear_Errors does not fit and is refused (non-strict loads it).
        good = gen.dbc_text("0.6", [1])
        head = "BO_ 56 Axis1_Clear_Errors: 0 Master\n"
        self.assertIn(head, good)
        bad = good.replace(head, head + ' SG_ Identify : 0|8@1+ (1,0) [0|255] "" ODrive_Axis1\n')
        load = self.ref.lib.database.load_string
        with self.assertRaisesRegex(self.ref.lib.database.Error, "Identify does not fit"):
            load(bad, database_format="dbc", strict=True)
        load(bad, database_format="dbc", strict=False)

    def test_generated_dbc_is_the_table(self):
        # The generator's DBC for other nodes (the edges 0 and 63: IDs 0x000..0x7FF), loaded
        # strictly, holds each message of the table as the decoder knows it: ID, length,
        # sender, every signal's layout, sign, type, scale, unit and value table, cycle time.
        for fw in gen.FIRMWARES:
            db = self.ref.lib.database.load_string(gen.dbc_text(fw, [0, 63]),
                                                   database_format="dbc", strict=True)
            self.assertEqual(len(db.messages), 2 * len(gen.MESSAGES[fw]), fw)
            for node in (0, 63):
                for cmd, m in gen.MESSAGES[fw].items():
                    msg = db.get_message_by_frame_id(node << 5 | cmd)
                    where = f"fw {fw} {msg.name}"
                    axis = f"ODrive_Axis{node}"
                    senders = {axis if m.sender == "ODrive" else gen.HOST} | \
                        ({gen.HOST} if m.host_sends_too else set())  # BO_TX_BU_
                    self.assertEqual((msg.name, msg.length, msg.is_extended_frame,
                                      set(msg.senders), msg.cycle_time or 0),
                                     (f"Axis{node}_{m.name}", m.length, False, senders,
                                      m.cycle_ms), where)
                    self.assertEqual(
                        [(s.name, s.start, s.length, s.byte_order, s.is_signed, s.is_float,
                          s.scale, s.offset, s.unit or "",
                          {int(k): str(v) for k, v in (s.choices or {}).items()})
                         for s in msg.signals],
                        [(s.name, s.start, s.length, "little_endian", s.kind in "sf",
                          s.kind == "f", s.scale, 0, s.unit, dict(s.choices or {}))
                         for s in m.signals], where)


if __name__ == "__main__":
    unittest.main()
