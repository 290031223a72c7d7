"""The team plan as the AUV reads it (Rust `shared/core/src/plan.rs`).

The launcher has already parsed and validated the plan (every CONNECT
paired, INITIAL first, END last, no deadlock) before it wrote the
campaign, so this reads only what an AUV needs: each vehicle's steps with
their rationales, the CONNECTs the AUV adds itself after a move carrying
CANCONNECT (`insert_implicit_connects`), and the rendezvous with their ids
and locations, numbered exactly as the Rust core numbers them (the planner
and the uplink speak of rendezvous by id). Anything it cannot read raises
`PlanError` naming the line, rather than guessing.
"""

from typing import Dict, List, NamedTuple, Optional, Tuple

from .planner import rust_float

Point = Tuple[float, float]
Partners = frozenset  # AUV ids


class PlanError(ValueError):
    """A plan line this reader does not understand (the launcher would have refused it too)."""


class Rationale(NamedTuple):
    kind: str  # "AT", "NEAR" or "CANCONNECT"
    at: Optional[Point] = None
    tol: Optional[Point] = None
    partner: Partners = frozenset()

    def __str__(self) -> str:
        """As Rust's `Display for Rationale` (trace texts)."""
        if self.kind == "AT":
            return f"AT({rust_float(self.at[0])}, {rust_float(self.at[1])})"
        if self.kind == "NEAR":
            return (f"NEAR({rust_float(self.at[0])}, {rust_float(self.at[1])}, "
                    f"{rust_float(self.tol[0])}, {rust_float(self.tol[1])})")
        return f"CANCONNECT({', '.join(str(a) for a in sorted(self.partner))})"


class Step(NamedTuple):
    action: str  # INITIAL, END, GOTO, YOYO, CONNECT, SATELLITE
    point: Optional[Point] = None  # GOTO, YOYO
    partner: Partners = frozenset()  # CONNECT
    rationales: tuple = ()
    line: int = 0
    implicit: bool = False


class Rendezvous(NamedTuple):
    id: int
    members: List[int]  # lowest first
    steps: List[int]  # each member's CONNECT step, same order
    location: List[Optional[Point]]  # the end of the move before each member's CONNECT


class TeamPlan:
    def __init__(self, text: str):
        self.auvs: List[List[Step]] = _parse(text)
        for steps in self.auvs:
            _insert_implicit_connects(steps)
        self.rendezvous, self.connect_index = _pair_connects(self.auvs)

    def steps(self, auv: int) -> List[Step]:
        return self.auvs[auv - 1]

    def rendezvous_of(self, auv: int, step: int) -> Optional[Rendezvous]:
        rid = self.connect_index.get((auv, step))
        return None if rid is None else self.rendezvous[rid]


def partners_text(p) -> str:
    """`2 3`: as Rust's `Display for Partners`."""
    return " ".join(str(a) for a in sorted(p))


def partner_names(p) -> str:
    """`auv:2, auv:3`: as Rust's `Partners::names`."""
    return ", ".join(f"auv:{a}" for a in sorted(p))


def _number(word: str, line: int) -> float:
    try:
        v = float(word)
    except ValueError:
        raise PlanError(f"plan line {line}: `{word}` is not a number") from None
    if "_" in word:  # Python reads 1_0 as 10; Rust does not
        raise PlanError(f"plan line {line}: `{word}` is not a number")
    return v


def _ids(words, line: int) -> Partners:
    try:
        ids = frozenset(int(w) for w in words)
    except ValueError:
        raise PlanError(f"plan line {line}: `{' '.join(words)}` are not AUV ids") from None
    if not ids:
        raise PlanError(f"plan line {line}: a partner list without ids")
    return ids


def _parse(text: str) -> List[List[Step]]:
    auvs: Dict[int, List[Step]] = {}
    current = None
    for n, raw in enumerate(text.splitlines(), start=1):
        body = raw.split("#", 1)[0]
        if not body.strip():
            continue
        words = body.split()
        if words[0].upper() == "AUV":
            current = int(words[1])
            auvs[current] = []
            continue
        if current is None:
            raise PlanError(f"plan line {n}: a step before any `AUV <id>` header")
        auvs[current].append(_parse_step(body, n))
    if sorted(auvs) != list(range(1, len(auvs) + 1)):
        raise PlanError("the plan's AUV ids are not 1..N")
    return [auvs[k] for k in range(1, len(auvs) + 1)]


def _parse_step(body: str, line: int) -> Step:
    parts = body.split(";")
    words = parts[0].split()
    name, args = words[0].upper(), words[1:]
    if name in ("INITIAL", "END", "SATELLITE"):
        step = Step(name, line=line)
    elif name in ("GOTO", "YOYO") and len(args) == 2:
        step = Step(name, point=(_number(args[0], line), _number(args[1], line)), line=line)
    elif name == "CONNECT":
        step = Step(name, partner=_ids(args, line), line=line)
    else:
        raise PlanError(f"plan line {line}: `{parts[0].strip()}` is not an action this AUV runs")
    rationales = tuple(_parse_rationale(p.strip(), line) for p in parts[1:] if p.strip())
    return step._replace(rationales=rationales)


def _parse_rationale(text: str, line: int) -> Rationale:
    name, _, rest = text.partition("(")
    if not rest.endswith(")"):
        raise PlanError(f"plan line {line}: rationale `{text}` is missing its closing `)`")
    args = [a.strip() for a in rest[:-1].split(",") if a.strip()]
    kind = name.strip().upper()
    if kind == "AT" and len(args) == 2:
        return Rationale("AT", at=(_number(args[0], line), _number(args[1], line)))
    if kind == "NEAR" and len(args) == 4:
        v = [_number(a, line) for a in args]
        return Rationale("NEAR", at=(v[0], v[1]), tol=(v[2], v[3]))
    if kind == "CANCONNECT":
        return Rationale("CANCONNECT", partner=_ids(args, line))
    raise PlanError(f"plan line {line}: rationale `{text}` is not one this AUV checks")


def _insert_implicit_connects(steps: List[Step]) -> None:
    """A move carrying CANCONNECT(j) not followed by CONNECT j gets one (Rust
    `insert_implicit_connects`: what makes Table I's last YOYO decide stage 2)."""
    k = 0
    while k < len(steps):
        if steps[k].action in ("GOTO", "YOYO"):
            for r in steps[k].rationales:
                if r.kind == "CANCONNECT":
                    nxt = steps[k + 1] if k + 1 < len(steps) else None
                    if nxt is None or nxt.action != "CONNECT" or nxt.partner != r.partner:
                        steps.insert(k + 1, Step("CONNECT", partner=r.partner, line=steps[k].line, implicit=True))
        k += 1


def _pair_connects(auvs: List[List[Step]]):
    """Rendezvous ids as Rust's `pair_connects`: groups by lowest member,
    then the rest of the group, then the k-th CONNECT of each member."""
    def location(steps, s):
        if s >= 1 and steps[s - 1].action in ("GOTO", "YOYO"):
            return steps[s - 1].point
        return None

    lists: Dict[tuple, List[int]] = {}
    for k, steps in enumerate(auvs):
        me = k + 1
        for s, step in enumerate(steps):
            if step.action == "CONNECT":
                lists.setdefault((step.partner | {me}, me), []).append(s)
    groups = sorted({g for g, _ in lists}, key=lambda g: (min(g), sorted(g)))
    rendezvous, index = [], {}
    for g in groups:
        members = sorted(g)
        counts = [lists.get((g, m), []) for m in members]
        if len({len(c) for c in counts}) != 1:
            raise PlanError(f"the CONNECTs of AUVs {partners_text(g)} do not pair up")
        for k in range(len(counts[0])):
            rid = len(rendezvous)
            steps = [c[k] for c in counts]
            for m, s in zip(members, steps):
                index[(m, s)] = rid
            rendezvous.append(Rendezvous(rid, members, steps,
                                         [location(auvs[m - 1], s) for m, s in zip(members, steps)]))
    return rendezvous, index
