//! The paper's experiments (MODEL.md §9) as grids of cells.
//!
//! An experiment file names a base scenario, the parameters it varies (each
//! setting one or more scenario keys), and the policies; every combination is
//! a cell, run `runs` times. Policy P's cell runs Algorithm 1 with `[P, fallback]`
//! ("the satellite replan policy was still available", V-B).
//!
//! Random streams are keyed by the episode's index within its cell, not by the
//! cell, so every cell of an experiment sees the same ocean draws (common
//! random numbers): differences between policies at one x are differences of
//! policy, not of luck, and sharding or resuming cannot change a number.

pub mod learning;
pub mod summary;

use crate::campaign::{Campaign, Cell, CellLabel};
use crate::policy::PolicyKind;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A parameter an experiment varies.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Vary {
    /// Short name in summary.csv (`S`, `sd`, `R`, `W`).
    pub param: String,
    /// Axis label, with unit.
    pub label: String,
    /// Unit for legends (e.g. `s`, `km`).
    #[serde(default)]
    pub unit: String,
    /// Scenario keys set to the value (dotted, e.g. `current.sd_x`).
    pub keys: Vec<String>,
    /// The first value.
    pub from: f64,
    /// The last value (inclusive, if the steps reach it).
    pub to: f64,
    /// The step between values (positive).
    pub step: f64,
}

/// An experiment file (`configs/experiments/*.toml`).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    /// The paper's section, e.g. `V-B`.
    pub id: String,
    /// The paper's figure, e.g. `Fig. 4`.
    pub figure: String,
    /// The figure's title.
    pub title: String,
    /// Runs per cell (the paper's).
    pub runs: u32,
    /// The seed of every cell, unless [`Experiment::campaign`] is given another.
    pub seed: u64,
    /// The policy columns: policy names, or a cost function (`predicted`, `learned`).
    pub policies: Vec<String>,
    /// Policy run after each one when it fails (empty: none).
    #[serde(default)]
    pub fallback: Option<String>,
    /// Scenario keys shared by every cell (the scenario file format).
    #[serde(default)]
    pub base: toml::Table,
    /// One or two varied parameters: the first is the x axis; a second gives
    /// one line per value (V-D), otherwise there is one line per policy.
    #[serde(default)]
    pub vary: Vec<Vary>,
    /// Instead of `base` and `vary`: other experiment files whose grids are
    /// run, each with this file's policies, runs and seed (the learning
    /// experiment runs the grids of V-B, V-C and V-E).
    #[serde(default)]
    pub grids: Vec<String>,
    /// Episodes per cell before the reported means start (the learner's
    /// warm-up; every policy is measured on the same episodes).
    #[serde(default)]
    pub warmup: u32,
}

/// A policy column of an experiment: a fixed policy (with the fallback), or
/// a cost function choosing among all five.
pub const COST_POLICIES: [&str; 2] = ["predicted", "learned"];

fn is_cost_policy(p: &str) -> bool {
    COST_POLICIES.iter().any(|c| c.eq_ignore_ascii_case(p))
}

/// A loaded experiment.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// The file as read.
    pub file: ExperimentFile,
    /// Where the file is (plan files are found relative to it).
    pub dir: PathBuf,
    /// File name without extension, e.g. `fig4-satellite-cost`.
    pub name: String,
}

/// An experiment file that was refused, or a cell of it that is not a valid
/// scenario; the message names the file and the key.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The file could not be read (missing, unreadable, or over its size cap).
    #[error("cannot read experiment `{}`: {error}", path.display())]
    Read {
        /// The experiment file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The file is not TOML.
    #[error("{}: {}", path.display(), error.message())]
    Toml {
        /// The experiment file.
        path: PathBuf,
        /// The parser's error.
        error: toml::de::Error,
    },
    /// A key is unknown or its value has the wrong type.
    #[error("{}: {}: {}", path.display(), error.path(), error.inner().message())]
    Key {
        /// The experiment file.
        path: PathBuf,
        /// The error, with the dotted path of the key.
        error: Box<serde_path_to_error::Error<toml::de::Error>>,
    },
    /// The file parsed but its content was refused.
    #[error("{}: {error}", path.display())]
    In {
        /// The experiment file.
        path: PathBuf,
        /// What was refused in it.
        error: Box<ExperimentError>,
    },
    /// `configs/experiments/` (or the folder given) could not be listed.
    #[error("cannot read {}: {error}", dir.display())]
    ReadDir {
        /// The folder.
        dir: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A file of `grids` gave a base or axes of its own as well.
    #[error("grids: the grids come from the files named; give no base or vary here")]
    GridsWithBase,
    /// No `vary`, or more than two.
    #[error("vary: give one or two parameters")]
    VaryCount,
    /// Every run would be a warm-up run.
    #[error("warmup: {warmup} must be below runs ({runs})")]
    Warmup {
        /// `warmup`.
        warmup: u32,
        /// `runs`.
        runs: u32,
    },
    /// An axis that is empty, reversed or has no positive finite step.
    #[error("vary[{index}] ({param}): needs from <= to and a positive step")]
    VaryRange {
        /// Its position in `vary`, 0-based.
        index: usize,
        /// Its `param`.
        param: String,
    },
    /// An axis that sets no scenario key.
    #[error("vary[{index}] ({param}): keys must name at least one scenario key")]
    VaryNoKeys {
        /// Its position in `vary`, 0-based.
        index: usize,
        /// Its `param`.
        param: String,
    },
    /// `runs = 0`.
    #[error("runs: must be at least 1")]
    NoRuns,
    /// An empty `policies`.
    #[error("policies: needs at least one policy")]
    NoPolicies,
    /// A policy (or the fallback) that is neither a replan policy nor a
    /// cost function.
    #[error("policies: unknown policy `{0}` (or one of predicted, learned)")]
    UnknownPolicy(String),
    /// A dotted `vary` key runs through a base value that is not a table.
    #[error("vary key `{key}`: `{part}` is not a table")]
    NotATable {
        /// The dotted key.
        key: String,
        /// The part of it that is not a table.
        part: String,
    },
    /// The base's `replan` is not a table.
    #[error("base.replan must be a table")]
    ReplanNotTable,
    /// A cell's scenario could not be written as TOML.
    #[error("{0}")]
    Write(toml::ser::Error),
    /// A cell is not a valid scenario.
    #[error("cell {index}: {error}")]
    Cell {
        /// The cell's index in the campaign.
        index: usize,
        /// Why the scenario was refused.
        error: crate::scenario::ScenarioError,
    },
}

/// The values `from, from + step, …` up to `to` (inclusive), without float drift.
pub fn grid(from: f64, to: f64, step: f64) -> Vec<f64> {
    let n = ((to - from) / step + 1e-9).floor() as i64;
    (0..=n).map(|k| ((from + k as f64 * step) * 1e9).round() / 1e9).collect()
}

impl Experiment {
    /// Reads and checks an experiment file; the file name is its name.
    pub fn load(path: &Path) -> Result<Experiment, ExperimentError> {
        let at = || path.to_path_buf();
        let text = crate::input::read_text(path, crate::input::EXPERIMENT)
            .map_err(|error| ExperimentError::Read { path: at(), error })?;
        let de = toml::de::Deserializer::parse(&text).map_err(|error| ExperimentError::Toml { path: at(), error })?;
        let file: ExperimentFile = serde_path_to_error::deserialize(de)
            .map_err(|error| ExperimentError::Key { path: at(), error: Box::new(error) })?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let exp = Experiment { file, dir: path.parent().unwrap_or(Path::new(".")).to_path_buf(), name };
        exp.validate().map_err(|e| ExperimentError::In { path: at(), error: Box::new(e) })?;
        Ok(exp)
    }

    fn validate(&self) -> Result<(), ExperimentError> {
        let f = &self.file;
        if !f.grids.is_empty() {
            if !f.vary.is_empty() || !f.base.is_empty() {
                return Err(ExperimentError::GridsWithBase);
            }
        } else if f.vary.is_empty() || f.vary.len() > 2 {
            return Err(ExperimentError::VaryCount);
        }
        if f.warmup > 0 && f.warmup >= f.runs {
            return Err(ExperimentError::Warmup { warmup: f.warmup, runs: f.runs });
        }
        for (k, v) in f.vary.iter().enumerate() {
            if !(v.step > 0.0 && v.step.is_finite() && v.from.is_finite() && v.to >= v.from) {
                return Err(ExperimentError::VaryRange { index: k, param: v.param.clone() });
            }
            if v.keys.is_empty() {
                return Err(ExperimentError::VaryNoKeys { index: k, param: v.param.clone() });
            }
        }
        if f.runs == 0 {
            return Err(ExperimentError::NoRuns);
        }
        if f.policies.is_empty() {
            return Err(ExperimentError::NoPolicies);
        }
        for p in f.policies.iter().chain(f.fallback.iter()) {
            if PolicyKind::parse(p).is_none() && !is_cost_policy(p) {
                return Err(ExperimentError::UnknownPolicy(p.clone()));
            }
        }
        // Every cell must be a valid scenario with the file's runs (a fault
        // may name any of its episodes): building the campaign checks it.
        self.campaign(None, None).map(|_| ())
    }

    /// The other files the results depend on, as the experiment names them
    /// (relative to [`Experiment::dir`] unless absolute), sorted: the grid
    /// files and every base's plan file and learned-cost table. `--resume`
    /// and `merge` fingerprint their content, so an edited plan cannot mix
    /// into a run begun with the old one.
    pub fn input_files(&self) -> Result<Vec<String>, ExperimentError> {
        let mut files = std::collections::BTreeSet::new();
        let mut bases = vec![self.file.base.clone()];
        for g in &self.file.grids {
            files.insert(g.clone());
            bases.push(Experiment::load(&self.dir.join(g))?.file.base);
        }
        for base in &bases {
            let named = |table: &str, key: &str| base.get(table).and_then(|t| t.get(key)).and_then(|v| v.as_str());
            files.extend(named("plan", "file").map(str::to_string));
            files.extend(named("replan", "table").map(str::to_string));
        }
        Ok(files.into_iter().collect())
    }

    /// The cells in order: first parameter outermost, policies innermost.
    /// `runs` overrides the runs per cell; `seed` the seed.
    pub fn campaign(&self, runs: Option<u32>, seed: Option<u64>) -> Result<Campaign, ExperimentError> {
        let f = &self.file;
        if f.grids.is_empty() {
            return self.grid_campaign(&self.file, runs, seed, Campaign::default());
        }
        let mut campaign = Campaign::default();
        for g in &f.grids {
            let sub = Experiment::load(&self.dir.join(g))?;
            // The grid's base and axes, with this file's policies, runs and seed.
            let mut file = sub.file.clone();
            file.policies = f.policies.clone();
            file.fallback = f.fallback.clone();
            file.runs = f.runs;
            file.seed = f.seed;
            campaign = self.grid_campaign(&file, runs, seed, campaign)?;
        }
        Ok(campaign)
    }

    /// The cells of one grid, appended to `campaign`.
    fn grid_campaign(
        &self,
        f: &ExperimentFile,
        runs: Option<u32>,
        seed: Option<u64>,
        campaign: Campaign,
    ) -> Result<Campaign, ExperimentError> {
        let mut cells = campaign.cells;
        let first = grid(f.vary[0].from, f.vary[0].to, f.vary[0].step);
        let second: Vec<Option<f64>> = match f.vary.get(1) {
            Some(v) => grid(v.from, v.to, v.step).into_iter().map(Some).collect(),
            None => vec![None],
        };
        for &x in &first {
            for &y in &second {
                for policy in &f.policies {
                    let mut table = f.base.clone();
                    set(&mut table, &f.vary[0].keys, x)?;
                    if let (Some(v), Some(y)) = (f.vary.get(1), y) {
                        set(&mut table, &v.keys, y)?;
                    }
                    let replan = table.entry("replan").or_insert_with(|| toml::Value::Table(Default::default()));
                    let toml::Value::Table(replan) = replan else { return Err(ExperimentError::ReplanNotTable) };
                    if is_cost_policy(policy) {
                        // Every policy is applicable; the cost function sorts them.
                        replan.insert("cost".into(), toml::Value::String(policy.to_ascii_lowercase()));
                    } else {
                        let mut list = vec![policy.clone()];
                        if let Some(fb) = &f.fallback {
                            if !fb.eq_ignore_ascii_case(policy) {
                                list.push(fb.clone());
                            }
                        }
                        replan.insert(
                            "policies".into(),
                            toml::Value::Array(list.into_iter().map(toml::Value::String).collect()),
                        );
                    }
                    table.insert("seed".into(), toml::Value::Integer(seed.unwrap_or(f.seed) as i64));
                    table.insert("episodes".into(), toml::Value::Integer(runs.unwrap_or(f.runs) as i64));
                    let label = CellLabel {
                        experiment: f.id.clone(),
                        param: f.vary[0].param.clone(),
                        value: Some(x),
                        param2: f.vary.get(1).map(|v| v.param.clone()).unwrap_or_default(),
                        value2: y,
                        policy: PolicyKind::parse(policy)
                            .map(|p| p.name().to_string())
                            .unwrap_or_else(|| policy.to_ascii_lowercase()),
                    };
                    let mut name = format!("{} {}={x}", f.id, label.param);
                    if let Some(y) = y {
                        name.push_str(&format!(" {}={y}", label.param2));
                    }
                    name.push_str(&format!(" {}", label.policy));
                    table.insert("name".into(), toml::Value::String(name));
                    let text = toml::to_string(&table).map_err(ExperimentError::Write)?;
                    let scenario = Scenario::from_toml(&text, &self.dir)
                        .map_err(|error| ExperimentError::Cell { index: cells.len(), error })?;
                    cells.push(Cell { index: cells.len() as u32, label, scenario: Arc::new(scenario) });
                }
            }
        }
        Ok(Campaign { cells })
    }
}

/// Sets dotted scenario keys (`constants.max_wifi_wait_s`) to a number.
fn set(table: &mut toml::Table, keys: &[String], value: f64) -> Result<(), ExperimentError> {
    for key in keys {
        let parts: Vec<&str> = key.split('.').collect();
        let mut t = &mut *table;
        for p in &parts[..parts.len() - 1] {
            let next = t.entry(p.to_string()).or_insert_with(|| toml::Value::Table(Default::default()));
            t = match next {
                toml::Value::Table(t) => t,
                _ => return Err(ExperimentError::NotATable { key: key.clone(), part: p.to_string() }),
            };
        }
        t.insert(parts[parts.len() - 1].to_string(), toml::Value::Float(value));
    }
    Ok(())
}

/// The experiment files of `configs/experiments/`, sorted by name.
pub fn all_in(dir: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|error| ExperimentError::ReadDir { dir: dir.to_path_buf(), error })?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.extension().is_some_and(|x| x == "toml")
                && p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("fig"))
        })
        .collect();
    files.sort();
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_hit_their_end_points_exactly() {
        assert_eq!(grid(0.0, 1800.0, 150.0).len(), 13);
        let sd = grid(0.0, 0.5, 0.02);
        assert_eq!(sd.len(), 26);
        assert_eq!(sd[3], 0.06);
        assert_eq!(sd[25], 0.5);
        assert_eq!(grid(30.0, 300.0, 30.0).len(), 10);
        assert_eq!(grid(0.0, 0.3, 0.02).len(), 16);
    }
}
