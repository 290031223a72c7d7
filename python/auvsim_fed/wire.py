"""The wire contract of docs/PROTOCOL.md as ctypes structures.

Field for field the Rust types of `shared/ipc/src/wire.rs`; the test
`python/tests/test_layout.py` checks every size, alignment and offset
against `docs/protocol/layout.json`, which a Rust test checks against the
Rust types, so the two languages cannot drift.
"""

import ctypes

PROTOCOL_VERSION = 2
HELLO_ROUND = 2**64 - 1
NEVER = 2**63 - 1
MAX_SIM_US = 2**53

# GrantHeader.flags
SHUTDOWN = 1

# GrantHeader.from (a grant the clock sent) and DoneHeader.grantor (its answer)
CLOCK = 0xFFFF

# WireGrantEntry.kind
BEGIN, ADVANCE, REJOIN, END, ABANDON = 1, 2, 3, 4, 5

# WireGrantEntry.flags
MAY_HAND_OVER = 1

# WireReport.flags
HAS_NEXT, RESTART, FINISHED, HANDED_OFF = 1, 2, 4, 8

# WireEnvelope.body
(SURFACING, SURFACED, LISTEN, LINKED, LISTEN_EXPIRED, SAT_REQUEST, UPLINKED,
 SESSION_END, REPLY, CRASHED) = range(1, 11)
BODY_NAMES = {
    SURFACING: "surfacing", SURFACED: "surfaced", LISTEN: "listen", LINKED: "linked",
    LISTEN_EXPIRED: "listen_expired", SAT_REQUEST: "sat_request", UPLINKED: "uplinked",
    SESSION_END: "session_end", REPLY: "reply", CRASHED: "crashed",
}

# WireEnvelope.order (REPLY)
CONNECT, GOTO_CONNECT, PROCEED_AT, GOTO_GO_ON, FAILED, RESUME, CALL_AGAIN = range(1, 8)

# WireEnvelope.flags (SAT_REQUEST, UPLINKED)
UPLINK_REJOIN, UPLINK_HAS_FAILURE = 1, 2

# WireEnvelope.failing_kind
AT, NEAR, CANCONNECT = 1, 2, 3

# TapEvent.kind
TAP_TRACE, TAP_EPISODE_END, TAP_TRACK = 1, 2, 3

# Federate ids: the four fixed roles, then AUV i at 3 + i.
OCEAN, PLANNER, WIFI, SATELLITE = 0, 1, 2, 3


def auv_id(i: int) -> int:
    return 3 + i


def role_id(role: str) -> int:
    fixed = {"ocean": OCEAN, "planner": PLANNER, "wifi": WIFI, "satellite": SATELLITE}
    if role in fixed:
        return fixed[role]
    if role.startswith("auv:") and role[4:].isdigit() and int(role[4:]) >= 1:
        return auv_id(int(role[4:]))
    raise ValueError(f"unknown federate `{role}` (expected ocean, planner, wifi, satellite or auv:N)")


def role_name(fed: int) -> str:
    return ["ocean", "planner", "wifi", "satellite"][fed] if fed < 4 else f"auv:{fed - 3}"


class _Named(ctypes.Structure):
    """A structure with an iceoryx2 type name (`auvsim::<Name>`)."""

    _type_name = ""

    @classmethod
    def type_name(cls) -> str:
        return cls._type_name


class GrantHeader(_Named):
    _type_name = "auvsim::GrantHeader"
    _fields_ = [("round", ctypes.c_uint64), ("delay_us", ctypes.c_uint64),
                ("flags", ctypes.c_uint32), ("protocol", ctypes.c_uint32),
                ("from", ctypes.c_uint16), ("pad0", ctypes.c_uint16), ("pad1", ctypes.c_uint32)]


class DoneHeader(_Named):
    _type_name = "auvsim::DoneHeader"
    _fields_ = [("round", ctypes.c_uint64), ("from", ctypes.c_uint16),
                ("grantor", ctypes.c_uint16), ("protocol", ctypes.c_uint32)]


class WireGrantEntry(_Named):
    _type_name = "auvsim::GrantEntry"
    _fields_ = [("at_us", ctypes.c_int64), ("at_micro", ctypes.c_uint32), ("slot", ctypes.c_uint16),
                ("kind", ctypes.c_uint16), ("cell", ctypes.c_uint32), ("episode", ctypes.c_uint32),
                ("until_us", ctypes.c_int64), ("until_micro", ctypes.c_uint32), ("flags", ctypes.c_uint32)]


# A set of ids on the wire (docs/PROTOCOL.md §1): bit k of word k // 64 is
# id k, words least significant first; ids 0..255.
SET_WORDS = 4
WireSet = ctypes.c_uint64 * SET_WORDS


def set_add(s, k: int) -> None:
    """Adds id `k` (0 ..= 255) to the wire set `s`."""
    s[k >> 6] |= 1 << (k & 63)


def set_ids(s) -> list:
    """The ids of the wire set `s`, lowest first."""
    return [w * 64 + b for w in range(SET_WORDS) for b in range(64) if s[w] >> b & 1]


class WireReport(_Named):
    _type_name = "auvsim::Report"
    _fields_ = [("next_us", ctypes.c_int64), ("next_micro", ctypes.c_uint32), ("slot", ctypes.c_uint16),
                ("flags", ctypes.c_uint16), ("sent_to", WireSet),
                ("at_us", ctypes.c_int64), ("at_micro", ctypes.c_uint32), ("pad0", ctypes.c_uint32)]


class WirePos(_Named):
    _type_name = "auvsim::Pos"
    _fields_ = [("x", ctypes.c_double), ("y", ctypes.c_double)]


class WireEnvelope(_Named):
    _type_name = "auvsim::Envelope"
    _fields_ = [
        ("sent_us", ctypes.c_int64), ("sent_micro", ctypes.c_uint32), ("seq", ctypes.c_uint32),
        ("episode", ctypes.c_uint32), ("slot", ctypes.c_uint16), ("from", ctypes.c_uint16),
        ("to", ctypes.c_uint16), ("body", ctypes.c_uint16), ("order", ctypes.c_uint16),
        ("auv", ctypes.c_uint16), ("count", ctypes.c_uint32), ("flags", ctypes.c_uint32),
        ("time_us", ctypes.c_int64), ("partner", WireSet), ("pos", WirePos),
        ("dive_from", WirePos), ("dive_us", ctypes.c_int64),
        ("uplink_auv", ctypes.c_uint16), ("pad0", ctypes.c_uint16), ("failing_kind", ctypes.c_uint32),
        ("uplink_pos", WirePos), ("failing_target", WirePos), ("failing_partner", WireSet),
        ("failing_rendezvous", ctypes.c_uint32), ("log_step", ctypes.c_uint32), ("log_pos", WirePos),
        ("log_surfacings", ctypes.c_uint32), ("log_star_draws", ctypes.c_uint32),
        ("log_replans", ctypes.c_uint32), ("log_policy_runs", ctypes.c_uint32 * 5),
        ("log_surfaced_km", ctypes.c_double), ("log_submerged_km", ctypes.c_double),
    ]

    @property
    def sender(self) -> int:
        return getattr(self, "from")

    @property
    def sent(self) -> tuple:
        return (self.sent_us, self.sent_micro)

    def order_key(self) -> tuple:
        """Delivery order within an instant: (time, microstep, sender, sequence)."""
        return (self.sent_us, self.sent_micro, self.sender, self.seq)

    def delivery(self) -> tuple:
        return (self.sent_us, self.sent_micro + 1)

    def name(self) -> str:
        return BODY_NAMES.get(self.body, f"body {self.body}")


class TapEvent(_Named):
    _type_name = "auvsim::TapEvent"
    _fields_ = [
        ("t_us", ctypes.c_int64), ("t_micro", ctypes.c_uint32), ("cell", ctypes.c_uint32),
        ("episode", ctypes.c_uint32), ("fed", ctypes.c_uint16), ("kind", ctypes.c_uint16),
        ("x", ctypes.c_double), ("y", ctypes.c_double),
        ("event", ctypes.c_uint8 * 24), ("detail", ctypes.c_uint8 * 200),
    ]

    def text(self, field: str) -> str:
        raw = bytes(getattr(self, field))
        return raw.split(b"\0", 1)[0].decode("utf-8", "replace")


# Every wire type, as docs/protocol/layout.json lists them.
ALL_TYPES = [GrantHeader, DoneHeader, WireGrantEntry, WireReport, WirePos, WireEnvelope, TapEvent]
