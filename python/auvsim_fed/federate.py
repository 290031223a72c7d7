"""The sans-IO federate interface, as in Rust (`shared/core/src/federate.rs`).

A federate is a deterministic state machine: the host hands it a granted
instant and the messages due then; it returns messages (through the
`Outbox`) and its own next event time. No I/O and no clock inside, so the
same federate runs the same under any scheduling.
"""

import ctypes
import math
from typing import Optional, Tuple

from . import wire

Instant = Tuple[int, int]  # (microseconds, microstep), ordered as a tuple


def secs_to_us(s: float) -> int:
    """Seconds to microseconds as Rust's `time::secs_to_us` (round half away
    from zero, exactly: no `+ 0.5` that could round up in floating point;
    NEVER for what is not finite, negative or beyond 2^53 µs)."""
    x = s * 1e6
    if not math.isfinite(x):
        return wire.NEVER
    us = math.floor(abs(x))
    if abs(x) - us >= 0.5:
        us += 1
    us = -us if x < 0 else us
    return us if 0 <= us <= wire.MAX_SIM_US else wire.NEVER


def later(t: int, d: int) -> int:
    """`t + d` on simulated time, as Rust's `time::later`."""
    if t == wire.NEVER or d == wire.NEVER or t + d > wire.MAX_SIM_US:
        return wire.NEVER
    return t + d


def schedule(now: Instant, us: int) -> Instant:
    """When an event due at time `us`, decided now, takes place (as Rust's `Instant::schedule`)."""
    return (us, 0) if us > now[0] else (now[0], now[1] + 1)


# Rust's `msg::OrderKind` names, by the wire's order tag.
ORDER_KINDS = {1: "connect", 2: "goto_connect", 3: "proceed_at", 4: "goto_go_on", 5: "failed", 6: "resume",
               7: "call_again"}


def facts(point=None, vehicles=(), order=None) -> dict:
    """The values a trace event names beside its text (Rust's
    `federate::Facts`, in its JSON form: empty ones left out). Readers (the
    tap) read these, never the text: `point` where the vehicle is or is
    sent, `vehicles` the AUV ids it names, `order` a planner's order tag."""
    f = {}
    if point is not None:
        f["point"] = [float(point[0]), float(point[1])]
    if vehicles:
        f["vehicles"] = sorted(set(vehicles))
    if order is not None:
        f["order"] = ORDER_KINDS[order]
    return f


class TraceEvent:
    __slots__ = ("cell", "episode", "t_us", "micro", "fed", "seq", "event", "detail", "facts")

    def __init__(self, cell, episode, t_us, micro, fed, seq, event, detail, facts=None):
        self.cell, self.episode, self.t_us, self.micro = cell, episode, t_us, micro
        self.fed, self.seq, self.event, self.detail = fed, seq, event, detail
        self.facts = facts or {}

    def to_json(self) -> dict:
        j = {"cell": self.cell, "episode": self.episode, "t_us": self.t_us, "micro": self.micro,
             "fed": self.fed, "seq": self.seq, "event": self.event, "detail": self.detail}
        if self.facts:
            j["facts"] = self.facts
        return j


class Outbox:
    """What a federate emits while it handles one grant entry."""

    def __init__(self, me: int, slot: int, tracing: bool):
        self.me, self.slot, self.tracing = me, slot, tracing
        self.now: Instant = (0, 0)
        self.cell = 0
        self.episode = 0
        self.messages = []
        self.trace_events = []
        self.tracks = []
        # Set by a federate whose process must now be replaced (the fault
        # plan's restart of an AUV, which the AUV plays itself): the host
        # reports RESTART.
        self.restart = False
        self._seq = 0
        self._trace_seq = 0
        self._track_seq = 0

    def begin_episode(self, cell: int, episode: int) -> None:
        self.cell, self.episode, self.now = cell, episode, (0, 0)
        self._seq = 0
        self._trace_seq = 0
        self._track_seq = 0

    def hello(self, to) -> None:
        """A fresh process's hello after a restart: a CRASHED with an empty
        mission log to each of `to`, which tells each peer to send again what
        it still waits on from this process (Rust `federates::hello`)."""
        for fed in to:
            self.send(fed, wire.CRASHED)

    def send(self, to: int, body: int, **fields) -> wire.WireEnvelope:
        """Sends message `body` (a `wire` tag) to federate `to`; `fields` set its content
        (`pos`-like fields as (x, y), `partner` and `failing_partner` as AUV ids)."""
        m = wire.WireEnvelope()
        m.sent_us, m.sent_micro = self.now
        m.seq = self._seq
        m.episode = self.episode
        m.slot = self.slot
        setattr(m, "from", self.me)
        m.to = to
        m.body = body
        for k, v in fields.items():
            if k in ("pos", "dive_from", "uplink_pos", "failing_target", "log_pos"):
                getattr(m, k).x, getattr(m, k).y = v
            elif k in ("partner", "failing_partner"):  # AUV ids (team numbers)
                for auv in v:
                    wire.set_add(getattr(m, k), auv)
            elif isinstance(getattr(m, k), ctypes.Array):  # `log_policy_runs`: a list of counts
                getattr(m, k)[:] = v
            else:
                setattr(m, k, v)
        self._seq += 1
        self.messages.append(m)
        return m

    def forward(self, to: int, m: wire.WireEnvelope, body: int, **fields) -> wire.WireEnvelope:
        """Sends a copy of `m`'s content (every field past the header) to
        `to` as message `body`, with `fields` changed: how the satellite gate
        passes an uplink or a reply on unchanged, as the Rust gate does."""
        out = self.send(to, body)
        header = ("sent_us", "sent_micro", "seq", "episode", "slot", "from", "to", "body")
        kept = {name: getattr(out, name) for name in header}
        ctypes.memmove(ctypes.addressof(out), ctypes.addressof(m), ctypes.sizeof(wire.WireEnvelope))
        for name, value in kept.items():
            setattr(out, name, value)
        for k, v in fields.items():
            setattr(out, k, v)
        return out

    def trace(self, event: str, detail) -> None:
        """Records a trace event; `detail` may be a callable, called only when tracing."""
        if not self.tracing:
            return
        text = detail() if callable(detail) else detail
        self.trace_with(event, lambda: ({}, text))

    def trace_with(self, event: str, what) -> None:
        """Records a trace event with the values it names: `what()` gives
        (`facts(...)`, text), called only when tracing (Rust's `trace_with`)."""
        if not self.tracing:
            return
        f, text = what()
        self.trace_events.append(TraceEvent(self.cell, self.episode, self.now[0], self.now[1],
                                            self.me, self._trace_seq, event, text, f))
        self._trace_seq += 1

    def track(self, track: dict) -> None:
        """Records a vehicle track point (an AUV's; only when tracing): `track`
        in the JSON form of Rust's `tracks::Track` (auv, event, activity,
        mode, x, y, and optional to, displaced, partner, until_us)."""
        if not self.tracing:
            return
        self.tracks.append({"cell": self.cell, "episode": self.episode, "t_us": self.now[0],
                            "micro": self.now[1], "seq": self._track_seq, "track": track})
        self._track_seq += 1


class Federate:
    """Subclass this; the host calls these exactly as the Rust hosts call the Rust trait."""

    # The scenario keys beyond the contract this federate reads and acts on
    # (e.g. "current" for an ocean). A cell that sets a key the role must
    # honour and the federate does not list is refused (honours.py).
    honours: frozenset = frozenset()

    def begin_episode(self, episode: int, out: Outbox) -> None:
        """Resets all state for a new episode at time zero; may send messages."""

    def advance(self, inbox: list, out: Outbox) -> None:
        """Handles everything due at `out.now`: `inbox` (sorted by delivery order) and its own timer."""

    def rejoin(self, episode: int, out: Outbox) -> None:
        """A fresh process takes over mid-episode at `out.now` (the fault plan's restart)."""
        self.begin_episode(episode, out)

    # The integer counters that survive a crash of this process (the fault
    # plan's restart): `durable_log` keeps them, `restore` takes them back.
    durable_counters: tuple = ()

    def durable_log(self):
        """What survives a crash of this process: a JSON-able value handed to
        the fresh process's `restore`, or None (the default: the counters
        named in `durable_counters`)."""
        if not self.durable_counters:
            return None
        return {name: getattr(self, name) for name in self.durable_counters}

    def restore(self, log) -> None:
        """A fresh process after a restart: takes back what `durable_log` kept."""
        for name in self.durable_counters:
            setattr(self, name, int(log[name]))

    def next_event(self) -> Optional[Instant]:
        """Its own next event, strictly after the instant it was granted, or None."""
        return None

    def finished(self) -> bool:
        """Whether it has finished its part of the episode (an AUV at END)."""
        return False

    def episode_stats(self) -> dict:
        """The episode's statistics in the part-file form, e.g. {"Ocean": {"surfacings": 3}}."""
        return "Idle"
