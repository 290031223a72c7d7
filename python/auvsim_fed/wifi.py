"""The wifi gate, as the built-in one (`shared/core/src/federates/wifi.rs`, MODEL.md §3).

A link between AUVs forms at the first instant every one of a group listens
for exactly that group (itself and the partners its CONNECT names) and
every pair of them is closer than R. All their CONNECTs then complete c_w
later. A listen that ends at `t` expires in the *late phase* of `t`, the
instant `(t, LATE_PHASE)` with `LATE_PHASE = 2^20` microsteps: after every
causal chain that started at `t` by other causes, so a partner whose
listen starts at `t` still links with one whose listen ends at `t`.

Subclass it and override `in_range` to model another radio (a range that
depends on depth or sea state, say); run it as it is and it gives the
built-in gate's bytes (examples/python/wifi.py, tests/federation.rs). The
fault plan's blackouts and drops act in the gate and draw from the Rust
ChaCha8 stream: a scenario with them is refused (honours.py). The fault
plan's restart of the gate it plays (durable counters, the fresh process's
hello), and its kills and restarts of AUVs: a lost AUV listens for nobody,
and a crashed one's listen is dropped (faults.py).
docs/PROTOCOL.md §11 lists the rules.
"""

import math

from . import faults, wire
from .federate import Federate, facts, later, secs_to_us

LATE_PHASE = 1 << 20


def names(auvs) -> str:
    """`auv:1, auv:3`: as Rust's `Partners::names`."""
    return ", ".join(f"auv:{a}" for a in sorted(auvs))


class WifiGate(Federate):
    durable_counters = ("links", "attempts")

    def __init__(self, scenario: dict):
        self.scenario, self.episode = scenario, 0
        constants = scenario["constants"]
        self.range_km = float(constants["wifi_range_km"])
        self.cw_us = secs_to_us(float(constants["wifi_attempt_cost_s"]))
        self.team = [wire.auv_id(a) for a in range(1, len(scenario["team"]["start"]) + 1)]
        self.listeners = {}  # auv -> (partners: frozenset, (x, y), until_us)
        self.links = self.attempts = 0

    def rejoin(self, episode, out):
        """A fresh gate after a restart: its listeners were lost with the
        process; every AUV still listening sends its listen again on the hello."""
        self.episode = episode
        out.trace("rejoined", "a fresh wifi gate process; listening AUVs listen again")
        out.hello(self.team)

    def in_range(self, a, b) -> bool:
        """Whether two listening AUVs at positions `a` and `b` ((x, y) km) can
        hear each other (the built-in: closer than R, Euclidean)."""
        dx, dy = a[0] - b[0], a[1] - b[1]
        return math.sqrt(dx * dx + dy * dy) < self.range_km

    def begin_episode(self, episode, out):
        self.episode = episode
        self.listeners = {}
        self.links = self.attempts = 0

    def _listens_for(self, a, group, now_us):
        l = self.listeners.get(a)
        if l is None or l[0] | {a} != group or l[2] < now_us or faults.is_lost(self.scenario, self.episode, a, now_us):
            return None
        return l[1]

    def _group_ready(self, me, now_us):
        group = self.listeners[me][0] | {me}
        members = sorted(group)
        positions = [self._listens_for(a, group, now_us) for a in members]
        if any(p is None for p in positions):
            return None
        pairs = ((i, j) for i in range(len(members)) for j in range(i + 1, len(members)))
        return group if all(self.in_range(positions[i], positions[j]) for i, j in pairs) else None

    def _link(self, me, group, out):
        n = len(group)
        self.links += n * (n - 1) // 2
        complete_us = later(out.now[0], self.cw_us)
        others = names(group - {me})
        out.trace_with("link", lambda: (facts(vehicles=group), f"auv:{me} and {others} linked; CONNECTs complete at {complete_us} µs"))
        for a in [me] + sorted(group - {me}):
            l = self.listeners.pop(a, None)
            if l is not None:
                out.send(wire.auv_id(a), wire.LINKED, partner=sorted(l[0]), time_us=complete_us)

    def advance(self, inbox, out):
        for m in inbox:
            if m.body == wire.LISTEN and m.sender > wire.SATELLITE:
                me = m.sender - 3
                self.attempts += 1
                self.listeners[me] = (frozenset(wire.set_ids(m.partner)), (m.pos.x, m.pos.y), m.time_us)
                group = self._group_ready(me, out.now[0])
                if group is not None:
                    self._link(me, group, out)
            elif m.body == wire.CRASHED and m.sender > wire.SATELLITE:
                me = m.sender - 3
                if self.listeners.pop(me, None) is not None:
                    out.trace("expired", lambda: f"auv:{me} crashed; its listen is dropped")
        for me in sorted(a for a, l in self.listeners.items() if (l[2], LATE_PHASE) <= out.now):
            partner = self.listeners.pop(me)[0]
            out.trace("expired", lambda: f"auv:{me} heard nothing from {names(partner)}")
            out.send(wire.auv_id(me), wire.LISTEN_EXPIRED, partner=sorted(partner))

    def next_event(self):
        return min(((l[2], LATE_PHASE) for l in self.listeners.values()), default=None)

    def episode_stats(self):
        return {"Wifi": {"links": self.links, "attempts": self.attempts, "dropped": 0}}
