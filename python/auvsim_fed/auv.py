"""An AUV, as the built-in one (`shared/core/src/federates/auv.rs`, MODEL.md §3-§6).

It runs its part of the team plan (INITIAL, GOTO, YOYO, CONNECT, SATELLITE,
END), checks each completed step's rationales (AT, NEAR, CANCONNECT), and
repairs a failing one with Algorithm 1: the policies whose β holds the
failing kind, sorted by the scenario's cost function, are run one after
the other until the rationale holds; a satellite policy hands over to the
planner, whose orders it then follows. Plan steps and policy programs are
both run as primitive tasks: `_start` begins the current one (messages,
timer), `_finish` takes its outcome and moves the cursor. Zero-length
tasks finish inline.

Run as it is, it gives the built-in AUV's bytes: the same messages in the
same order, the same trace, stats and track points
(examples/python/auv.py, tests/federation.rs). Subclass it to put your own
replan policy into Algorithm 1 (policies.py, docs/TUTORIAL.md):

    class SpiralAuv(Auv):
        custom_policies = (Spiral(),)   # tried before the scenario's, by default

and override `policy_table` (which policies, in which configured order) or
`sort` (the cost function) for more. docs/PROTOCOL.md §14 lists the rules.

R-STAR-GOTO's phase and first point are the Rust core's ChaCha8 draws,
reproduced by chacha.py; `learned` costs by learning.py (a learner per
cell, shared by the process's slots: build AUVs with `factory`). Refused,
with the key named: a cost function it does not know (`refusals`), and
`learned` for a subclass with policies of its own. The fault plan it
plays: its own restart (the crash with its mission log to the planner and
the gates, the fresh process's rejoin call and RESUME), its loss to a kill
(the clock and the launcher do that), and a restart of the ocean or a
gate (it sends again the request that process lost).
"""

import math
from typing import List, NamedTuple, Optional

from . import chacha, faults, learning, wire
from .errors import HookError, ProtocolError, ScenarioKeyError
from .federate import Federate, facts, later, schedule
from .planner import rust_float
from .plan import PlanError, TeamPlan, partner_names, partners_text
from .policies import (BUILT_IN, OPS, RATIONALE_KINDS, BuiltInPolicy, Connect, Constants, Goto, HoldUntil, Policy,
                       Satellite, Situation, distance, predicted_cost_s)

U32_MAX = 2**32 - 1
_KIND_TAG = {"AT": wire.AT, "NEAR": wire.NEAR, "CANCONNECT": wire.CANCONNECT}
NONE = frozenset()


class Failure(NamedTuple):
    """A failing rationale and where the plan resumes once it holds."""

    kind: str
    target: tuple  # P for CANCONNECT, the location for AT/NEAR
    tol: tuple  # NEAR's thresholds
    partner: frozenset
    rendezvous: int
    resume: int  # the plan step after recovery
    stage: int  # CANCONNECT: 1 GPS check failed, 2 listen timed out; 0 otherwise


class Order(NamedTuple):
    """The planner's reply, as a REPLY carries it."""

    tag: int
    partner: frozenset = NONE
    time_us: int = 0
    target: tuple = (0.0, 0.0)

    @staticmethod
    def of(m: wire.WireEnvelope) -> "Order":
        return Order(m.order, frozenset(wire.set_ids(m.partner)), m.time_us, (m.pos.x, m.pos.y))

    def facts(self) -> dict:
        """As Rust's `planner::order_facts`: the order, and where a go order sends the vehicle."""
        goes = self.tag in (wire.GOTO_CONNECT, wire.GOTO_GO_ON)
        return facts(self.target if goes else None, order=self.tag)

    def describe(self) -> str:
        """As Rust's `planner::describe` (the `orders` trace)."""
        x, y = (rust_float(v) for v in self.target)
        return {
            wire.CONNECT: lambda: f"hold: CONNECT {partners_text(self.partner)} for {rust_float(self.time_us / 1e6)} s",
            wire.GOTO_CONNECT: lambda: f"go: GOTO ({x}, {y}), then CONNECT {partners_text(self.partner)}",
            wire.PROCEED_AT: lambda: f"proceed at {rust_float(self.time_us / 1e6)} s",
            wire.GOTO_GO_ON: lambda: f"GOTO ({x}, {y}), then go on",
            wire.FAILED: lambda: "no reply: the session failed",
            wire.CALL_AGAIN: lambda: "hold: call the satellite again",
        }.get(self.tag, lambda: f"order {self.tag}")()


class Recovery:
    """Algorithm 1 in progress for one failing rationale."""

    __slots__ = ("failure", "queue", "program", "op", "policy", "completes", "runs")

    def __init__(self, failure: Failure, queue: List[Policy], runs: list):
        self.failure, self.queue = failure, queue
        # Policies run for this failure so far: (context, name, start µs), for learning.
        self.runs = runs
        self.program: list = []
        self.op = 0
        # Who wrote the program: a policy, or (None) the planner's orders,
        # which restore the rationale when run out (`completes`) or not.
        self.policy: Optional[Policy] = None
        self.completes = False


def refusals(scenario: dict, role: str) -> List[str]:
    """What in `scenario` this AUV cannot reproduce, one sentence each, naming the key."""
    out = []
    replan = scenario.get("replan", {})
    cost = replan.get("cost", "fixed")
    if cost not in ("fixed", "predicted", "learned"):
        out.append(f"[replan] cost = \"{cost}\" is not a cost function the Python AUV knows")
    return out


class Auv(Federate):
    """The built-in AUV. Class attribute `custom_policies`: your policies
    (policies.Policy instances), tried in Algorithm 1 like the built-in ones."""

    custom_policies: tuple = ()
    # The fault plan's restart of an AUV is the federate's own act (it
    # sends its mission log, then the host replaces the process), not the
    # host's generic crash of a process (host.py).
    plays_own_restart = True

    def __init__(self, scenario: dict, auv: int, learner: Optional[learning.CellLearner] = None):
        role = f"auv:{auv}"
        refused = refusals(scenario, role)
        if refused:
            raise ScenarioKeyError(f"{type(self).__name__} refuses this scenario: {refused[0]}. Run it with the "
                                   f"built-in AUV (no --federate {role}), or without that key")
        self.id, self.scenario = auv, scenario
        self.constants = Constants(scenario["constants"])
        self.cost_function = scenario.get("replan", {}).get("cost", "fixed")
        try:
            self.plan = TeamPlan(scenario["plan"]["inline"])
        except PlanError as e:
            raise ScenarioKeyError(f"[plan] cannot be read by the Python AUV: {e}") from None
        self.start = tuple(scenario["team"]["start"][auv - 1])
        self.seed = int(scenario.get("seed", 1))
        star_radius = scenario.get("readings", {}).get("star_radius_km")
        self.star_radius_km = self.constants.wifi_range if star_radius is None else float(star_radius)
        self.satellite_fallback = BuiltInPolicy("R-SATELLITE", RATIONALE_KINDS)
        self.table = self.policy_table()
        self._check_table()
        # `learned` costs: this process's learner of the cell (shared by its slots: `factory`).
        replan = scenario.get("replan", {})
        self.learner = learner if self.cost_function == "learned" else None
        self.ucb_c = float(replan.get("ucb_c", 0.5))
        self.explore_episodes = int(replan.get("explore_episodes", 100))
        self.batch = int(replan.get("batch", 16))
        if self.cost_function == "learned":
            if learner is None:
                raise ScenarioKeyError(f"[replan] cost = \"learned\": build {type(self).__name__} with "
                                       "auv.factory, which keeps a learner per cell")
            custom = [p.name for p in self.table if not isinstance(p, BuiltInPolicy)]
            if custom:
                raise ScenarioKeyError(f"[replan] cost = \"learned\" learns the five built-in policies only; "
                                       f"{type(self).__name__} adds {', '.join(custom)}")
        self._reset()

    # ---- hooks ----------------------------------------------------------

    def scenario_policies(self) -> List[Policy]:
        """The scenario's `[replan] policies` with their β, in its order."""
        replan = self.scenario.get("replan", {})
        beta = replan.get("beta", {})
        out = []
        for name in replan.get("policies", ["R-GOTO", "R-SATELLITE"]):
            name = name.upper()
            default = RATIONALE_KINDS if name in ("R-SATELLITE", "R-GOTO-SATELLITE") else ("CANCONNECT",)
            out.append(BuiltInPolicy(name, [b.upper() for b in beta.get(name, default)]))
        return out

    def policy_table(self) -> List[Policy]:
        """Every policy Algorithm 1 may choose from, in the configured order
        (the `fixed` cost order; the tie order of `predicted`). By default
        `custom_policies` first, then the scenario's."""
        return list(self.custom_policies) + self.scenario_policies()

    def sort(self, candidates: List[Policy], situation: Situation) -> List[Policy]:
        """`candidates` cheapest first (Algorithm 1 line 7): `fixed` keeps
        their order; `predicted` sorts by `Policy.cost`, else the predicted
        seconds of the program (ties keep the order). Asked when Algorithm 1
        starts and again, for the policies not yet tried, each time one is
        chosen (the AUV has moved): return the same policies, reordered."""
        if self.cost_function == "learned":
            if self.costs is None:
                return list(candidates)
            c = self.ucb_c if self.episode < self.explore_episodes else 0.0
            ctx = learning.context(situation.kind, situation.stage, situation.distance_km)
            by_name = {p.name: p for p in candidates}
            return [by_name[n] for n in self.costs.order(ctx, [p.name for p in candidates], c)]
        if self.cost_function != "predicted":
            return list(candidates)

        def cost(p):
            c = p.cost(situation)
            return predicted_cost_s(p, situation) if c is None else float(c)

        ranked = sorted(enumerate(candidates), key=lambda ip: (cost(ip[1]), ip[0]))
        return [p for _, p in ranked]

    def _check_table(self) -> None:
        names = set()
        for p in self.table:
            if not isinstance(p, Policy):
                raise HookError(self.policy_table, f"listed {p!r}; every entry must be a policies.Policy")
            if not p.name or p.name in names:
                raise HookError(self.policy_table, f"listed a policy named {p.name!r}: names must be non-empty "
                                                   "and distinct")
            if not isinstance(p, BuiltInPolicy) and p.name.upper() in BUILT_IN:
                raise HookError(p.program, f"is named {p.name}, a built-in policy's name; choose another")
            if p.counts_as not in BUILT_IN:
                raise HookError(p.program, f"counts as {p.counts_as!r}, not one of {', '.join(BUILT_IN)}")
            if not set(p.beta) <= set(RATIONALE_KINDS):
                raise HookError(p.program, f"has beta {sorted(p.beta)}, not a subset of {RATIONALE_KINDS}")
            names.add(p.name)

    # ---- state ------------------------------------------------------------

    def _reset(self) -> None:
        self.pos = self.start
        self.pc = 0
        self.activity = "idle"  # idle moving surfacing listening linked satellite holding done
        self.move_to, self.submerged = None, False
        self.linked_with = NONE
        self.timer = None
        self.recovery: Optional[Recovery] = None
        self.link = NONE  # the paper's C: the partners of the link the last CONNECT formed
        self.surfacings = 0
        self.star_draws = 0  # R-STAR-GOTO starts so far: the counter of its random stream
        self.leg_target = (0.0, 0.0)
        self.last_request = {}  # ocean/wifi/satellite -> (body, fields), resent when it restarts
        self.completion_us = None
        self.crash_at = None  # when the fault plan restarts this AUV's process in this episode
        self.surfaced_km = self.submerged_km = 0.0
        self.replans = 0
        self.policy_runs = [0] * len(BUILT_IN)
        # Runs of each policy by its own name (custom ones included): what
        # `policy_runs` cannot tell apart.
        self.runs_by_name = {}
        self.costs = None  # the learned table this episode sees
        self.experience = []  # this episode's (context, policy, cost_s), for the learner

    def steps(self):
        return self.plan.steps(self.id)

    def begin_episode(self, episode, out):
        self._reset()
        self.episode = episode
        self.crash_at = faults.restart_of(self.scenario, episode, f"auv:{self.id}")
        if self.learner is not None:
            self.costs = self.learner.table_for(episode, self.batch)
        self._mark(out, "start", "surfaced")
        self._run(out)

    def finished(self) -> bool:
        return self.activity == "done"

    def next_event(self):
        if self.crash_at is not None and self.activity != "done":
            crash = (self.crash_at, 0)
            return crash if self.timer is None else min(self.timer, crash)
        return self.timer

    def episode_stats(self):
        # Asked once, when the episode ends (not when it is abandoned): the
        # learner takes its experience then, as the Rust host does.
        if self.learner is not None:
            self.learner.finished(self.episode, self.experience)
            self.experience = []
        return {"Auv": {"id": self.id, "stats": {
            "completion_us": self.completion_us, "surfaced_km": self.surfaced_km,
            "submerged_km": self.submerged_km, "replans": self.replans, "policy_runs": list(self.policy_runs),
            "lost": False}}}

    # ---- tracks ----------------------------------------------------------

    def _mode(self):
        r = self.recovery
        if r is None:
            return "plan"
        return {"policy": r.policy.counts_as} if r.policy is not None else "planner"

    def _mark(self, out, event, activity, at=None, **fields):
        """A track point at the vehicle's position (or `at`): `to`, `displaced`
        as (x, y), `partner` as ids, `until_us`."""
        if not out.tracing:
            return
        x, y = self.pos if at is None else at
        t = {"auv": self.id, "event": event, "activity": activity, "mode": self._mode(), "x": x, "y": y}
        for k, v in fields.items():
            if k == "partner":
                if v:
                    t[k] = sorted(v)
            elif v is not None:
                t[k] = list(v) if isinstance(v, tuple) else v
        out.track(t)

    def _mark_failure(self, f: Failure, out):
        self._mark(out, "rationale_failed", "surfaced", to=f.target, partner=f.partner)

    # ---- tasks ----------------------------------------------------------

    def _current_task(self):
        r = self.recovery
        if r is not None:
            op = r.program[r.op]
            if isinstance(op, Goto):
                return ("move", tuple(op.point), False)
            if isinstance(op, Connect):
                return ("connect", frozenset(op.partner), op.limit_us)
            if isinstance(op, Satellite):
                return ("satellite",)
            return ("hold", op.t_us)
        step = self.steps()[self.pc]
        a = step.action
        if a in ("INITIAL", "END", "SATELLITE"):
            return (a.lower(),)
        if a in ("GOTO", "YOYO"):
            return ("move", step.point, a == "YOYO")
        return ("connect", step.partner, self.constants.w_us)

    def _run(self, out):
        """Starts tasks until one has to wait for time or a message."""
        while self.activity != "done":
            outcome = self._start(self._current_task(), out)
            if outcome is None:
                return
            self._finish(outcome, out)

    def _start(self, task, out):
        """Begins `task`; its outcome if it finished at once, else None."""
        kind = task[0]
        if kind == "initial":
            return ("completed",)
        if kind == "end":
            self.activity = "done"
            self.completion_us = out.now[0]
            out.trace_with("end", lambda: (facts(self.pos), f"END at ({self.pos[0]:.6f}, {self.pos[1]:.6f})"))
            self._mark(out, "end", "done")
            return None
        if kind == "move":
            _, to, submerged = task
            self.link = NONE
            km = distance(self.pos, to)
            if submerged:
                self.submerged_km += km
            else:
                self.surfaced_km += km
            dt = self.constants.travel_us(km)
            verb = "yoyo" if submerged else "goto"
            out.trace_with(verb, lambda: (facts(to), f"to ({rust_float(to[0])}, {rust_float(to[1])}), {km:.6f} km, "
                                                     f"{dt / 1e6:.6f} s"))
            self.activity, self.move_to, self.submerged = "moving", to, submerged
            self._mark(out, "dive" if submerged else "transit", "diving" if submerged else "transit", to=to)
            if dt == 0 and not submerged:
                self.pos = to
                self.activity = "idle"
                self._mark(out, "arrived", "surfaced")
                return ("completed",)
            self.timer = schedule(out.now, later(out.now[0], dt))
            return None
        if kind == "connect":
            _, partner, limit_us = task
            self.link = NONE
            self.activity = "listening"
            until_us = later(out.now[0], limit_us)
            out.trace_with("connect", lambda: (facts(self.pos, partner),
                                               f"listening for {partner_names(partner)} until {until_us / 1e6:.6f} s"))
            self._mark(out, "listen", "listening", partner=partner, until_us=until_us)
            self._request(wire.WIFI, wire.LISTEN, out, partner=sorted(partner), pos=self.pos, time_us=until_us)
            return None
        if kind == "satellite":
            self.activity = "satellite"
            uplink = self._uplink()
            out.trace("satellite", "session opened")
            self._mark(out, "satellite", "satellite")
            self._request(wire.SATELLITE, wire.SAT_REQUEST, out, **uplink)
            return None
        _, t = task  # hold
        if t <= out.now[0]:
            return ("completed",)
        self.activity = "holding"
        self.timer = schedule(out.now, t)
        self._mark(out, "hold", "holding", until_us=t)
        return None

    def _uplink(self) -> dict:
        r = self.recovery
        if r is None:
            kind, target, partner, rendezvous = "AT", self.pos, NONE, U32_MAX
        else:
            f = r.failure
            kind, target, partner, rendezvous = f.kind, f.target, f.partner, f.rendezvous
        return {"uplink_auv": self.id, "flags": wire.UPLINK_HAS_FAILURE if r is not None else 0,
                "uplink_pos": self.pos, "failing_kind": _KIND_TAG[kind], "failing_target": target,
                "failing_partner": sorted(partner), "failing_rendezvous": rendezvous}

    def _request(self, to, body, out, **fields):
        """Sends a request and keeps it, in case that process restarts before it answers."""
        self.last_request[to] = (body, fields)
        out.send(to, body, **fields)

    # ---- outcomes ----------------------------------------------------------

    def _finish(self, outcome, out):
        self.activity = "idle"
        if self.recovery is not None:
            self._finish_recovery_op(outcome, out)
        else:
            self._finish_step(outcome, out)

    def _finish_step(self, outcome, out):
        step = self.pc
        s = self.steps()[step]
        if s.action == "SATELLITE" and outcome[0] == "reply" and outcome[1].tag == wire.FAILED:
            return  # a plan SATELLITE whose session failed is simply made again
        if s.action == "CONNECT" and outcome[0] == "expired":
            f = Failure("CANCONNECT", self._rendezvous_location(step) or self.pos, (0.0, 0.0), s.partner,
                        self.plan.connect_index[(self.id, step)], step + 1, 2)
            out.trace("rationale_failed", lambda: f"CANCONNECT({partners_text(s.partner)}): no link within W (stage 2)")
            self._mark_failure(f, out)
            return self._algorithm1(f, out)
        self._check_rationales(step, out)

    def _rendezvous_location(self, step):
        rv = self.plan.rendezvous_of(self.id, step)
        if rv is None:
            return None
        # As the Rust AUV: member 0's location if it is the first member, else member 1's.
        return rv.location[0 if rv.members[0] == self.id else 1]

    def _check_rationales(self, step, out):
        c = self.constants
        s = self.steps()[step]
        for r in s.rationales:
            f = None
            if r.kind == "AT":
                if not at(self.pos, r.at, c.gps_tolerance):
                    f = Failure("AT", r.at, (0.0, 0.0), NONE, U32_MAX, step + 1, 0)
            elif r.kind == "NEAR":
                if not near(self.pos, r.at, r.tol):
                    f = Failure("NEAR", r.at, r.tol, NONE, U32_MAX, step + 1, 0)
            elif s.action == "CONNECT":
                # Carried by the CONNECT itself: it holds iff the link formed.
                if not r.partner <= self.link:
                    f = Failure("CANCONNECT", self._rendezvous_location(step) or self.pos, (0.0, 0.0), r.partner,
                                self.plan.connect_index[(self.id, step)], step + 1, 2)
            elif s.action in ("GOTO", "YOYO"):
                # Carried by a move ending at P: stage 1, by GPS.
                if distance(self.pos, s.point) >= c.wifi_range:
                    f = Failure("CANCONNECT", s.point, (0.0, 0.0), r.partner,
                                self.plan.connect_index[(self.id, step + 1)], step + 2, 1)
            if f is not None:
                out.trace_with("rationale_failed", lambda: (facts(self.pos), f"{r} at ({self.pos[0]:.6f}, {self.pos[1]:.6f}), "
                                                            f"{distance(self.pos, f.target):.6f} km from its target"))
                self._mark_failure(f, out)
                return self._algorithm1(f, out)
        self.pc = step + 1

    # ---- Algorithm 1 -------------------------------------------------------

    def situation(self, f: Failure, now_us: int) -> Situation:
        """What the sort and the policies see for failure `f` from here."""
        return Situation(self.id, f.kind, f.target, f.partner, self.pos, f.stage, now_us, self.constants,
                         star_radius_km=self.star_radius_km)

    def _sorted(self, candidates, f, now_us):
        got = self.sort(list(candidates), self.situation(f, now_us))
        if sorted(map(id, got)) != sorted(map(id, candidates)):
            raise HookError(self.sort, f"returned {got!r}; it must return the candidates {candidates!r} reordered")
        return got

    def _algorithm1(self, f: Failure, out):
        """The applicable policies, sorted by the cost function, run in order
        until the rationale holds or a satellite policy hands over."""
        self.replans += 1
        applicable = [p for p in self.table if f.kind in p.beta]
        queue = self._sorted(applicable, f, out.now[0])
        # A failure that comes back (a failed session, a planner's CONNECT that
        # timed out) is the same failure to the learner: its runs carry on.
        runs = self.recovery.runs if self.recovery is not None else []
        out.trace("algorithm1", lambda: f"{f.kind} failing; policies {', '.join(p.name for p in queue)}")
        self.recovery = Recovery(f, queue, runs)
        self._next_policy(out)

    def _next_policy(self, out):
        r = self.recovery
        # The cheapest remaining policy from where the AUV is now (with `fixed`, the configured order).
        ranked = self._sorted(r.queue, r.failure, out.now[0])
        choice = ranked[0] if ranked else None
        r.queue = [p for p in r.queue if p is not choice]
        # Should the queue run dry, the satellite is the fallback of last resort.
        policy = choice if choice is not None else self.satellite_fallback
        s = self.situation(r.failure, out.now[0])
        r.runs.append((learning.context(s.kind, s.stage, s.distance_km), policy.name, out.now[0]))
        if isinstance(policy, BuiltInPolicy) and policy.name == "R-STAR-GOTO":
            rng = chacha.Stream(self.seed, self.episode, self.id, chacha.STAR, self.star_draws)
            self.star_draws += 1
            phase = rng.random_f64()
            s = s._replace(star_phase=phase, star_first=rng.random_below(5))
        r.program = self._program(policy, s)
        r.op = 0
        r.policy, r.completes = policy, False
        self.policy_runs[BUILT_IN.index(policy.counts_as)] += 1
        self.runs_by_name[policy.name] = self.runs_by_name.get(policy.name, 0) + 1
        out.trace("policy", lambda: f"running {policy.name}")
        self._mark(out, "policy", "surfaced", to=s.target, partner=s.partner)

    def _program(self, policy: Policy, s: Situation) -> list:
        ops = policy.program(s)
        if not isinstance(ops, (list, tuple)) or not ops or not all(isinstance(op, OPS) for op in ops):
            raise HookError(policy.program, f"returned {ops!r}; it must return a non-empty list of "
                                            "Goto, Connect, Satellite and HoldUntil")
        team = set(range(1, len(self.scenario["team"]["start"]) + 1)) - {self.id}
        for op in ops:
            why = _bad_op(op, team)
            if why:
                raise HookError(policy.program, f"returned {op!r}: {why}")
        return list(ops)

    def _finish_recovery_op(self, outcome, out):
        r = self.recovery
        f = r.failure
        if outcome[0] == "linked" and f.kind == "CANCONNECT" and f.partner <= outcome[1]:
            return self._recovered(out)
        if outcome[0] == "reply":
            order = outcome[1]
            if order.tag == wire.FAILED:
                # No reply reached the AUV: the rationale still fails; start again.
                out.trace("rationale_failed", lambda: f"{f.kind}: the satellite session failed")
                self._mark_failure(f, out)
                return self._algorithm1(f, out)
            program, completes = {
                wire.CONNECT: lambda: ([Connect(order.partner, order.time_us)], False),
                wire.GOTO_CONNECT: lambda: ([Goto(order.target), Connect(order.partner, order.time_us)], False),
                wire.PROCEED_AT: lambda: ([HoldUntil(order.time_us)], True),
                wire.GOTO_GO_ON: lambda: ([Goto(order.target)], True),
                # Hold by satellite: the reply to this second call replaces the program.
                wire.CALL_AGAIN: lambda: ([Satellite()], False),
            }.get(order.tag, lambda: (None, None))()
            if program is None:
                raise ProtocolError(f"protocol violation by satellite: a reply with order {order.tag} reached "
                                    f"auv:{self.id} while it recovers (only a rejoining AUV is resumed)")
            out.trace_with("orders", lambda: (order.facts(), order.describe()))
            r.program, r.op, r.policy, r.completes = program, 0, None, completes
            self._mark(out, "orders", "surfaced")
            return
        # AT and NEAR may hold again after any move.
        c = self.constants
        holds = ((f.kind == "AT" and at(self.pos, f.target, c.gps_tolerance))
                 or (f.kind == "NEAR" and near(self.pos, f.target, f.tol)))
        if holds:
            return self._recovered(out)
        r.op += 1
        if r.op < len(r.program):
            return
        if r.policy is None and r.completes:
            self._recovered(out)
        elif r.policy is None:
            out.trace("rationale_failed", lambda: f"{f.kind}: planner-ordered CONNECT timed out")
            self._mark_failure(f, out)
            self._algorithm1(f, out)
        else:
            name = r.policy.name
            out.trace("policy_failed", lambda: f"{name} did not restore {f.kind}")
            self._next_policy(out)

    def _recovered(self, out):
        r = self.recovery
        self.recovery = None
        if self.learner is not None:
            for ctx, name, start in r.runs:
                self.experience.append((ctx, name, (out.now[0] - start) / 1e6))
        out.trace("recovered", lambda: f"{r.failure.kind} holds; plan resumes at step {r.failure.resume}")
        self.pc = r.failure.resume
        self._mark(out, "recovered", "surfaced")

    # ---- messages and timer ----------------------------------------------

    def advance(self, inbox, out):
        if self.crash_at is not None and out.now[0] >= self.crash_at and self.activity != "done":
            return self._crash(out)  # nothing is due to it at this instant (the hosts hold it back)
        for m in inbox:
            self._on_message(m, out)
        if self.timer is not None and self.timer <= out.now:
            self._on_timer(out)

    def _peer_restarted(self, sender, out):
        """The ocean or a gate restarted (its fresh process's hello): if this
        AUV still waits on it, it sends its request again."""
        waits = {wire.OCEAN: ("surfacing",), wire.WIFI: ("listening",), wire.SATELLITE: ("satellite", "rejoining")}
        if self.activity in waits.get(sender, ()) and sender in self.last_request:
            body, fields = self.last_request[sender]
            out.trace("resend", lambda: f"{wire.BODY_NAMES[body]} to the restarted {wire.role_name(sender)}")
            out.send(sender, body, **fields)

    def _on_message(self, m, out):
        if m.body == wire.CRASHED:
            return self._peer_restarted(m.sender, out)
        if m.body == wire.SURFACED and self.activity == "surfacing":
            self.pos = (m.pos.x, m.pos.y)
            out.trace_with("surfaced", lambda: (facts(self.pos), f"at ({self.pos[0]:.6f}, {self.pos[1]:.6f})"))
            d = (self.pos[0] - self.leg_target[0], self.pos[1] - self.leg_target[1])
            self._mark(out, "surfaced", "surfaced", displaced=d)
            outcome = ("completed",)
        elif m.body == wire.LINKED and self.activity == "listening":
            partner = frozenset(wire.set_ids(m.partner))
            self.link = partner
            self.activity, self.linked_with = "linked", partner
            self.timer = schedule(out.now, m.time_us)
            self._mark(out, "linked", "linked", partner=partner)
            return
        elif m.body == wire.LISTEN_EXPIRED and self.activity == "listening":
            self._mark(out, "listen_expired", "surfaced")
            outcome = ("expired",)
        elif m.body == wire.REPLY and self.activity == "satellite":
            self._mark(out, "session_end", "surfaced")
            outcome = ("reply", Order.of(m))
        elif m.body == wire.REPLY and self.activity == "rejoining":
            return self._rejoined(m, out)
        else:
            # Not a state the protocol allows: the sender broke it.
            raise ProtocolError(f"protocol violation by {wire.role_name(m.sender)}: a {m.name()} message sent at "
                                f"{m.sent_us / 1e6:.6f}s#{m.sent_micro} reached auv:{self.id} while it expects "
                                f"none ({self.activity})")
        self._finish(outcome, out)
        self._run(out)

    def _on_timer(self, out):
        self.timer = None
        if self.activity == "moving" and self.submerged:
            to = self.move_to
            self.surfacings += 1
            self.activity = "surfacing"
            self.leg_target = to
            self._mark(out, "surfacing", "surfacing", at=to, to=to)
            dive_us = self.constants.travel_us(distance(self.pos, to))
            self._request(wire.OCEAN, wire.SURFACING, out, pos=to, count=self.surfacings, dive_from=self.pos,
                          dive_us=dive_us)
            return
        if self.activity == "moving":
            self.pos = self.move_to
            self._mark(out, "arrived", "surfaced")
            outcome = ("completed",)
        elif self.activity == "linked":
            partner = self.linked_with
            out.trace_with("connected", lambda: (facts(vehicles=partner), f"CONNECT with {partner_names(partner)} complete"))
            self._mark(out, "connected", "surfaced", partner=partner)
            outcome = ("linked", partner)
        elif self.activity == "holding":
            self._mark(out, "released", "surfaced")
            outcome = ("completed",)
        else:
            out.trace("unexpected", lambda: f"timer while {self.activity}")
            return
        self._finish(outcome, out)
        self._run(out)


    # ---- the fault plan's restart of this AUV ---------------------------

    def _hull_position(self, now):
        """Where the hull is now: on a move, the point reached along its leg."""
        if self.activity == "moving" and self.timer is not None:
            to = self.move_to
            total = self.constants.travel_us(distance(self.pos, to))
            left = min(max(self.timer[0] - now[0], 0), total)
            if total == 0:
                return to
            f = left / total
            return (to[0] + (self.pos[0] - to[0]) * f, to[1] + (self.pos[1] - to[1]) * f)
        return self.pos

    def _crash(self, out):
        """The mission computer goes down: the hull stops where it is; its
        log goes to the planner, and the gates forget its listen and session."""
        position = self._hull_position(out.now)
        if self.activity == "moving":  # the rest of an interrupted leg is never flown
            unflown = distance(position, self.move_to)
            if self.submerged:
                self.submerged_km -= unflown
            else:
                self.surfaced_km -= unflown
        # A CONNECT whose link formed is complete for the partners, so it is
        # complete in the log too: the fresh process goes on after it.
        r = self.recovery
        if self.activity == "linked" and r is not None and r.failure.kind == "CANCONNECT" \
                and r.failure.partner <= self.linked_with:
            step = r.failure.resume
        elif self.activity == "linked" and r is None:
            step = min(self.pc + 1, max(len(self.steps()) - 1, 0))
        else:
            step = self.pc
        log = {"log_step": step, "log_pos": position, "log_surfacings": self.surfacings,
               "log_star_draws": self.star_draws,
               "log_replans": self.replans, "log_policy_runs": list(self.policy_runs),
               "log_surfaced_km": self.surfaced_km, "log_submerged_km": self.submerged_km}
        out.trace_with("crash", lambda: (facts(position), f"mission computer down at step {self.pc} "
                                                         f"at ({position[0]:.6f}, {position[1]:.6f})"))
        for to in (wire.PLANNER, wire.WIFI, wire.SATELLITE):
            out.send(to, wire.CRASHED, **log)
        self.activity = "crashed"
        # The fresh process takes over two microsteps later, once the log has
        # reached the planner and the gates.
        self.timer = (out.now[0], out.now[1] + 2)
        self.recovery = None
        self.crash_at = None
        out.restart = True

    def durable_log(self):
        """With `learned` costs, the episode's policy outcomes so far survive
        a crash (the Rust AUV's `durable_log`): the learner still gets them."""
        if self.learner is None:
            return None
        return [[list(ctx), name, cost_s] for ctx, name, cost_s in self.experience]

    def restore(self, log) -> None:
        self.experience = [(tuple(ctx), name, float(cost_s)) for ctx, name, cost_s in log]

    def rejoin(self, episode, out):
        """A fresh process: it asks the planner, over the satellite, for its
        plan and position (one session of cost S). Nothing of the crashed
        one survives but what was durable: the outcomes `restore`d just
        before, and the learned table (the process's learners are durable)."""
        experience = self.experience
        self._reset()
        self.experience = experience
        self.episode = episode
        if self.learner is not None:
            self.costs = self.learner.table_for(episode, self.batch)
        self._call_for_rejoin(out)

    def _call_for_rejoin(self, out):
        self.activity = "rejoining"
        uplink = self._uplink()
        uplink["flags"] |= wire.UPLINK_REJOIN
        out.trace("rejoin", "asking the planner for plan and position")
        self._request(wire.SATELLITE, wire.SAT_REQUEST, out, **uplink)

    def _rejoined(self, m, out):
        """The planner's answer to a rejoin call."""
        order = Order.of(m)
        if order.tag == wire.FAILED:  # the session failed (outage, drop): call again
            out.trace_with("rejoin_failed", lambda: (order.facts(), order.describe()))
            return self._call_for_rejoin(out)
        if order.tag != wire.RESUME:  # the answer to a call the crashed process made
            out.trace("unexpected", lambda: f"stale reply while rejoining: {order.describe()}")
            return
        self.pc = m.log_step
        self.pos = (m.log_pos.x, m.log_pos.y)
        self.surfacings = m.log_surfacings
        self.star_draws = m.log_star_draws
        self.replans = m.log_replans
        self.policy_runs = list(m.log_policy_runs)
        self.surfaced_km, self.submerged_km = m.log_surfaced_km, m.log_submerged_km
        self.activity = "idle"
        out.trace_with("rejoined", lambda: (facts(self.pos), f"resuming step {self.pc} "
                                                             f"at ({self.pos[0]:.6f}, {self.pos[1]:.6f})"))
        self._mark(out, "rejoined", "surfaced")
        self._run(out)


def _bad_op(op, partners) -> str:
    """Why a policy's op cannot be run (so the error names the policy, not a message later), or ""."""
    def finite(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    def time(v):
        return isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= wire.MAX_SIM_US

    if isinstance(op, Goto) and not (len(op.point) == 2 and all(finite(v) for v in op.point)):
        return "the point must be two finite numbers of km"
    if isinstance(op, Connect) and not set(op.partner) <= partners:
        # Empty is allowed: R-GOTO restoring NEAR listens for nobody, as in Rust.
        return f"the partners must be a set of this team's other AUVs {sorted(partners)}"
    if isinstance(op, Connect) and not time(op.limit_us):
        return "the limit must be whole µs, 0 ..= 2^53"
    if isinstance(op, HoldUntil) and not time(op.t_us):
        return "the time must be whole µs, 0 ..= 2^53"
    return ""


def at(pos, l, g) -> bool:
    """AT (eq. 2 with the GPS tolerance)."""
    return abs(pos[0] - l[0]) <= g and abs(pos[1] - l[1]) <= g


def near(pos, l, tol) -> bool:
    """NEAR (eq. 3)."""
    return abs(pos[0] - l[0]) < tol[0] and abs(pos[1] - l[1]) < tol[1]


def factory(cls=Auv):
    """`make(role, cell)` for `host.main`: an instance of `cls` for each AUV
    of the cell's team, the idle federate for an AUV beyond it."""
    learners = {}  # cell -> this process's learner of `learned` costs, shared by its slots

    def make(role, cell):
        auv = int(role[4:])
        if auv > cell.n_auvs:
            return Federate()
        learned = cell.scenario.get("replan", {}).get("cost") == "learned"
        if learned and cell.index not in learners:
            learners[cell.index] = learning.CellLearner(learning.start_table(cell.scenario, auv))
        return cls(cell.scenario, auv, learners[cell.index] if learned else None)

    def learned_tables():
        """Every cell's table, every finished episode applied (`parts/<stem>.learned.json`)."""
        return {str(c): l.final_table().to_json() for c, l in sorted(learners.items())}

    def durable_learners():
        """The learners, for the process that replaces this one (the fault plan's restart)."""
        return {str(c): l.to_json() for c, l in sorted(learners.items())}

    def restore_learners(saved: dict):
        learners.update({int(c): learning.CellLearner.from_json(d) for c, d in saved.items()})

    make.learned_tables = learned_tables
    make.durable_learners, make.restore_learners = durable_learners, restore_learners
    return make

