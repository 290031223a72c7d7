"""The ctypes wire types match docs/protocol/layout.json field for field.

The same table is checked against the Rust types by the Rust test
`wire::tests::layout_json_in_docs_matches_the_code`, so the two languages
cannot drift apart.
"""

import ctypes
import json
import pathlib
import unittest

from auvsim_fed import wire

LAYOUT = pathlib.Path(__file__).resolve().parents[2] / "docs" / "protocol" / "layout.json"

SCALARS = {
    "u8": ctypes.c_uint8, "u16": ctypes.c_uint16, "u32": ctypes.c_uint32, "u64": ctypes.c_uint64,
    "i64": ctypes.c_int64, "f64": ctypes.c_double,
}


class LayoutTest(unittest.TestCase):
    def setUp(self):
        self.table = json.loads(LAYOUT.read_text())
        self.by_name = {t.type_name(): t for t in wire.ALL_TYPES}

    def test_protocol_version(self):
        self.assertEqual(self.table["protocol"], wire.PROTOCOL_VERSION)

    def test_every_type_has_the_same_size_alignment_and_fields(self):
        names = [t["type_name"] for t in self.table["types"]]
        self.assertEqual(names, [t.type_name() for t in wire.ALL_TYPES])
        for t in self.table["types"]:
            py = self.by_name[t["type_name"]]
            self.assertEqual(ctypes.sizeof(py), t["size"], t["type_name"])
            self.assertEqual(ctypes.alignment(py), t["align"], t["type_name"])
            fields = [f[0] for f in py._fields_]
            self.assertEqual(fields, [f["name"] for f in t["fields"]], t["type_name"])
            for f, (name, ty) in zip(t["fields"], py._fields_):
                where = f"{t['type_name']}.{name}"
                self.assertEqual(getattr(py, name).offset, f["offset"], where)
                self.assertEqual(getattr(py, name).size, f["size"], where)
                self.assertEqual(ctypes.sizeof(ty), f["size"], where)
                scalar = f["ty"]
                if scalar in SCALARS:
                    self.assertIs(ty, SCALARS[scalar], where)
                elif scalar.startswith("auvsim::"):
                    self.assertEqual(ty.type_name(), scalar, where)
                else:  # an array, "[u32; 5]"
                    elem, n = scalar.strip("[]").split(";")
                    self.assertIs(ty._type_, SCALARS[elem.strip()], where)
                    self.assertEqual(ty._length_, int(n), where)


class OutboxTest(unittest.TestCase):
    def test_messages_carry_routing_and_numbering(self):
        from auvsim_fed.federate import Outbox
        out = Outbox(me=0, slot=3, tracing=True)
        out.begin_episode(1, 7)
        out.now = (100, 2)
        m = out.send(4, wire.SURFACED, pos=(1.5, -2.0))
        n = out.send(5, wire.SURFACED, pos=(0.0, 0.0))
        self.assertEqual((m.sent_us, m.sent_micro, m.slot, m.episode, m.sender, m.to), (100, 2, 3, 7, 0, 4))
        self.assertEqual((m.pos.x, m.pos.y, m.seq, n.seq), (1.5, -2.0, 0, 1))
        self.assertEqual(m.delivery(), (100, 3))
        out.trace("current", lambda: "x")
        self.assertEqual(out.trace_events[0].to_json()["seq"], 0)


if __name__ == "__main__":
    unittest.main()
