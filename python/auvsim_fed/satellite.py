"""The satellite gate, as the built-in one (`shared/core/src/federates/satellite.rs`).

A session of length S between an AUV and the planner: the uplink reaches
the planner when the session opens (UPLINKED), the planner is asked for its
reply when it ends (SESSION_END), and the reply is forwarded to the AUV at
once. Each call opens its own session, per AUV.

Subclass it and override `session_us` to model another link (a session
whose length depends on the vehicle or the time, say); run it as it is and
it gives the built-in gate's bytes (examples/python/satellite.py,
tests/federation.rs). The fault plan's outages and drops act in the gate
and draw from the Rust ChaCha8 stream: a scenario with them is refused
(honours.py). The fault plan's restart of the gate (or of the planner)
it plays: a durable log, the hello of the fresh process, the resends; and
a crashed AUV's session is dropped (a fresh process calls again, with the
uplink's rejoin flag, which the gate passes on).

Phases and microsteps (docs/PROTOCOL.md §10):
- a SAT_REQUEST handled at `now` opens a session ending at
  `schedule(now, now.us + S)`: (now.us + S, 0), or `now` plus one microstep
  when S is 0; the UPLINKED to the planner carries the request's uplink
  fields unchanged and `time_us` = the end's microseconds;
- at a session's end (its own timer; sessions in AUV order) the gate sends
  SESSION_END with `auv`, and keeps the session as unanswered;
- the planner's REPLY is forwarded unchanged to the AUV it names; the line
  was held from the session's end until then (`busy_us`).
"""

from . import wire
from .federate import Federate, later, schedule, secs_to_us


class SatelliteGate(Federate):
    durable_counters = ("calls", "busy_us")

    def __init__(self, scenario: dict):
        self.s_us = secs_to_us(float(scenario["constants"]["satellite_cost_s"]))
        self.team = [wire.auv_id(a) for a in range(1, len(scenario["team"]["start"]) + 1)]
        self.sessions = {}  # auv -> (end instant, the SAT_REQUEST)
        self.unanswered = {}  # auv -> (end µs, the SAT_REQUEST)
        self.calls = 0
        self.busy_us = 0

    def session_us(self, auv: int, request: wire.WireEnvelope) -> int:
        """How long AUV `auv`'s session lasts, µs (the built-in: S)."""
        return self.s_us

    def begin_episode(self, episode, out):
        self.sessions, self.unanswered = {}, {}
        self.calls, self.busy_us = 0, 0

    def rejoin(self, episode, out):
        """A fresh gate after a restart: its sessions were lost with the
        process; every AUV still waiting on one calls again on the hello."""
        out.trace("rejoined", "a fresh satellite gate process; AUVs in a session call again")
        out.hello(self.team)

    def advance(self, inbox, out):
        for m in inbox:
            if m.body == wire.SAT_REQUEST and m.sender > wire.SATELLITE:
                self._open(m.sender - 3, m, out)
            elif m.body == wire.CRASHED and m.sender == wire.PLANNER:
                self._planner_restarted(out)
            elif m.body == wire.CRASHED and m.sender > wire.SATELLITE:
                auv = m.sender - 3
                self.unanswered.pop(auv, None)
                if self.sessions.pop(auv, None) is not None:
                    out.trace("session", lambda: f"auv:{auv} crashed; its session is dropped")
            elif m.body == wire.REPLY and m.sender == wire.PLANNER:
                held = self.unanswered.pop(m.auv, None)
                if held is not None:  # the line stayed open from the session's end until now
                    self.busy_us = later(self.busy_us, max(0, out.now[0] - held[0]))
                out.forward(wire.auv_id(m.auv), m, wire.REPLY)
        for auv in sorted(a for a, (end, _) in self.sessions.items() if end <= out.now):
            _, request = self.sessions.pop(auv)
            self.unanswered[auv] = (out.now[0], request)
            out.send(wire.PLANNER, wire.SESSION_END, auv=auv)

    def _planner_restarted(self, out):
        """A restarted planner lost the uplinks it held: each open session's
        uplink is sent again, and each session waiting for its answer asks
        again (uplink, then its end)."""
        for auv in sorted(self.sessions):
            end, request = self.sessions[auv]
            out.forward(wire.PLANNER, request, wire.UPLINKED, time_us=end[0])
            out.trace("resend", lambda: f"auv:{auv}'s open session to the restarted planner")
        for auv in sorted(self.unanswered):
            end_us, request = self.unanswered[auv]
            out.forward(wire.PLANNER, request, wire.UPLINKED, time_us=end_us)
            out.send(wire.PLANNER, wire.SESSION_END, auv=auv)
            out.trace("resend", lambda: f"auv:{auv}'s unanswered session to the restarted planner")

    def _open(self, auv, request, out):
        self.calls += 1
        length = self.session_us(auv, request)
        end_us = later(out.now[0], length)
        self.busy_us = later(self.busy_us, length)
        self.sessions[auv] = (schedule(out.now, end_us), request)
        out.trace("session", lambda: f"auv:{auv} opens a session until {end_us} µs")
        out.forward(wire.PLANNER, request, wire.UPLINKED, time_us=end_us)

    def next_event(self):
        return min((end for end, _ in self.sessions.values()), default=None)

    def episode_stats(self):
        return {"Satellite": {"calls": self.calls, "busy_us": self.busy_us, "failed": 0}}
