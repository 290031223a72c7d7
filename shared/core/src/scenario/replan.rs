//! `[replan]`: which policies Algorithm 1 may run, their applicability β,
//! the cost function that sorts them, and the learning of costs.

use super::file::ReplanFile;
use super::values::non_negative;
use super::{bad, ScenarioError, DEFAULT_POLICIES};
use crate::plan::{RationaleKind, TeamPlan};
use crate::policy::{PolicyKind, PolicySpec};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Algorithm 1's cost function.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum CostFunction {
    /// The configured order.
    Fixed,
    /// Analytic estimates from what the AUV knows (`predict.rs`).
    Predicted,
    /// Learned from the AUV's own outcomes (`learning.rs`).
    Learned,
}

impl CostFunction {
    /// Its word in `replan.cost`.
    pub fn name(self) -> &'static str {
        match self {
            CostFunction::Fixed => "fixed",
            CostFunction::Predicted => "predicted",
            CostFunction::Learned => "learned",
        }
    }
}

/// The learner's settings and starting tables (`learned` only).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Learning {
    /// UCB's constant, the exploring episodes and the batch size.
    pub exploration: crate::learning::Exploration,
    /// Per AUV: the table its first episode starts from (empty: from zero).
    pub start: BTreeMap<u16, crate::learning::CostTable>,
    /// Where `start` came from (absolute path, cell), echoed by `to_file`.
    pub source: Option<(String, u32)>,
}

pub(super) fn resolve_replan(
    r: ReplanFile,
    plan: &TeamPlan,
    base: &Path,
) -> Result<(Vec<PolicySpec>, CostFunction, Learning), ScenarioError> {
    let cost = match r.cost.as_deref().unwrap_or("fixed") {
        "fixed" => CostFunction::Fixed,
        "predicted" => CostFunction::Predicted,
        "learned" => CostFunction::Learned,
        other => {
            return Err(bad(format!(
                "replan.cost: unknown cost function `{other}` (expected fixed, predicted or learned)"
            )))
        }
    };
    let learning = resolve_learning(&r, cost, base)?;
    let kinds: Vec<PolicyKind> = match r.policies {
        // Predicted and learned costs choose among every policy.
        None if cost != CostFunction::Fixed => PolicyKind::ALL.to_vec(),
        None => DEFAULT_POLICIES.to_vec(),
        Some(names) => {
            let mut kinds = Vec::new();
            for n in &names {
                let k = PolicyKind::parse(n).ok_or_else(|| {
                    bad(format!(
                        "replan.policies: unknown policy `{n}` (expected one of {})",
                        PolicyKind::ALL.map(|p| p.name()).join(", ")
                    ))
                })?;
                if kinds.contains(&k) {
                    return Err(bad(format!("replan.policies: `{n}` is listed twice")));
                }
                kinds.push(k);
            }
            kinds
        }
    };
    if kinds.is_empty() {
        return Err(bad("replan.policies: needs at least one policy"));
    }
    let mut specs: Vec<PolicySpec> = kinds.iter().map(|k| PolicySpec { kind: *k, beta: k.default_beta() }).collect();
    for (name, beta) in r.beta.unwrap_or_default() {
        let kind = PolicyKind::parse(&name).ok_or_else(|| bad(format!("replan.beta: unknown policy `{name}`")))?;
        let spec = specs
            .iter_mut()
            .find(|s| s.kind == kind)
            .ok_or_else(|| bad(format!("replan.beta.{name}: policy is not in replan.policies")))?;
        let mut kinds = Vec::new();
        for b in &beta {
            let k = RationaleKind::parse(b).ok_or_else(|| {
                bad(format!("replan.beta.{name}: unknown rationale `{b}` (expected AT, NEAR or CANCONNECT)"))
            })?;
            if !kinds.contains(&k) {
                kinds.push(k);
            }
        }
        spec.beta = kinds;
    }
    // Algorithm 1 ends only through a satellite policy (paper, III): every kind of
    // rationale the plan carries must be restorable by one.
    let mut used: Vec<RationaleKind> =
        plan.auvs.iter().flatten().flat_map(|s| s.rationales.iter().map(|r| r.kind())).collect();
    if plan.auvs.iter().flatten().any(|s| matches!(s.action, crate::plan::Action::Connect(_))) {
        used.push(RationaleKind::CanConnect);
    }
    used.sort();
    used.dedup();
    for k in used {
        if !specs.iter().any(|s| s.kind.calls_satellite() && s.beta.contains(&k)) {
            return Err(bad(format!(
                "replan.policies: no satellite policy (R-SATELLITE or R-GOTO-SATELLITE) restores {}, so a failure could never end",
                k.name()
            )));
        }
    }
    Ok((specs, cost, learning))
}

pub(super) fn resolve_learning(r: &ReplanFile, cost: CostFunction, base: &Path) -> Result<Learning, ScenarioError> {
    if cost != CostFunction::Learned && r.table.is_some() {
        return Err(bad(format!("replan.table: only used with cost = \"learned\" (cost is `{}`)", cost.name())));
    }
    let d = crate::learning::Exploration::default();
    let c = non_negative("replan.ucb_c", r.ucb_c, d.c)?;
    let batch = r.batch.unwrap_or(d.batch);
    if batch == 0 {
        return Err(bad("replan.batch: must be at least 1"));
    }
    let exploration =
        crate::learning::Exploration { c, explore_episodes: r.explore_episodes.unwrap_or(d.explore_episodes), batch };
    let mut learning = Learning { exploration, ..Default::default() };
    if let Some(path) = &r.table {
        let full = base.join(path);
        let full =
            full.canonicalize().map_err(|e| bad(format!("replan.table: cannot read `{}`: {e}", full.display())))?;
        let text = crate::input::read_text(&full, crate::input::LEARNED)
            .map_err(|e| bad(format!("replan.table: cannot read `{}`: {e}", full.display())))?;
        let file: crate::learning::LearnedFile = serde_json::from_str(&text)
            .map_err(|e| bad(format!("replan.table: `{}` is not a learned.json: {e}", full.display())))?;
        let cell = r.table_cell.unwrap_or(0);
        learning.start = file
            .cells
            .get(&cell)
            .cloned()
            .ok_or_else(|| bad(format!("replan.table_cell: `{}` has no cell {cell}", full.display())))?;
        learning.source = Some((full.to_string_lossy().into_owned(), cell));
    }
    Ok(learning)
}
