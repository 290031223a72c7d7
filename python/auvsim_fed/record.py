"""What one federate process received and sent, round by round: the Python
side of `shared/ipc/src/record.rs` (docs/PROTOCOL.md §13).

With `--record ROLE` the launcher sets `AUVSIM_RECORD=1` in that role's
process; a Python host then writes `parts/<role>.record.jsonl`, one JSON
object per round with the wire structs field by field (the names of
docs/protocol/layout.json), the same form the Rust hosts write. `replay.py`
reads it back and runs the federate alone.
"""

from __future__ import annotations

import ctypes
import json
import os
from typing import Optional

from . import wire

ENV = "AUVSIM_RECORD"


class BadRecord(ValueError):
    """A record (or the folder around it) that cannot be read: bad input."""


def path(run_dir: str, role: str) -> str:
    """The record file of `role` in a run folder."""
    return os.path.join(run_dir, "parts", f"{role.replace(':', '-')}.record.jsonl")


def encode(value):
    """A wire struct as JSON values: structs as objects, arrays as lists."""
    if isinstance(value, ctypes.Structure):
        return {name: encode(getattr(value, name)) for name, _ in value._fields_}
    if isinstance(value, ctypes.Array):
        return [encode(v) for v in value]
    return value


def decode(t, obj, where: str):
    """The wire struct `t` from `obj`, every field present and of its kind;
    a BadRecord naming the field otherwise."""
    if not isinstance(obj, dict):
        raise BadRecord(f"{where}: expected an object for {t.__name__}, got {type(obj).__name__}")
    names = [name for name, _ in t._fields_]
    extra = sorted(set(obj) - set(names))
    if extra:
        raise BadRecord(f"{where}: {t.__name__} has no field `{extra[0]}`")
    out = t()
    for name, ft in t._fields_:
        if name not in obj:
            raise BadRecord(f"{where}: {t.__name__} lacks field `{name}`")
        v = obj[name]
        at = f"{where}.{name}"
        if isinstance(ft, type) and issubclass(ft, ctypes.Structure):
            setattr(out, name, decode(ft, v, at))
        elif isinstance(ft, type) and issubclass(ft, ctypes.Array):
            if not isinstance(v, list) or len(v) != ft._length_ or not all(_fits(ft._type_, x) for x in v):
                raise BadRecord(f"{at}: expected {ft._length_} values of {ft._type_.__name__}")
            setattr(out, name, ft(*v))
        else:
            if not _fits(ft, v):
                raise BadRecord(f"{at}: {v!r} is not a {ft.__name__}")
            setattr(out, name, v)
    return out


def _fits(ft, v) -> bool:
    """Whether JSON value `v` is a value of the ctypes scalar `ft` (no silent wrap)."""
    if ft in (ctypes.c_double, ctypes.c_float):
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    if not isinstance(v, int) or isinstance(v, bool):
        return False
    bits = ctypes.sizeof(ft) * 8
    signed = ft(-1).value == -1
    lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
    return lo <= v <= hi


class Recorder:
    """Writes a process's rounds, one JSON line each, flushed per round (a
    run that fails keeps its record up to the failure)."""

    def __init__(self, f):
        self.f = f

    @classmethod
    def from_env(cls, run_dir: str, role: str, incarnation: int) -> Optional["Recorder"]:
        """A recorder when the launcher asked, else None. A restarted process
        does not record: its rounds would interleave with its predecessor's
        (as in the Rust hosts)."""
        if os.environ.get(ENV) is None or incarnation != 0:
            return None
        return cls(open(path(run_dir, role), "w", encoding="utf-8"))

    def round(self, number: int, grantor: int, entries: list, samples: list, groups: list, reports: list) -> None:
        line = {
            "host": "python",
            "round": number,
            "grantor": grantor,
            "entries": [encode(e) for e in entries],
            "inbox": [[encode(m) for m in s] for s in samples],
            "sent": [[to, [encode(m) for m in group]] for to, group in groups],
            # A Python host never hands over (docs/PROTOCOL.md §3 allows it).
            "handed_over": [],
            "reports": [encode(r) for r in reports],
        }
        self.f.write(json.dumps(line, separators=(",", ":"), allow_nan=False) + "\n")
        self.f.flush()


class RoundRecord:
    """One recorded round, decoded into wire structs."""

    __slots__ = ("round", "grantor", "entries", "inbox", "sent", "handed_over", "reports")

    @classmethod
    def parse(cls, line: str, where: str) -> "RoundRecord":
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as e:
            raise BadRecord(f"{where}: not JSON: {e}") from None
        if not isinstance(obj, dict):
            raise BadRecord(f"{where}: not a round record")
        keys = {"host", "round", "grantor", "entries", "inbox", "sent", "handed_over", "reports"}
        if set(obj) - {"host"} != keys - {"host"}:
            raise BadRecord(f"{where}: a round record has the keys {sorted(keys)}, got {sorted(obj)}")
        if obj.get("host", "rust") != "python":
            raise BadRecord(f"{where}: a {obj.get('host', 'rust')} host made this record (its rounds group "
                            "messages by its own chains, docs/PROTOCOL.md §13); replay it with `auvsim replay`")
        r = cls()
        r.round, r.grantor = obj["round"], obj["grantor"]
        if not _fits(ctypes.c_uint64, r.round) or not _fits(ctypes.c_uint16, r.grantor):
            raise BadRecord(f"{where}: `round` or `grantor` out of range")

        def many(t, xs, at):
            if not isinstance(xs, list):
                raise BadRecord(f"{at}: expected a list")
            return [decode(t, x, f"{at}[{k}]") for k, x in enumerate(xs)]

        def per_receiver(t, xs, at):
            if not isinstance(xs, list) or not all(isinstance(x, list) and len(x) == 2 for x in xs):
                raise BadRecord(f"{at}: expected [receiver, [...]] pairs")
            for to, _ in xs:
                if not _fits(ctypes.c_uint16, to):
                    raise BadRecord(f"{at}: receiver {to!r} is not a federate id")
            return [(to, many(t, group, f"{at}[{to}]")) for to, group in xs]

        r.entries = many(wire.WireGrantEntry, obj["entries"], f"{where}: entries")
        if not isinstance(obj["inbox"], list):
            raise BadRecord(f"{where}: inbox: expected a list of samples")
        r.inbox = [many(wire.WireEnvelope, s, f"{where}: inbox[{k}]") for k, s in enumerate(obj["inbox"])]
        r.sent = per_receiver(wire.WireEnvelope, obj["sent"], f"{where}: sent")
        r.handed_over = per_receiver(wire.WireGrantEntry, obj["handed_over"], f"{where}: handed_over")
        r.reports = many(wire.WireReport, obj["reports"], f"{where}: reports")
        return r


def differing_fields(a, b, prefix: str = "") -> list:
    """The dotted names of the fields where wire structs `a` and `b` differ."""
    out = []
    for name, ft in a._fields_:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, ctypes.Structure):
            out += differing_fields(x, y, f"{prefix}{name}.")
        elif isinstance(x, ctypes.Array):
            if list(x) != list(y):
                out.append(f"{prefix}{name}")
        elif x != y:
            out.append(f"{prefix}{name}")
    return out
