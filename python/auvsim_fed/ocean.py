"""An ocean federate's common part: answer every surfacing with where the
current left the AUV, trace it as the built-in ocean does, count surfacings.
A subclass says only how far the current moved the AUV (`displace`)."""

import math

from . import wire
from .errors import HookError
from .federate import Federate


class Ocean(Federate):
    def __init__(self):
        self.surfacings = 0

    def displace(self, m: wire.WireEnvelope):
        """(dx, dy, note) km for the SURFACING message `m`; `note` is appended to the trace detail."""
        raise NotImplementedError

    def begin_episode(self, episode, out):
        self.surfacings = 0

    def advance(self, inbox, out):
        for m in inbox:
            if m.body != wire.SURFACING or m.sender < 4:
                continue
            auv, count = m.sender - 3, m.count
            dx, dy, note = _displacement(self.displace, m)
            self.surfacings += 1
            out.trace("current", lambda: f"auv:{auv} surfacing #{count} displaced by ({dx:.6f}, {dy:.6f}) km{note}")
            out.send(m.sender, wire.SURFACED, pos=(m.pos.x + dx, m.pos.y + dy))

    def episode_stats(self):
        return {"Ocean": {"surfacings": self.surfacings}}


def _displacement(displace, m):
    """`displace(m)`, checked: (dx, dy, note) with finite numbers and a string."""
    got = displace(m)
    if not isinstance(got, tuple) or len(got) != 3:
        shape = f"{len(got)} values {got!r}" if isinstance(got, tuple) else f"{type(got).__name__} {got!r}"
        raise HookError(displace, f"returned {shape}; it must return (dx, dy, note)")
    dx, dy, note = got
    for name, v in (("dx", dx), ("dy", dy)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise HookError(displace, f"returned {name} = {v!r}; it must be a finite number of km")
    if not isinstance(note, str):
        raise HookError(displace, f"returned note = {note!r}; it must be a string (\"\" for none)")
    return float(dx), float(dy), note
