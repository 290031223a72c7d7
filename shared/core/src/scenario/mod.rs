//! Scenarios: the TOML a user writes, checked and resolved into what federates run.
//!
//! Every key is optional except where said; defaults are the paper's constants,
//! Table I and no current. Unknown keys and invalid values are refused with a
//! message naming the key (or plan line), never silently ignored.
//!
//! This module is the facade: [`Scenario`] (the resolved form federates run)
//! and its `resolve` / `to_file`; the parts live beside it, one concept
//! each: `file` (the TOML as written), `values` (the checks every value
//! goes through), `faults` (the fault plan), `readings`, `replan` (policies,
//! cost function, learning), `ocean` (`[current]`). Every public type is
//! re-exported here, so a path is always `scenario::X`.

use crate::current::CurrentModel;
use crate::params::{Params, MAX_COORDINATE_KM};
use crate::plan::TeamPlan;
use crate::policy::{PolicyKind, PolicySpec};
use crate::time::{checked_secs_to_us, Micros};
use glam::DVec2;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

mod faults;
mod file;
mod ocean;
mod readings;
mod replan;
#[cfg(test)]
mod tests;
mod values;

pub use faults::*;
pub use file::*;
use ocean::*;
pub use readings::*;
pub use replan::*;
use values::*;

/// The bundled default mission (Table I).
pub const TABLE1_PLAN: &str = include_str!("../../../../configs/table1.plan");

/// A scenario that was refused; the message names the key or plan line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ScenarioError(pub String);

fn bad(msg: impl Into<String>) -> ScenarioError {
    ScenarioError(msg.into())
}

/// A checked scenario, ready to run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scenario {
    /// Shown in results and cell names.
    pub name: String,
    /// The run seed every random stream derives from.
    pub seed: u64,
    /// Set only through [`Scenario::set_episodes`], which checks the fault plan.
    episodes: u32,
    /// The physical and communication constants (MODEL.md §1).
    pub params: Params,
    /// Start position of AUV i at index i-1, km.
    pub starts: Vec<DVec2>,
    /// The team plan, parsed from `plan_text`.
    #[serde(skip)]
    pub plan: TeamPlan,
    /// The plan as written (file, inline or generated): echoed by `to_file`.
    pub plan_text: String,
    /// The ocean current applied at each surfacing.
    pub current: CurrentModel,
    /// The replan policies Algorithm 1 may run, with their β.
    pub policies: Vec<PolicySpec>,
    /// How Algorithm 1 sorts the applicable policies.
    pub cost: CostFunction,
    /// The learner's settings (`cost = "learned"`).
    pub learning: Learning,
    /// `[run] trace`: write the trace and tracks at all.
    pub trace: bool,
    /// `[run] trace_episodes`: only episodes below it are traced.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace_episodes: Option<u32>,
    /// An episode not finished by this simulated time (µs) fails the run.
    pub max_sim_time_us: Micros,
    /// The vehicles the fault plan kills.
    pub losses: Vec<VehicleLoss>,
    /// The AUVs whose mission computer the fault plan restarts.
    pub restarts: Vec<VehicleRestart>,
    /// Restarts of the ocean, the planner and the gates.
    pub process_restarts: Vec<ProcessRestart>,
    /// What a lost vehicle does to the run.
    pub on_vehicle_loss: OnVehicleLoss,
    /// Pauses and slow-downs, wall time only.
    pub wall_faults: Vec<WallFault>,
    /// Outages, blackouts and drops of the two channels.
    pub channels: ChannelFaults,
    /// The `[readings]` switches.
    #[serde(skip_serializing_if = "Readings::is_default")]
    pub readings: Readings,
    /// The fault plan as written (echoed back by `to_file`).
    #[serde(skip)]
    pub fault_files: Vec<FaultFile>,
    /// `[federates]`: role name (`ocean`, `auv:2` …) → the command line of
    /// the outside program that plays it in the co-sim.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub federates: BTreeMap<String, String>,
}

/// Default start of every AUV (MODEL.md §2's reading).
pub const DEFAULT_START: DVec2 = DVec2::new(1.0, 3.0);

/// Default policy set: the paper's best local policy, then the satellite.
pub const DEFAULT_POLICIES: [PolicyKind; 2] = [PolicyKind::Goto, PolicyKind::Satellite];

impl Scenario {
    /// Reads a scenario file; a plan file is found relative to it.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = crate::input::read_text(path, crate::input::SCENARIO)
            .map_err(|e| bad(format!("cannot read scenario `{}`: {e}", path.display())))?;
        let base = path.parent().unwrap_or(Path::new("."));
        Scenario::from_toml(&text, base).map_err(|e| bad(format!("{}: {}", path.display(), e.0)))
    }

    /// The built-in default: Table I, paper constants, no current.
    pub fn default_mission() -> Scenario {
        Scenario::from_toml("", Path::new(".")).expect("the default scenario is valid")
    }

    /// Parses scenario text; `base` resolves a relative plan file.
    pub fn from_toml(text: &str, base: &Path) -> Result<Scenario, ScenarioError> {
        let de = toml::de::Deserializer::parse(text).map_err(|e| bad(toml_message(&e)))?;
        let file: ScenarioFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let msg = toml_message(e.inner());
            if path == "." || path.is_empty() {
                bad(msg)
            } else {
                bad(format!("{path}: {msg}"))
            }
        })?;
        Scenario::resolve(file, base)
    }

    fn resolve(file: ScenarioFile, base: &Path) -> Result<Scenario, ScenarioError> {
        let c = file.constants.unwrap_or_default();
        let d = Params::default();
        let params = Params {
            speed: positive("constants.speed_km_s", c.speed_km_s, d.speed)?,
            wifi_range: non_negative("constants.wifi_range_km", c.wifi_range_km, d.wifi_range)?,
            satellite_cost: sim_duration(
                "constants.satellite_cost_s",
                non_negative("constants.satellite_cost_s", c.satellite_cost_s, d.satellite_cost)?,
            )?,
            wifi_attempt_cost: sim_duration(
                "constants.wifi_attempt_cost_s",
                positive("constants.wifi_attempt_cost_s", c.wifi_attempt_cost_s, d.wifi_attempt_cost)?,
            )?,
            max_wifi_wait: sim_duration(
                "constants.max_wifi_wait_s",
                positive("constants.max_wifi_wait_s", c.max_wifi_wait_s, d.max_wifi_wait)?,
            )?,
            gps_tolerance: non_negative("constants.gps_tolerance_km", c.gps_tolerance_km, d.gps_tolerance)?,
        };

        let p = file.plan.unwrap_or_default();
        let generated = p.auvs;
        let plan_text = match (p.file, p.inline) {
            (f, i) if generated.is_some() && (f.is_some() || i.is_some()) => {
                return Err(bad("plan: give one of `file`, `inline` or `auvs`"))
            }
            _ if generated.is_some() => {
                let n = generated.unwrap_or_default();
                let max = crate::fedset::MAX_AUVS.min(crate::plan::MAX_AUV_ID as usize) as u16;
                if !(2..=max).contains(&n) {
                    return Err(bad(format!("plan.auvs: a team of 2 to {max} AUVs, got {n}")));
                }
                crate::plan::table1_for(n)
            }
            (Some(_), Some(_)) => return Err(bad("plan: give either `file` or `inline`, not both")),
            (Some(f), None) => {
                let path = base.join(&f);
                crate::input::read_text(&path, crate::input::PLAN)
                    .map_err(|e| bad(format!("plan.file: cannot read `{}`: {e}", path.display())))?
            }
            (None, Some(text)) => text,
            (None, None) => TABLE1_PLAN.to_string(),
        };
        let plan = TeamPlan::parse(&plan_text).map_err(|e| bad(format!("plan: {e}")))?;
        let n = plan.n_auvs();
        if n > crate::fedset::MAX_AUVS {
            return Err(bad(format!("plan: {n} AUVs, at most {} are supported", crate::fedset::MAX_AUVS)));
        }

        let starts = match file.team.and_then(|t| t.start) {
            None => vec![DEFAULT_START; n],
            Some(list) => {
                if list.len() != n {
                    return Err(bad(format!("team.start: {} positions for a plan of {n} AUVs", list.len())));
                }
                let mut starts = Vec::with_capacity(n);
                for (k, xy) in list.iter().enumerate() {
                    let &[x, y] = xy.as_slice() else {
                        return Err(bad(format!(
                            "team.start[{k}]: a position is two numbers [x, y] in km, got {}",
                            xy.len()
                        )));
                    };
                    if !x.is_finite() || !y.is_finite() {
                        return Err(bad(format!("team.start[{k}]: coordinates must be finite")));
                    }
                    if x.abs() > MAX_COORDINATE_KM || y.abs() > MAX_COORDINATE_KM {
                        return Err(bad(format!(
                            "team.start[{k}]: [{}, {}] is beyond ±{MAX_COORDINATE_KM} km",
                            show(x),
                            show(y)
                        )));
                    }
                    starts.push(DVec2::new(x, y));
                }
                starts
            }
        };
        check_speed(&plan, &starts, params.speed)?;

        let federates = resolve_federates(file.federates.clone().unwrap_or_default(), n)?;
        let readings = resolve_readings(file.readings.unwrap_or_default())?;
        let current = resolve_current(file.current.unwrap_or_default(), n, readings.variance_as)?;
        let (policies, cost, learning) = resolve_replan(file.replan.unwrap_or_default(), &plan, base)?;

        let run = file.run.unwrap_or_default();
        let max_sim = sim_duration("run.max_sim_time_s", positive("run.max_sim_time_s", run.max_sim_time_s, 1.0e7)?)?;
        let max_sim_time_us = checked_secs_to_us(max_sim).expect("checked by sim_duration");
        let fault_plan =
            resolve_faults(file.faults.clone().unwrap_or_default(), n, params.satellite_cost, max_sim_time_us)?;
        let mut scenario = Scenario {
            name: file.name.unwrap_or_else(|| "unnamed".into()),
            seed: file.seed.unwrap_or(1),
            episodes: 1,
            params,
            starts,
            plan,
            plan_text,
            current,
            policies,
            cost,
            learning,
            trace: run.trace.unwrap_or(true),
            trace_episodes: match run.trace_episodes {
                Some(0) => return Err(bad("run.trace_episodes: must be at least 1")),
                n => n,
            },
            losses: fault_plan.losses,
            restarts: fault_plan.restarts,
            process_restarts: fault_plan.process_restarts,
            wall_faults: fault_plan.wall,
            channels: fault_plan.channels,
            readings,
            fault_files: file.faults.clone().unwrap_or_default(),
            federates,
            on_vehicle_loss: match run.on_vehicle_loss.as_deref().unwrap_or("abort") {
                "abort" => OnVehicleLoss::Abort,
                "continue" => OnVehicleLoss::Continue,
                other => return Err(bad(format!("run.on_vehicle_loss: `{other}` (expected abort or continue)"))),
            },
            max_sim_time_us,
        };
        scenario.set_episodes(file.episodes.unwrap_or(1))?;
        Ok(scenario)
    }

    /// Episodes per run (a cell's runs).
    pub fn episodes(&self) -> u32 {
        self.episodes
    }

    /// Sets the episodes per run: the scenario's own `episodes`, and every
    /// override (`--episodes`, an experiment's runs, the benchmarks) goes
    /// through here, so a fault in an episode the run does not have is always
    /// refused, naming it.
    pub fn set_episodes(&mut self, n: u32) -> Result<(), ScenarioError> {
        if n == 0 {
            return Err(bad("episodes: must be at least 1"));
        }
        for (k, f) in self.fault_files.iter().enumerate() {
            if let Some(e) = f.episode.filter(|e| *e >= n) {
                return Err(bad(format!(
                    "faults[{k}].episode: episode {e} is beyond a run of {n} episode(s) (they count from 0), so the fault could never fire"
                )));
            }
        }
        self.episodes = n;
        Ok(())
    }

    /// The scenario as a self-contained file (inline plan): what the launcher
    /// hands to every process, and the echo in `summary.json`.
    pub fn to_file(&self) -> ScenarioFile {
        let p = &self.params;
        let current = match &self.current {
            CurrentModel::None => CurrentFile { model: Some("none".into()), ..Default::default() },
            CurrentModel::Gaussian { mean, sd } if self.readings.variance_as == VarianceAs::Variance => CurrentFile {
                // sqrt(fl(sd²)) == sd exactly (correct rounding), so this round-trips.
                model: Some("gaussian".into()),
                mean_x: Some(mean.x),
                mean_y: Some(mean.y),
                variance_x: Some(sd.x * sd.x),
                variance_y: Some(sd.y * sd.y),
                ..Default::default()
            },
            CurrentModel::Gaussian { mean, sd } => CurrentFile {
                model: Some("gaussian".into()),
                mean_x: Some(mean.x),
                mean_y: Some(mean.y),
                sd_x: Some(sd.x),
                sd_y: Some(sd.y),
                ..Default::default()
            },
            CurrentModel::Scripted(map) => CurrentFile {
                model: Some("scripted".into()),
                script: Some(
                    map.iter().map(|(&(auv, surfacing), d)| ScriptEntry { auv, surfacing, dx: d.x, dy: d.y }).collect(),
                ),
                ..Default::default()
            },
        };
        ScenarioFile {
            name: Some(self.name.clone()),
            seed: Some(self.seed),
            episodes: Some(self.episodes),
            constants: Some(ConstantsFile {
                speed_km_s: Some(p.speed),
                wifi_range_km: Some(p.wifi_range),
                satellite_cost_s: Some(p.satellite_cost),
                wifi_attempt_cost_s: Some(p.wifi_attempt_cost),
                max_wifi_wait_s: Some(p.max_wifi_wait),
                gps_tolerance_km: Some(p.gps_tolerance),
            }),
            team: Some(TeamFile { start: Some(self.starts.iter().map(|s| vec![s.x, s.y]).collect()) }),
            plan: Some(PlanFile { file: None, inline: Some(self.plan_text.clone()), auvs: None }),
            current: Some(current),
            replan: Some(ReplanFile {
                policies: Some(self.policies.iter().map(|s| s.kind.name().to_string()).collect()),
                cost: Some(self.cost.name().into()),
                ucb_c: Some(self.learning.exploration.c),
                explore_episodes: Some(self.learning.exploration.explore_episodes),
                batch: Some(self.learning.exploration.batch),
                table: self.learning.source.as_ref().map(|s| s.0.clone()),
                table_cell: self.learning.source.as_ref().map(|s| s.1),
                beta: Some(
                    self.policies
                        .iter()
                        .map(|s| (s.kind.name().to_string(), s.beta.iter().map(|k| k.name().to_string()).collect()))
                        .collect(),
                ),
            }),
            run: Some(RunFile {
                trace: Some(self.trace),
                trace_episodes: self.trace_episodes,
                max_sim_time_s: Some(crate::time::us_to_secs(self.max_sim_time_us)),
                on_vehicle_loss: Some(
                    match self.on_vehicle_loss {
                        OnVehicleLoss::Abort => "abort",
                        OnVehicleLoss::Continue => "continue",
                    }
                    .into(),
                ),
            }),
            readings: (!self.readings.is_default()).then(|| ReadingsFile {
                star_radius_km: self.readings.star_radius_km,
                variance_as: Some(
                    match self.readings.variance_as {
                        VarianceAs::Sd => "sd",
                        VarianceAs::Variance => "variance",
                    }
                    .into(),
                ),
                // Echoed only when not the default, so the files of the
                // other readings' runs stay as they were.
                eq5_hold: (self.readings.eq5_hold == Eq5Hold::Satellite).then(|| "satellite".into()),
            }),
            faults: (!self.fault_files.is_empty()).then(|| self.fault_files.clone()),
            federates: (!self.federates.is_empty()).then(|| self.federates.clone()),
        }
    }

    /// [`Scenario::to_file`] as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.to_file()).expect("a scenario always serialises")
    }

    /// R-STAR-GOTO's radius, km: `readings.star_radius_km`, else the wifi range R.
    pub fn star_radius_km(&self) -> f64 {
        self.readings.star_radius_km.unwrap_or(self.params.wifi_range)
    }

    /// The team's size (the plan's AUVs).
    pub fn n_auvs(&self) -> usize {
        self.plan.n_auvs()
    }

    /// When AUV `auv` is lost in `episode`, if the fault plan kills it.
    pub fn lost_at(&self, episode: u32, auv: u16) -> Option<Micros> {
        self.losses
            .iter()
            .filter(|l| l.auv == auv && l.episode <= episode)
            .map(|l| if l.episode < episode { 0 } else { l.at_us })
            .min()
    }

    /// The learning batch of `episode` (`learned` costs only): the episodes of
    /// a batch may run at once; each learns from all earlier batches.
    pub fn learning_batch(&self, episode: u32) -> Option<u32> {
        (self.cost == CostFunction::Learned).then(|| episode / self.learning.exploration.batch.max(1))
    }

    /// Whether a message sent to AUV `auv` at `at` reaches it: not once the
    /// fault plan has lost it, nor at the instant its process is restarted.
    pub fn reaches(&self, episode: u32, auv: u16, at: crate::time::Instant) -> bool {
        !self.is_lost(episode, auv, at.us)
            && self.restart_at(episode, auv).is_none_or(|t| at != crate::time::Instant::new(t, 0))
    }

    /// Whether `episode` is traced (`trace.jsonl`, `tracks.csv`).
    pub fn traces(&self, episode: u32) -> bool {
        self.trace && self.trace_episodes.is_none_or(|n| episode < n)
    }

    /// How many episodes of a run are traced.
    pub fn traced_episodes(&self) -> u32 {
        if self.trace {
            self.trace_episodes.map_or(self.episodes, |n| n.min(self.episodes))
        } else {
            0
        }
    }

    /// When AUV `auv`'s process is restarted in `episode`, if the fault plan says so.
    pub fn restart_at(&self, episode: u32, auv: u16) -> Option<Micros> {
        self.restarts.iter().find(|r| r.auv == auv && r.episode == episode).map(|r| r.at_us)
    }

    /// When `role`'s process is restarted in `episode` (any role).
    pub fn restart_of(&self, episode: u32, role: crate::ids::Role) -> Option<Micros> {
        match role {
            crate::ids::Role::Auv(a) => self.restart_at(episode, a),
            _ => self.process_restarts.iter().find(|r| r.role == role && r.episode == episode).map(|r| r.at_us),
        }
    }

    /// Whether a message sent to the ocean, the planner or a gate at `at`
    /// reaches it: not at the instant its process crashes.
    pub fn reaches_process(&self, episode: u32, role: crate::ids::Role, at: crate::time::Instant) -> bool {
        self.restart_of(episode, role).is_none_or(|t| at != crate::time::Instant::new(t, 0))
    }

    /// Whether the fault plan kills or restarts a process (such a run keeps one
    /// episode in flight: a dying process takes every episode it hosts with it).
    pub fn has_process_deaths(&self) -> bool {
        !self.losses.is_empty() || !self.restarts.is_empty() || !self.process_restarts.is_empty()
    }

    /// Whether AUV `auv` is lost at time `t` of `episode`.
    pub fn is_lost(&self, episode: u32, auv: u16, t: Micros) -> bool {
        self.lost_at(episode, auv).is_some_and(|at| at <= t)
    }
}
