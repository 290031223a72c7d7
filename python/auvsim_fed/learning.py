"""Learned policy costs for Algorithm 1's sort, as the Rust core learns them
(`shared/core/src/learning.rs`, docs/LEARNING.md).

Per AUV process and per cell: for each context (the failing rationale,
the CANCONNECT stage, a bucket of the distance to the target) and each
built-in policy, the mean cost in simulated seconds from the policy's start
until the plan resumes. Untried policies first (configured order), then
by lower confidence bound mean − c·scale·√(ln N / n). Episodes of batch b
see the table after batches 0..b−1, their experience applied in episode
order (the clock starts no episode of batch b before b−1 has ended).
"""

import math
from typing import Dict, List, Tuple

from .policies import BUILT_IN

DISTANCE_EDGES_KM = (0.02, 0.05, 0.1, 0.2, 0.4)
# Rust's RationaleKind variant names, as the tables' JSON writes them.
_KIND_NAME = {"AT": "At", "NEAR": "Near", "CANCONNECT": "CanConnect"}

Context = Tuple[str, int, int]  # (kind, stage, bucket), ordered as Rust's derive(Ord)
_KIND_ORDER = {"AT": 0, "NEAR": 1, "CANCONNECT": 2}


def context(kind: str, stage: int, distance_km: float) -> Context:
    bucket = next((k for k, e in enumerate(DISTANCE_EDGES_KM) if distance_km < e), len(DISTANCE_EDGES_KM))
    return (kind, stage, bucket)


class CostTable:
    def __init__(self):
        self.arms: Dict[Context, List[list]] = {}  # context -> 5 [n, mean_s], by BUILT_IN index

    def learn(self, ctx: Context, policy: str, cost_s: float) -> None:
        arm = self.arms.setdefault(ctx, [[0, 0.0] for _ in BUILT_IN])[BUILT_IN.index(policy)]
        arm[0] += 1
        arm[1] += (cost_s - arm[1]) / arm[0]

    def order(self, ctx: Context, candidates: List[str], c: float) -> List[str]:
        """`candidates` (built-in names) in the order to try them in `ctx`."""
        arms = self.arms.get(ctx)
        if arms is None:
            return list(candidates)
        total = sum(arms[BUILT_IN.index(p)][0] for p in candidates)
        scale = 0.0
        for p in candidates:  # f64::max fold from 0
            scale = max(scale, arms[BUILT_IN.index(p)][1])

        def score(p):
            n, mean = arms[BUILT_IN.index(p)]
            if n == 0:
                return -math.inf
            return mean - c * scale * math.sqrt(math.log(max(total, 1)) / n)

        ranked = sorted(enumerate(candidates), key=lambda ip: (score(ip[1]), ip[0]))
        return [p for _, p in ranked]

    def to_json(self) -> list:
        """The file form (Rust `TableRow`s, contexts in order, arms with n > 0)."""
        rows = []
        for ctx in sorted(self.arms, key=lambda k: (_KIND_ORDER[k[0]], k[1], k[2])):
            arms = {p: {"n": a[0], "mean_s": a[1]} for p, a in zip(BUILT_IN, self.arms[ctx]) if a[0] > 0}
            rows.append({"context": {"kind": _KIND_NAME[ctx[0]], "stage": ctx[1], "bucket": ctx[2]}, "arms": arms})
        return rows


    @staticmethod
    def from_json(rows: list) -> "CostTable":
        """A table in the file form (`to_json`; a run's learned.json holds one per cell and AUV)."""
        kinds = {v: k for k, v in _KIND_NAME.items()}
        t = CostTable()
        for r in rows:
            c = r["context"]
            arms = t.arms.setdefault((kinds[c["kind"]], int(c["stage"]), int(c["bucket"])), [[0, 0.0] for _ in BUILT_IN])
            for name, a in r["arms"].items():
                arms[BUILT_IN.index(name)] = [int(a["n"]), float(a["mean_s"])]
        return t


def start_table(scenario: dict, auv: int) -> CostTable:
    """The table AUV `auv` starts from: `[replan] table` (a run's learned.json,
    its path made absolute by the launcher), cell `table_cell`; else empty."""
    replan = scenario.get("replan", {})
    path = replan.get("table")
    if path is None:
        return CostTable()
    import json

    with open(path, encoding="utf-8") as f:
        cells = json.load(f)["cells"]
    rows = cells[str(int(replan.get("table_cell", 0)))].get(str(auv), [])
    return CostTable.from_json(rows)


class CellLearner:
    """A cell's learner in one AUV process: the table, and the experience of
    finished episodes not yet applied."""

    def __init__(self, table: "CostTable" = None):
        self.table = table if table is not None else CostTable()
        self.pending: Dict[int, list] = {}  # episode -> [(context, policy, cost_s)]
        self.applied = 0

    def finished(self, episode: int, experience: list) -> None:
        self.pending[episode] = experience

    def table_for(self, episode: int, batch: int) -> CostTable:
        start = episode - episode % max(batch, 1)
        if self.applied < start:
            # A new table (episodes still holding the old one keep it, as Rust's Arc::make_mut).
            table = CostTable()
            table.arms = {k: [list(a) for a in v] for k, v in self.table.arms.items()}
            while self.applied < start:
                for ctx, policy, cost_s in self.pending.pop(self.applied, []):
                    table.learn(ctx, policy, cost_s)
                self.applied += 1
            self.table = table
        return self.table

    def to_json(self) -> dict:
        """What survives a restart of the process (its durable state)."""
        return {"table": self.table.to_json(), "applied": self.applied,
                "pending": {str(e): [[list(ctx), p, c] for ctx, p, c in xs] for e, xs in sorted(self.pending.items())}}

    @staticmethod
    def from_json(d: dict) -> "CellLearner":
        learner = CellLearner(CostTable.from_json(d["table"]))
        learner.applied = int(d["applied"])
        learner.pending = {int(e): [(tuple(ctx), p, float(c)) for ctx, p, c in xs] for e, xs in d["pending"].items()}
        return learner

    def final_table(self) -> CostTable:
        end = max(self.pending) + 1 if self.pending else self.applied
        return self.table_for(end, 1)
