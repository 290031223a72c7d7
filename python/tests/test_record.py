"""record.py: wire structs to JSON and back, strictly (no co-sim needed)."""

import json

import pytest

from auvsim_fed import record, wire


def a_message() -> wire.WireEnvelope:
    m = wire.WireEnvelope(sent_us=5, sent_micro=3, seq=2, body=4, time_us=-1)
    setattr(m, "from", 2)
    m.to = 4
    wire.set_add(m.partner, 4)
    m.pos.x, m.pos.y = 1.5, -0.25
    m.log_policy_runs[4] = 7
    return m


def test_a_message_survives_json_byte_for_byte():
    m = a_message()
    back = record.decode(wire.WireEnvelope, json.loads(json.dumps(record.encode(m))), "here")
    assert bytes(back) == bytes(m)
    assert record.differing_fields(m, back) == []


def test_the_fields_that_differ_are_named_by_their_dotted_path():
    a, b = a_message(), a_message()
    b.pos.y = 9.0
    b.seq = 3
    assert record.differing_fields(a, b) == ["seq", "pos.y"]


@pytest.mark.parametrize("change, needle", [
    (lambda d: d.pop("seq"), "lacks field `seq`"),
    (lambda d: d.update(bogus=1), "no field `bogus`"),
    (lambda d: d.update(seq=-1), "here.seq: -1 is not a c_uint"),
    (lambda d: d.update(to=70000), "here.to"),
    (lambda d: d.update(seq=True), "here.seq"),
    (lambda d: d.update(partner=[1, 2]), "here.partner: expected 4 values"),
    (lambda d: d["pos"].update(x="a"), "here.pos.x"),
])
def test_a_field_out_of_its_kind_is_refused_naming_it(change, needle):
    d = record.encode(a_message())
    change(d)
    with pytest.raises(record.BadRecord) as e:
        record.decode(wire.WireEnvelope, d, "here")
    assert needle in str(e.value)


def test_a_record_line_of_another_host_or_shape_is_refused():
    line = {"round": 1, "grantor": 65535, "entries": [], "inbox": [], "sent": [], "handed_over": [], "reports": []}
    with pytest.raises(record.BadRecord, match="a rust host made this record"):
        record.RoundRecord.parse(json.dumps(line), "f:1")
    line["host"] = "python"
    assert record.RoundRecord.parse(json.dumps(line), "f:1").round == 1
    del line["reports"]
    with pytest.raises(record.BadRecord, match="f:1: a round record has the keys"):
        record.RoundRecord.parse(json.dumps(line), "f:1")
    with pytest.raises(record.BadRecord, match="f:2: not JSON"):
        record.RoundRecord.parse("{", "f:2")
