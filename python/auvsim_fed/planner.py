"""The central planner's satellite repair, as the built-in one
(`shared/core/src/federates/planner.rs`, MODEL.md §7).

For every rendezvous it keeps which members reported *from P* (within
max(R, g) of the rendezvous point P), the end of each such member's latest
session, and until when it ordered each member to hold. The uplink is
recorded when the session opens (UPLINKED); the reply is decided from what
the planner knows when the session ends (SESSION_END) and goes back
through the satellite gate.

Subclass it and override `decide` to try another repair; run it as it is
and it gives the built-in planner's bytes (examples/python/planner.py,
tests/federation.rs). Not implemented here, and refused (honours.py):
`[readings] eq5_hold = "satellite"` (the hold as a second call). The fault
plan it plays: a partner lost to a kill releases the caller once every
partner still alive has reported from P; a crashed AUV's mission log is
kept and handed back (RESUME) when its fresh process calls; its own
restart keeps statistics, releases and mission logs in its durable log,
and the fresh planner's hello asks the satellite gate to resend.
docs/PROTOCOL.md §12 lists the rules.
"""

import math

from . import faults, wire
from .federate import Federate, facts, later, secs_to_us

# The mission log an AUV leaves when it crashes (Rust `MissionLog`), by
# its wire fields; `log_pos` as (x, y), `log_policy_runs` as 5 counts.
LOG_FIELDS = ("log_step", "log_pos", "log_surfacings", "log_star_draws", "log_replans", "log_policy_runs",
              "log_surfaced_km", "log_submerged_km")


def mission_log(m: wire.WireEnvelope) -> dict:
    """The mission log a CRASHED carries."""
    log = {k: getattr(m, k) for k in LOG_FIELDS}
    log["log_pos"] = (m.log_pos.x, m.log_pos.y)
    log["log_policy_runs"] = list(m.log_policy_runs)
    return log


def rust_float(x: float) -> str:
    """`x` as Rust's `{}` prints an f64: shortest round trip, no exponent, no ".0"."""
    if math.isfinite(x) and x == int(x) and abs(x) < 1e16:
        return "-0" if x == 0 and math.copysign(1, x) < 0 else str(int(x))
    text = repr(x)
    if "e" in text:
        from decimal import Decimal
        text = format(Decimal(text), "f")
    return text


class Uplink:
    """What an UPLINKED carries (the AUV's SAT_REQUEST, passed on by the gate)."""

    __slots__ = ("auv", "rejoin", "position", "has_failure", "kind", "target", "partner", "rendezvous")

    def __init__(self, m: wire.WireEnvelope):
        self.auv = m.uplink_auv
        self.rejoin = bool(m.flags & wire.UPLINK_REJOIN)
        self.position = (m.uplink_pos.x, m.uplink_pos.y)
        self.has_failure = bool(m.flags & wire.UPLINK_HAS_FAILURE)
        self.kind = m.failing_kind
        self.target = (m.failing_target.x, m.failing_target.y)
        self.partner = wire.set_ids(m.failing_partner)
        self.rendezvous = m.failing_rendezvous


class Planner(Federate):
    def __init__(self, scenario: dict):
        self.scenario, self.episode = scenario, 0
        self.starts = [tuple(p) for p in scenario["team"]["start"]]
        c = scenario["constants"]
        self.wifi_range = float(c["wifi_range_km"])
        self.report_radius = max(self.wifi_range, float(c["gps_tolerance_km"]))
        self.w_us = secs_to_us(float(c["max_wifi_wait_s"]))
        self.begin_episode(0, None)

    def begin_episode(self, episode, out):
        self.episode = episode
        self.logs = {}  # auv -> its mission log (mission_log), until it rejoins
        self.reported = {}  # rendezvous -> {member: end of its latest session from P}
        self.hold_until = {}  # rendezvous -> {member: end of its hold}
        self.released = {}  # rendezvous -> t_rel
        self.open = {}  # auv -> Uplink
        self.stats = {"go_ons": 0, "proceeds": 0, "holds": 0, "gos": 0}

    def rejoin(self, episode, out):
        """A fresh planner after a restart: it knows what its durable log kept
        (statistics, releases) but no report, hold or open session; its hello
        asks the satellite gate to send again the uplinks still open."""
        self.episode = episode
        out.trace("rejoined", "a fresh planner process; reports and holds are rebuilt from new calls")
        out.hello([wire.SATELLITE])

    def durable_log(self):
        return {"stats": dict(self.stats), "released": {str(k): v for k, v in self.released.items()},
                "logs": {str(k): v for k, v in self.logs.items()}}

    def restore(self, log):
        self.stats = {k: int(v) for k, v in log["stats"].items()}
        self.released = {int(k): int(v) for k, v in log["released"].items()}
        self.logs = {int(k): dict(v, log_pos=tuple(v["log_pos"])) for k, v in log["logs"].items()}

    def _from_p(self, up: Uplink) -> bool:
        dx, dy = up.position[0] - up.target[0], up.position[1] - up.target[1]
        return math.sqrt(dx * dx + dy * dy) < self.report_radius

    def advance(self, inbox, out):
        for m in inbox:
            if m.body == wire.UPLINKED:
                up = Uplink(m)
                if up.has_failure and up.kind == wire.CANCONNECT and self._from_p(up):
                    self.reported.setdefault(up.rendezvous, {})[up.auv] = m.time_us
                self.open[up.auv] = up
            elif m.body == wire.CRASHED and m.sender > wire.SATELLITE:
                auv = m.sender - 3
                out.trace("crash_log", lambda: f"auv:{auv} crashed at step {m.log_step}")
                self.open.pop(auv, None)
                self.logs[auv] = mission_log(m)
            elif m.body == wire.SESSION_END:
                up = self.open.pop(m.auv, None)
                if up is not None:
                    self._reply(m.auv, up, out)

    def _reply(self, auv, up, out):
        order, fields, text = self.decide(up, out.now[0])
        point = fields.get("log_pos") if order == wire.RESUME else fields.get("pos")
        out.trace_with("reply", lambda: (facts(point, [auv], order), f"to auv:{auv}: {text}"))
        out.send(wire.SATELLITE, wire.REPLY, auv=auv, order=order, **fields)

    def _release(self, rendezvous, t_rel):
        self.released[rendezvous] = max(self.released.get(rendezvous, t_rel), t_rel)

    def decide(self, up: Uplink, t: int):
        """(order tag, its wire fields, its trace text) for the call `up` answered at `t` µs."""
        if up.rejoin:
            # The log the AUV left when it crashed; without one (it never
            # crashed), the plan from its start.
            log = self.logs.pop(up.auv, None)
            if log is None:
                log = {"log_step": 0, "log_pos": self.starts[up.auv - 1], "log_surfacings": 0, "log_star_draws": 0,
                       "log_replans": 0, "log_policy_runs": [0] * 5, "log_surfaced_km": 0.0, "log_submerged_km": 0.0}
            x, y = log["log_pos"]
            return wire.RESUME, log, f"resume at step {log['log_step']} at ({x:.6f}, {y:.6f})"
        if not up.has_failure:
            return self._go_on(up.position)
        if up.kind != wire.CANCONNECT:
            self.stats["go_ons"] += 1
            return self._go_on(up.target)
        members = sorted(set(up.partner) | {up.auv})
        reported = self.reported.setdefault(up.rendezvous, {})
        holds = self.hold_until.setdefault(up.rendezvous, {})
        partner = " ".join(str(a) for a in up.partner)
        hold = (wire.CONNECT, {"partner": up.partner, "time_us": self.w_us},
                f"hold: CONNECT {partner} for {rust_float(self.w_us / 1e6)} s")
        # A partner lost to a fault will never come: release the caller now
        # (MODEL.md §7, extended in docs/FAULTS.md), once every partner that
        # is not lost has reported from P.
        lost = [m for m in members if m != up.auv and faults.is_lost(self.scenario, self.episode, m, t)]
        if lost:
            survivors = [m for m in members if m != up.auv and m not in lost]
            if all(m in reported for m in survivors):
                t_rel = max([t] + [reported[m] for m in survivors])
                self.stats["proceeds"] += 1
                self._release(up.rendezvous, t_rel)
                return self._proceed(t_rel)
        all_reported = all(m in reported for m in members)
        if not all_reported and up.rendezvous in self.released:
            self.stats["proceeds"] += 1
            return self._proceed(max(t, self.released[up.rendezvous]))
        if all_reported:
            holding = any(holds.get(m, -1) >= t for m in members if m != up.auv)
            if self.wifi_range > 0.0 and holding:
                holds[up.auv] = later(t, self.w_us)
                self.stats["holds"] += 1
                return hold
            t_rel = max(t, max(reported.values(), default=t))
            self.stats["proceeds"] += 1
            self._release(up.rendezvous, t_rel)
            return self._proceed(t_rel)
        if self._from_p(up):
            holds[up.auv] = later(t, self.w_us)
            self.stats["holds"] += 1
            return hold
        self.stats["gos"] += 1
        x, y = up.target
        return (wire.GOTO_CONNECT, {"pos": up.target, "partner": up.partner, "time_us": self.w_us},
                f"go: GOTO ({rust_float(x)}, {rust_float(y)}), then CONNECT {partner}")

    @staticmethod
    def _go_on(target):
        x, y = target
        return wire.GOTO_GO_ON, {"pos": target}, f"GOTO ({rust_float(x)}, {rust_float(y)}), then go on"

    @staticmethod
    def _proceed(t_rel):
        return wire.PROCEED_AT, {"time_us": t_rel}, f"proceed at {rust_float(t_rel / 1e6)} s"

    def episode_stats(self):
        return {"Planner": dict(self.stats)}
