"""Replan policies as data: the programs Algorithm 1 runs (Rust
`shared/core/src/policy.rs`, `predict.rs`), and the base class of your own.

A policy expands, when Algorithm 1 starts it, into a short program of
primitive operations, which the AUV runs one after the other:

- `Goto(point)`: travel on the surface to `point` (km);
- `Connect(partner, limit_us)`: listen for the AUV ids `partner` for at
  most `limit_us` µs;
- `Satellite()`: one satellite session with the planner (its reply
  replaces the rest of the program: the planner's orders);
- `HoldUntil(t_us)`: stay surfaced and stopped until `t_us`.

After every operation the AUV checks the failing rationale: AT and NEAR
may hold again after any move, CANCONNECT holds once a link with its
partners formed. When it holds, the plan resumes; when the program runs
out without it, Algorithm 1 starts the next policy.

Write your own by subclassing `Policy` (name, `beta`, `program`,
optionally `cost`) and listing it on an `Auv` subclass (auv.py).
"""

import math
from typing import NamedTuple, Optional, Tuple

from .federate import secs_to_us

Point = Tuple[float, float]

RATIONALE_KINDS = ("AT", "NEAR", "CANCONNECT")
# The five built-in policies, in the order of the stats' `policy_runs`
# (Rust `PolicyKind::ALL`).
BUILT_IN = ("R-SATELLITE", "R-GOTO-SATELLITE", "R-GOTO", "R-CONNECT-GOTO", "R-STAR-GOTO")


class Goto(NamedTuple):
    point: Point


class Connect(NamedTuple):
    partner: frozenset
    limit_us: int


class Satellite(NamedTuple):
    pass


class HoldUntil(NamedTuple):
    t_us: int


OPS = (Goto, Connect, Satellite, HoldUntil)


def distance(a: Point, b: Point) -> float:
    """Euclidean km, computed as Rust's `DVec2::distance` (sqrt of x² + y², no hypot)."""
    dx, dy = a[0] - b[0], a[1] - b[1]
    return math.sqrt(dx * dx + dy * dy)


class Constants:
    """The scenario's `[constants]` (Rust `Params`), with the integer times."""

    def __init__(self, c: dict):
        self.speed = float(c["speed_km_s"])
        self.wifi_range = float(c["wifi_range_km"])
        self.satellite_cost = float(c["satellite_cost_s"])
        self.wifi_attempt_cost = float(c["wifi_attempt_cost_s"])
        self.max_wifi_wait = float(c["max_wifi_wait_s"])
        self.gps_tolerance = float(c["gps_tolerance_km"])
        self.cw_us = secs_to_us(self.wifi_attempt_cost)
        self.w_us = secs_to_us(self.max_wifi_wait)
        self.s_us = secs_to_us(self.satellite_cost)

    def travel_us(self, km: float) -> int:
        """Time to travel `km` at speed v, whole µs."""
        return secs_to_us(km / self.speed)


class Situation(NamedTuple):
    """What a policy knows when it starts, or is costed (its α)."""

    auv: int
    kind: str  # the failing rationale: "AT", "NEAR" or "CANCONNECT"
    target: Point  # P: the rendezvous point, or AT/NEAR's location
    partner: frozenset  # CANCONNECT's partners (empty for AT/NEAR)
    position: Point  # where the AUV is now
    stage: int  # CANCONNECT: 1 GPS check failed, 2 listen timed out; 0 for AT/NEAR
    now_us: int
    constants: Constants
    # R-STAR-GOTO's draws (a uniform phase in [0, 1) and first point in 0..5,
    # from the Rust core's stream: chacha.py) and its circle's radius, km.
    star_phase: float = 0.0
    star_first: int = 0
    star_radius_km: float = 0.0

    @property
    def distance_km(self) -> float:
        """From the AUV to P."""
        return distance(self.position, self.target)


class Policy:
    """A replan policy. Subclass it and set:

    - `name`: how the trace names it (`running NAME`); not a built-in's name;
    - `beta`: the rationale kinds it may restore (Algorithm 1 lines 1-6);
    - `counts_as`: the built-in whose `policy_runs` slot counts its runs and
      whose name its track points carry as their mode (the stats and tracks
      files know only the five built-in policies);
    - `calls_satellite`: whether it hands over to the planner (with R = 0 the
      `predicted` cost of a policy that does not is infinite);
    - `program(situation)`: its operations (a non-empty list of `Goto`,
      `Connect`, `Satellite`, `HoldUntil`);
    - optionally `cost(situation)`: seconds it expects to need, used by the
      `predicted` sort (None, the default: walk its program as the built-in
      prediction does).

    One instance serves every AUV and episode of the process: keep what a
    run needs in its program, not in the instance.
    """

    name: str = ""
    beta: frozenset = frozenset({"CANCONNECT"})
    counts_as: str = "R-GOTO"
    calls_satellite: bool = False

    def program(self, s: Situation) -> list:
        raise NotImplementedError

    def cost(self, s: Situation) -> Optional[float]:
        return None

    def __repr__(self) -> str:
        return f"<policy {self.name}>"


class BuiltInPolicy(Policy):
    """One of the paper's policies, with the β the scenario gives it."""

    def __init__(self, name: str, beta):
        if name not in BUILT_IN:
            raise ValueError(f"`{name}` is not a built-in policy ({', '.join(BUILT_IN)})")
        self.name, self.counts_as = name, name
        self.beta = frozenset(beta)
        self.calls_satellite = name in ("R-SATELLITE", "R-GOTO-SATELLITE")

    def program(self, s: Situation) -> list:
        c = s.constants
        attempt = Connect(s.partner, c.cw_us)
        wait = Connect(s.partner, c.w_us)
        goto_p = Goto(s.target)
        if self.name == "R-SATELLITE":
            return [Satellite()]
        if self.name == "R-GOTO-SATELLITE":
            return [goto_p, Satellite()]
        if self.name == "R-GOTO":
            return [goto_p, wait]
        if self.name == "R-CONNECT-GOTO":
            return [attempt, goto_p, wait]
        ops = [attempt]  # R-STAR-GOTO
        for p in star_points(s.position, s.star_radius_km, s.star_phase, s.star_first):
            ops += [Goto(p), attempt]
        return ops + [goto_p, wait]


STAR_POINTS = 5


def star_points(center: Point, r: float, phase: float, first: int) -> list:
    """R-STAR-GOTO's visiting order (Rust `policy::star_points`): five points
    evenly spaced on a circle of radius `r` around `center` at `phase` (a
    fraction of a turn); `first` first, then always the unvisited point
    farthest from the current one (ties: lowest index)."""
    pts = []
    for k in range(STAR_POINTS):
        a = math.tau * (phase + k / STAR_POINTS)
        pts.append((center[0] + r * math.cos(a), center[1] + r * math.sin(a)))
    visited = [False] * STAR_POINTS
    order, cur = [], first % STAR_POINTS
    while True:
        visited[cur] = True
        order.append(pts[cur])
        here = pts[cur]
        best = None
        for k in range(STAR_POINTS):
            if not visited[k] and (best is None or distance(pts[best], here) < distance(pts[k], here)):
                best = k
        if best is None:
            return order
        cur = best


def predicted_cost_s(policy: Policy, s: Situation) -> float:
    """The `predicted` cost function (Rust `predict::predicted_cost_s`): walk
    the program from the AUV's position; a GOTO costs its distance over v,
    every listen but the last its full limit, the last one c_w, a session S
    plus the way to P and c_w."""
    c = s.constants
    if c.wifi_range <= 0.0 and not policy.calls_satellite:
        return math.inf
    ops = policy.program(s._replace(star_phase=0.0, star_first=0))  # the shape does not depend on the draws
    listens = [k for k, op in enumerate(ops) if isinstance(op, Connect)]
    last_listen = listens[-1] if listens else None
    at, t = s.position, 0.0
    for k, op in enumerate(ops):
        if isinstance(op, Goto):
            t += distance(at, op.point) / c.speed
            at = op.point
        elif isinstance(op, Connect) and k == last_listen:
            t += min(c.wifi_attempt_cost, op.limit_us / 1e6)
        elif isinstance(op, Connect):
            t += op.limit_us / 1e6
        elif isinstance(op, Satellite):
            t += c.satellite_cost + distance(at, s.target) / c.speed + c.wifi_attempt_cost
    return t
