//! Algorithm 1's selection and sort: which policies apply to a failing
//! rationale (lines 1–6) and in which order they run (line 7), for each cost
//! function: the configured order, predicted costs, or learned costs.

use crate::learning::{Context, CostTable};
use crate::plan::RationaleKind;
use crate::policy::{PolicyInput, PolicyKind};
use crate::scenario::{CostFunction, Scenario};

/// The policies whose β contains `kind`, in the configured order.
pub fn applicable(scenario: &Scenario, kind: RationaleKind) -> Vec<PolicyKind> {
    scenario.policies.iter().filter(|s| s.beta.contains(&kind)).map(|s| s.kind).collect()
}

/// What the cost functions look at when a policy is to be chosen.
pub struct Situation<'a> {
    /// What the AUV observes (the learned table's key).
    pub context: Context,
    /// The policy's α: target, partners, position.
    pub input: PolicyInput,
    /// The learned table (`learned` only).
    pub table: Option<&'a CostTable>,
    /// The episode within its cell (exploration lasts `explore_episodes`).
    pub episode: u32,
}

/// `candidates` sorted by the scenario's cost function, cheapest first (ties
/// keep the configured order).
pub fn sorted(scenario: &Scenario, candidates: &[PolicyKind], at: &Situation) -> Vec<PolicyKind> {
    match scenario.cost {
        // The configured order is the cost order.
        CostFunction::Fixed => candidates.to_vec(),
        CostFunction::Predicted => {
            let cost = |p: &PolicyKind| crate::predict::predicted_cost_s(*p, &at.input, &scenario.params);
            let mut v: Vec<(usize, PolicyKind)> = candidates.iter().copied().enumerate().collect();
            v.sort_by(|(i, a), (j, b)| cost(a).total_cmp(&cost(b)).then(i.cmp(j)));
            v.into_iter().map(|(_, p)| p).collect()
        }
        CostFunction::Learned => {
            let e = &scenario.learning.exploration;
            let c = if at.episode < e.explore_episodes { e.c } else { 0.0 };
            match at.table {
                Some(t) => t.order(at.context, candidates, c),
                None => candidates.to_vec(),
            }
        }
    }
}
