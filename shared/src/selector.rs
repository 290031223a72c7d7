//! Algorithm 1's selection and sort: which policies apply to a failing
//! rationale (lines 1–6) and in which order they run (line 7).

use crate::plan::RationaleKind;
use crate::policy::PolicyKind;
use crate::scenario::{CostFunction, Scenario};

/// The policies whose β contains `kind`, sorted by the scenario's cost function.
pub fn applicable_sorted(scenario: &Scenario, kind: RationaleKind) -> Vec<PolicyKind> {
    let applicable = scenario.policies.iter().filter(|s| s.beta.contains(&kind)).map(|s| s.kind);
    match scenario.cost {
        // The configured order is the cost order.
        CostFunction::Fixed => applicable.collect(),
    }
}
