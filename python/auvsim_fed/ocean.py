"""An ocean federate's common part: answer every surfacing with where the
current left the AUV, trace it as the built-in ocean does, count surfacings.
A subclass says only how far the current moved the AUV (`displace`)."""

from . import wire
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
            dx, dy, note = self.displace(m)
            self.surfacings += 1
            out.trace("current", lambda: f"auv:{auv} surfacing #{count} displaced by ({dx:.6f}, {dy:.6f}) km{note}")
            out.send(m.sender, wire.SURFACED, pos=(m.pos.x + dx, m.pos.y + dy))

    def episode_stats(self):
        return {"Ocean": {"surfacings": self.surfacings}}
