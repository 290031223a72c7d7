//! The learning experiment's numbers (docs/LEARNING.md): per cell, every
//! policy measured after the warm-up on the same episodes (common random
//! numbers), the learned selector also fully online, regret against the
//! cell's best fixed policy, and learning curves.

use super::summary::SummaryRow;
use super::COST_POLICIES;
use crate::campaign::CellLabel;
use crate::results::EpisodeRecord;
use serde::Serialize;
use std::collections::BTreeMap;

/// The row name of the learned selector measured over every episode.
pub const ONLINE: &str = "learned-online";

/// One cell's episodes with its label.
pub struct CellEpisodes<'a> {
    /// The cell's place in the grid.
    pub label: &'a CellLabel,
    /// Its episodes.
    pub episodes: &'a [EpisodeRecord],
}

/// A point of the grid: (experiment, param, value).
type Point = (String, String, u64);

fn point(l: &CellLabel) -> Point {
    (l.experiment.clone(), l.param.clone(), l.value.unwrap_or(0.0).to_bits())
}

/// Whether a row's policy is a fixed policy (not a cost function's row).
pub fn is_fixed(policy: &str) -> bool {
    !COST_POLICIES.contains(&policy) && policy != ONLINE
}

/// Rows of `summary.csv`: each cell over episodes `warmup..`, and the
/// learned cells once more over all episodes (`learned-online`).
pub fn rows(cells: &[CellEpisodes], warmup: u32) -> Vec<SummaryRow> {
    let mut out = Vec::new();
    for c in cells {
        let after: Vec<EpisodeRecord> = c.episodes.iter().filter(|e| e.episode >= warmup).cloned().collect();
        out.push(SummaryRow::of(c.label, &after));
        if c.label.policy == "learned" {
            let label = CellLabel { policy: ONLINE.into(), ..c.label.clone() };
            out.push(SummaryRow::of(&label, c.episodes));
        }
    }
    out
}

/// One line of `regret.csv`.
#[derive(Clone, Debug, Serialize)]
pub struct Regret {
    /// The experiment's id.
    pub experiment: String,
    /// The parameter varied.
    pub param: String,
    /// Its value at this point.
    pub value: f64,
    /// The fixed policy with the lowest mean after the warm-up.
    pub best_fixed: String,
    /// Its mean team completion time, s.
    pub best_fixed_mean_s: f64,
    /// Per non-fixed row (learned, learned-online, predicted): % above the best fixed.
    pub regret_pct: BTreeMap<String, f64>,
}

/// Regret of every non-fixed row against the best fixed policy of its point
/// (the lowest mean after the warm-up). `learned-online` is compared with
/// that policy over all episodes, the episodes it was measured on.
pub fn regret(rows: &[SummaryRow], cells: &[CellEpisodes]) -> Vec<Regret> {
    let all_episodes_mean = |p: &Point, policy: &str| {
        cells.iter().find(|c| &point(c.label) == p && c.label.policy == policy).map(|c| {
            c.episodes.iter().map(EpisodeRecord::team_completion_s).sum::<f64>() / c.episodes.len().max(1) as f64
        })
    };
    let mut by_point: BTreeMap<Point, Vec<&SummaryRow>> = BTreeMap::new();
    for r in rows {
        by_point.entry(point(&r.label)).or_default().push(r);
    }
    let mut out = Vec::new();
    for (p, rs) in &by_point {
        let Some(best) = rs.iter().filter(|r| is_fixed(&r.label.policy)).min_by(|a, b| a.mean_s.total_cmp(&b.mean_s))
        else {
            continue;
        };
        let regret_pct = rs
            .iter()
            .filter(|r| !is_fixed(&r.label.policy))
            .map(|r| {
                let base = match r.label.policy.as_str() {
                    ONLINE => all_episodes_mean(p, &best.label.policy).unwrap_or(best.mean_s),
                    _ => best.mean_s,
                };
                (r.label.policy.clone(), 100.0 * (r.mean_s / base - 1.0))
            })
            .collect();
        out.push(Regret {
            experiment: best.label.experiment.clone(),
            param: best.label.param.clone(),
            value: best.label.value.unwrap_or(0.0),
            best_fixed: best.label.policy.clone(),
            best_fixed_mean_s: best.mean_s,
            regret_pct,
        });
    }
    out
}

/// `regret.csv` as bytes: one line per point, a column per non-fixed row.
pub fn regret_csv(regrets: &[Regret]) -> Vec<u8> {
    let names: Vec<String> = {
        let mut n: Vec<String> = regrets.iter().flat_map(|r| r.regret_pct.keys().cloned()).collect();
        n.sort();
        n.dedup();
        n
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["experiment".to_string(), "param".into(), "value".into(), "best_fixed".into()];
    header.push("best_fixed_mean_s".into());
    header.extend(names.iter().map(|n| format!("{n}_regret_pct")));
    w.write_record(&header).expect("in memory");
    for r in regrets {
        let mut f = vec![r.experiment.clone(), r.param.clone(), format!("{}", r.value), r.best_fixed.clone()];
        f.push(format!("{:.3}", r.best_fixed_mean_s));
        f.extend(names.iter().map(|n| r.regret_pct.get(n).map(|v| format!("{v:.3}")).unwrap_or_default()));
        w.write_record(&f).expect("in memory");
    }
    w.into_inner().expect("in memory")
}

/// Over all cells together: each policy's mean of the cells' means (every
/// cell weighs the same), for the target "lower than every fixed policy".
pub fn overall(rows: &[SummaryRow]) -> BTreeMap<String, f64> {
    let mut sums: BTreeMap<String, (f64, u32)> = BTreeMap::new();
    for r in rows {
        let e = sums.entry(r.label.policy.clone()).or_default();
        e.0 += r.mean_s;
        e.1 += 1;
    }
    sums.into_iter().map(|(k, (s, n))| (k, s / n as f64)).collect()
}

/// Learning curves, one per grid: for episode k (a moving window of
/// `window` episodes), the learned completion time over the best fixed
/// policy's on the same episode (same ocean draws), averaged over the grid's
/// points. 1.0 means as good as the best fixed policy of each cell.
pub fn curves(cells: &[CellEpisodes], regrets: &[Regret], window: usize) -> BTreeMap<String, Vec<(f64, f64)>> {
    let best: BTreeMap<Point, &str> = regrets
        .iter()
        .map(|r| ((r.experiment.clone(), r.param.clone(), r.value.to_bits()), r.best_fixed.as_str()))
        .collect();
    let find = |p: &Point, policy: &str| {
        cells.iter().find(|c| &point(c.label) == p && c.label.policy == policy).map(|c| c.episodes)
    };
    let mut sums: BTreeMap<String, Vec<(f64, u32)>> = BTreeMap::new();
    for c in cells.iter().filter(|c| c.label.policy == "learned") {
        let p = point(c.label);
        let Some(fixed) = best.get(&p).and_then(|b| find(&p, b)) else { continue };
        let ratios: Vec<f64> = c
            .episodes
            .iter()
            .zip(fixed)
            .map(|(l, f)| l.team_completion_s() / f.team_completion_s().max(1e-9))
            .collect();
        let acc = sums.entry(c.label.experiment.clone()).or_default();
        if acc.len() < ratios.len() {
            acc.resize(ratios.len(), (0.0, 0));
        }
        for (k, r) in ratios.iter().enumerate() {
            acc[k].0 += r;
            acc[k].1 += 1;
        }
    }
    sums.into_iter()
        .map(|(exp, acc)| {
            let per: Vec<f64> = acc.iter().map(|(s, n)| s / (*n).max(1) as f64).collect();
            let w = window.max(1);
            let pts = (0..per.len().saturating_sub(w - 1))
                .map(|k| ((k + w) as f64, per[k..k + w].iter().sum::<f64>() / w as f64))
                .collect();
            (exp, pts)
        })
        .collect()
}
