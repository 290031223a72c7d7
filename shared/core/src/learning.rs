//! Learned policy costs for Algorithm 1's sort (issue: learn each replan
//! policy's cost). docs/LEARNING.md has the model; in short:
//!
//! - **What is learned.** Per AUV and per cell, for each *context* the AUV can
//!   observe when a policy starts (the failing rationale, the CANCONNECT stage,
//!   a bucket of its distance to the rationale's target) and each policy, the
//!   mean *cost*: simulated seconds from the policy's start until the plan
//!   resumes (the rationale holds again, or the planner's orders are done).
//! - **How it chooses.** Untried policies first (configured order), then by
//!   lower confidence bound, mean − c·scale·√(ln N / n) (UCB, for costs).
//!   UCB needs no random draws, so "seeded" exploration is exact: ties go to the
//!   configured order. After `explore_episodes` episodes, c = 0 (greedy) while
//!   the means keep learning.
//! - **When it learns.** Episodes are grouped in batches of `batch` episodes of
//!   a cell. Every episode of batch b sees the table as it was after batches
//!   0..b−1, with their experience applied in episode order. The scheduler
//!   starts no episode of batch b before batch b−1 has ended, so K episodes in
//!   flight, threads and transports cannot change what any episode sees.

use crate::plan::RationaleKind;
use crate::policy::PolicyKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Upper edges (km) of the distance-to-target buckets; the last bucket is open.
pub const DISTANCE_EDGES_KM: [f64; 5] = [0.02, 0.05, 0.1, 0.2, 0.4];

/// What the AUV observes when a policy starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Context {
    /// The failing rationale's kind.
    pub kind: RationaleKind,
    /// CANCONNECT: 1 when the GPS check failed (not within R of P), 2 when
    /// the listen at P timed out; 0 for AT and NEAR.
    pub stage: u8,
    /// Index into [`DISTANCE_EDGES_KM`] (0 ..= 5).
    pub bucket: u8,
}

impl Context {
    /// The context of a rationale `kind` failing at `stage`, `distance_km` from its target.
    pub(crate) fn new(kind: RationaleKind, stage: u8, distance_km: f64) -> Context {
        let bucket = DISTANCE_EDGES_KM.iter().position(|e| distance_km < *e).unwrap_or(DISTANCE_EDGES_KM.len());
        Context { kind, stage, bucket: bucket as u8 }
    }
}

/// One policy run's outcome: its context, and its cost in seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Experience {
    /// What the AUV observed when the policy started.
    pub context: Context,
    /// The policy run.
    pub policy: PolicyKind,
    /// Simulated seconds from the policy's start until the plan resumed.
    pub cost_s: f64,
}

/// Running mean of one policy's cost in one context.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Arm {
    /// Runs measured.
    pub n: u32,
    /// Their mean cost, s.
    pub mean_s: f64,
}

impl Arm {
    fn add(&mut self, x: f64) {
        self.n += 1;
        self.mean_s += (x - self.mean_s) / self.n as f64;
    }
}

/// One AUV's learned costs: per context, per policy ([`PolicyKind::index`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(into = "Vec<TableRow>", from = "Vec<TableRow>")]
pub struct CostTable {
    /// Per context, each policy's arm.
    pub arms: BTreeMap<Context, [Arm; 5]>,
}

/// A table's file form: one row per context (JSON keys must be strings).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TableRow {
    /// What the AUV observed.
    pub context: Context,
    /// By policy name.
    pub arms: BTreeMap<PolicyKind, Arm>,
}

impl From<CostTable> for Vec<TableRow> {
    fn from(t: CostTable) -> Self {
        t.arms
            .into_iter()
            .map(|(context, arms)| TableRow {
                context,
                arms: PolicyKind::ALL.iter().map(|p| (*p, arms[p.index()])).filter(|(_, a)| a.n > 0).collect(),
            })
            .collect()
    }
}

impl From<Vec<TableRow>> for CostTable {
    fn from(rows: Vec<TableRow>) -> Self {
        let mut t = CostTable::default();
        for r in rows {
            let e = t.arms.entry(r.context).or_default();
            for (p, a) in r.arms {
                e[p.index()] = a;
            }
        }
        t
    }
}

/// How the learner explores.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Exploration {
    /// UCB's c (0: greedy).
    pub c: f64,
    /// Episodes of a cell that explore; later ones are greedy.
    pub explore_episodes: u32,
    /// Episodes per learning batch.
    pub batch: u32,
}

impl Default for Exploration {
    fn default() -> Self {
        Exploration { c: 0.5, explore_episodes: 100, batch: 16 }
    }
}

impl CostTable {
    /// Adds one run's cost to its context's and policy's arm.
    pub(crate) fn learn(&mut self, e: &Experience) {
        self.arms.entry(e.context).or_default()[e.policy.index()].add(e.cost_s);
    }

    /// `candidates` in the order to try them in `context` (see the module doc).
    pub fn order(&self, context: Context, candidates: &[PolicyKind], c: f64) -> Vec<PolicyKind> {
        let Some(arms) = self.arms.get(&context) else { return candidates.to_vec() };
        let total: u32 = candidates.iter().map(|p| arms[p.index()].n).sum();
        let scale = candidates.iter().map(|p| arms[p.index()].mean_s).fold(0.0, f64::max);
        let score = |p: &PolicyKind| {
            let a = arms[p.index()];
            if a.n == 0 {
                f64::NEG_INFINITY
            } else {
                a.mean_s - c * scale * ((total.max(1) as f64).ln() / a.n as f64).sqrt()
            }
        };
        let mut order: Vec<(usize, PolicyKind)> = candidates.iter().copied().enumerate().collect();
        // Stable on the configured order for equal scores.
        order.sort_by(|(i, a), (j, b)| score(a).total_cmp(&score(b)).then(i.cmp(j)));
        order.into_iter().map(|(_, p)| p).collect()
    }
}

/// A cell's learner inside one AUV's host: the table, and the experience of
/// finished episodes not yet applied (it is applied at batch boundaries, in
/// episode order).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct CellLearner {
    /// The table as of the batches applied so far.
    #[serde(with = "arc_table")]
    pub table: std::sync::Arc<CostTable>,
    pending: BTreeMap<u32, Vec<Experience>>,
    /// Episodes `0..applied` are in the table.
    applied: u32,
}

impl CellLearner {
    /// A learner that starts from `table`.
    pub(crate) fn new(table: CostTable) -> Self {
        CellLearner { table: std::sync::Arc::new(table), pending: BTreeMap::new(), applied: 0 }
    }

    /// Stores a finished episode's experience.
    pub fn finished(&mut self, episode: u32, experience: Vec<Experience>) {
        self.pending.insert(episode, experience);
    }

    /// The table episode `episode` must see: everything of the batches before
    /// its own. The scheduler guarantees those episodes have all finished.
    pub fn table_for(&mut self, episode: u32, batch: u32) -> std::sync::Arc<CostTable> {
        let start = episode - episode % batch.max(1);
        if self.applied < start {
            let table = std::sync::Arc::make_mut(&mut self.table);
            while self.applied < start {
                for e in self.pending.remove(&self.applied).unwrap_or_default() {
                    table.learn(&e);
                }
                self.applied += 1;
            }
        }
        self.table.clone()
    }

    /// The table with every finished episode applied (at the end of a run).
    pub fn final_table(&mut self) -> CostTable {
        let end = self.pending.keys().next_back().map_or(self.applied, |e| e + 1);
        self.table_for(end, 1);
        (*self.table).clone()
    }
}

/// A learner's table in a restarted process's durable state.
mod arc_table {
    use super::CostTable;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::sync::Arc;

    pub(crate) fn serialize<S: Serializer>(t: &Arc<CostTable>, s: S) -> Result<S::Ok, S::Error> {
        t.as_ref().serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Arc<CostTable>, D::Error> {
        CostTable::deserialize(d).map(Arc::new)
    }
}

/// The learned tables of a run, as saved to `learned.json`: per cell, per AUV.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LearnedFile {
    /// Per cell, per AUV id: its table.
    pub cells: BTreeMap<u32, BTreeMap<u16, CostTable>>,
}

impl LearnedFile {
    /// Whether no table was learned.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Adds one AUV's tables, by cell.
    pub fn add_auv(&mut self, auv: u16, tables: BTreeMap<u32, CostTable>) {
        for (cell, t) in tables {
            self.cells.entry(cell).or_default().insert(auv, t);
        }
    }

    /// Adds another file's tables (an AUV's table there replaces this one's).
    pub fn add(&mut self, other: LearnedFile) {
        for (cell, auvs) in other.cells {
            self.cells.entry(cell).or_default().extend(auvs);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx() -> Context {
        Context::new(RationaleKind::CanConnect, 1, 0.3)
    }

    #[test]
    fn untried_policies_come_first_then_the_cheapest() {
        let mut t = CostTable::default();
        let all = [PolicyKind::Goto, PolicyKind::Satellite, PolicyKind::StarGoto];
        assert_eq!(t.order(ctx(), &all, 0.0), all);
        t.learn(&Experience { context: ctx(), policy: PolicyKind::Goto, cost_s: 900.0 });
        t.learn(&Experience { context: ctx(), policy: PolicyKind::Satellite, cost_s: 600.0 });
        assert_eq!(t.order(ctx(), &all, 0.0), [PolicyKind::StarGoto, PolicyKind::Satellite, PolicyKind::Goto]);
        t.learn(&Experience { context: ctx(), policy: PolicyKind::StarGoto, cost_s: 2000.0 });
        assert_eq!(t.order(ctx(), &all, 0.0), [PolicyKind::Satellite, PolicyKind::Goto, PolicyKind::StarGoto]);
    }

    #[test]
    fn experience_is_applied_at_batch_boundaries_in_episode_order() {
        let mut l = CellLearner::default();
        let e = |cost_s| vec![Experience { context: ctx(), policy: PolicyKind::Goto, cost_s }];
        // Episodes finish out of order; batch of 2.
        l.finished(1, e(3.0));
        l.finished(0, e(1.0));
        assert!(l.table_for(1, 2).arms.is_empty(), "episode 1 is in batch 0: it sees the empty table");
        let t = l.table_for(2, 2);
        assert_eq!(t.arms[&ctx()][PolicyKind::Goto.index()], Arm { n: 2, mean_s: 2.0 });
        l.finished(2, e(5.0));
        assert_eq!(l.final_table().arms[&ctx()][PolicyKind::Goto.index()].n, 3);
    }
}
