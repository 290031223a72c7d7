//! Scenarios: the TOML a user writes, checked and resolved into what federates run.
//!
//! Every key is optional except where said; defaults are the paper's constants,
//! Table I and no current. Unknown keys and invalid values are refused with a
//! message naming the key (or plan line), never silently ignored.

use crate::current::CurrentModel;
use crate::params::{Params, MAX_COORDINATE_KM, MAX_DISPLACEMENT_KM};
use crate::plan::{RationaleKind, TeamPlan};
use crate::policy::{PolicyKind, PolicySpec};
use crate::time::{checked_secs_to_us, Micros, MAX_SIM_SECS};
use glam::DVec2;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The bundled default mission (Table I).
pub const TABLE1_PLAN: &str = include_str!("../../../configs/table1.plan");

/// A scenario that was refused; the message names the key or plan line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ScenarioError(pub String);

fn bad(msg: impl Into<String>) -> ScenarioError {
    ScenarioError(msg.into())
}

/// The file format, key for key.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: Option<String>,
    pub seed: Option<u64>,
    pub episodes: Option<u32>,
    pub constants: Option<ConstantsFile>,
    pub team: Option<TeamFile>,
    pub plan: Option<PlanFile>,
    pub current: Option<CurrentFile>,
    pub replan: Option<ReplanFile>,
    pub run: Option<RunFile>,
    /// Readings of the paper as switches (docs/DECISIONS.md 59–61); absent:
    /// MODEL.md's readings.
    pub readings: Option<ReadingsFile>,
    /// The fault plan (FAULTS.md).
    pub faults: Option<Vec<FaultFile>>,
    /// Outside programs that play a role instead of the built-in federate
    /// (`ocean = "python3 examples/python/ocean.py"`; docs/PROTOCOL.md).
    pub federates: Option<BTreeMap<String, String>>,
}

/// One fault of the fault plan, as written.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FaultFile {
    /// The process it hits (`auv:2`, `ocean`, `planner`, `wifi`, `satellite`,
    /// `clock`), or for channel faults the channel (`wifi`, `satellite`).
    pub target: String,
    /// `kill`, `restart`, `pause`, `slow` (processes); `outage`, `blackout`, `drop` (channels).
    pub kind: String,
    /// Simulated time it fires at (or a window starts): seconds, or a string like `"12000s"`.
    pub at: Option<toml::Value>,
    /// End of an outage or blackout window (simulated time).
    pub until: Option<toml::Value>,
    /// The episode a process fault fires in (default 0); channel faults apply
    /// to every episode unless one is given.
    pub episode: Option<u32>,
    /// `pause`: wall seconds the process stays stopped.
    pub duration_s: Option<f64>,
    /// `slow`: wall milliseconds added to each of its steps.
    pub delay_ms: Option<f64>,
    /// `outage`: `fail` (a call inside the window fails after S) or `wait`
    /// (it starts when the window ends).
    pub mode: Option<String>,
    /// `drop`: probability that a link (wifi) or a session (satellite) is lost.
    pub probability: Option<f64>,
}

/// The process a wall-clock fault hits: a federate, or the clock (no federate).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum FaultTarget {
    Clock,
    Federate(crate::ids::Role),
}

impl std::fmt::Display for FaultTarget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FaultTarget::Clock => write!(f, "clock"),
            FaultTarget::Federate(r) => r.fmt(f),
        }
    }
}

/// A fault that costs wall time only (it cannot change a result).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WallFault {
    pub target: FaultTarget,
    pub episode: u32,
    pub at_us: Micros,
    pub kind: WallFaultKind,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum WallFaultKind {
    /// SIGSTOP for this many wall seconds, then SIGCONT.
    Pause { seconds: f64 },
    /// This many wall milliseconds added to each step from then on.
    Slow { millis: f64 },
}

/// A window of simulated time `[from, until)`, in one episode or in all.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Window {
    pub episode: Option<u32>,
    pub from_us: Micros,
    pub until_us: Micros,
}

impl Window {
    pub fn contains(&self, episode: u32, t: Micros) -> bool {
        self.episode.is_none_or(|e| e == episode) && self.from_us <= t && t < self.until_us
    }
}

/// How a satellite call inside an outage behaves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum OutageMode {
    /// The session runs its S and then fails; the AUV tries again.
    Fail,
    /// The session starts when the outage ends.
    Wait,
}

/// Faults of the channels: deterministic functions of simulated time and seed.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ChannelFaults {
    pub sat_outages: Vec<(Window, OutageMode)>,
    pub wifi_blackouts: Vec<Window>,
    pub sat_drop: f64,
    pub wifi_drop: f64,
}

impl ChannelFaults {
    /// The outage covering time `t`, if any.
    pub fn sat_outage(&self, episode: u32, t: Micros) -> Option<(Window, OutageMode)> {
        self.sat_outages.iter().copied().find(|(w, _)| w.contains(episode, t))
    }

    pub fn wifi_blackout(&self, episode: u32, t: Micros) -> Option<Window> {
        self.wifi_blackouts.iter().copied().find(|w| w.contains(episode, t))
    }
}

/// The `[readings]` table: where the paper can be read two ways, which way.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ReadingsFile {
    /// Radius of R-STAR-GOTO's circle, km; absent: the wifi range R (MODEL.md §6).
    pub star_radius_km: Option<f64>,
    /// How a spread written as `current.sd_x`/`sd_y` is read: `sd` (MODEL.md §4)
    /// or `variance` (km², sd = its square root).
    pub variance_as: Option<String>,
    /// How the planner holds the AUV that waits at P in eq. 5's case:
    /// `connect` (MODEL.md §7) or `satellite` (a second call).
    pub eq5_hold: Option<String>,
}

/// How the planner holds an AUV that has reported from P while a partner has
/// not (MODEL.md §7 case 2; docs/DECISIONS.md 61).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub enum Eq5Hold {
    /// A wifi CONNECT of W (MODEL.md §7).
    #[default]
    Connect,
    /// A second satellite call, answered once every partner has reported.
    Satellite,
}

/// How the paper's "variance" numbers are read (docs/DECISIONS.md 60).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub enum VarianceAs {
    /// As the standard deviation, km (MODEL.md §4).
    #[default]
    Sd,
    /// As the variance, km²: sd = sqrt(value).
    Variance,
}

/// The resolved `[readings]` (default: MODEL.md's readings).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Readings {
    /// R-STAR-GOTO's radius, km; `None`: the wifi range R.
    pub star_radius_km: Option<f64>,
    pub variance_as: VarianceAs,
    pub eq5_hold: Eq5Hold,
}

impl Readings {
    pub fn is_default(&self) -> bool {
        *self == Readings::default()
    }
}

fn resolve_readings(r: ReadingsFile) -> Result<Readings, ScenarioError> {
    let star_radius_km = match r.star_radius_km {
        None => None,
        Some(v) => {
            let key = "readings.star_radius_km";
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(format!("{key}: must be a positive number of km, got {}", show(v))));
            }
            Some(displacement(key, v)?)
        }
    };
    let variance_as = match r.variance_as.as_deref() {
        None | Some("sd") => VarianceAs::Sd,
        Some("variance") => VarianceAs::Variance,
        Some(other) => {
            return Err(bad(format!("readings.variance_as: `{other}` (expected sd or variance)")));
        }
    };
    let eq5_hold = match r.eq5_hold.as_deref() {
        None | Some("connect") => Eq5Hold::Connect,
        Some("satellite") => Eq5Hold::Satellite,
        Some(other) => {
            return Err(bad(format!("readings.eq5_hold: `{other}` (expected connect or satellite)")));
        }
    };
    Ok(Readings { star_radius_km, variance_as, eq5_hold })
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantsFile {
    pub speed_km_s: Option<f64>,
    pub wifi_range_km: Option<f64>,
    pub satellite_cost_s: Option<f64>,
    pub wifi_attempt_cost_s: Option<f64>,
    pub max_wifi_wait_s: Option<f64>,
    pub gps_tolerance_km: Option<f64>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TeamFile {
    /// Start position of AUV i at index i-1, `[x, y]` in km (exactly two
    /// numbers each: checked in `resolve`, which names the entry).
    pub start: Option<Vec<Vec<f64>>>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFile {
    /// Path of a plan file, relative to the scenario file.
    pub file: Option<String>,
    /// The plan text itself.
    pub inline: Option<String>,
    /// Generate Table I's path flown by this many AUVs, every rendezvous
    /// joining the whole team (`plan::table1_for`; 2 is Table I).
    pub auvs: Option<u16>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentFile {
    /// `none`, `gaussian` or `scripted`.
    pub model: Option<String>,
    pub mean_x: Option<f64>,
    pub mean_y: Option<f64>,
    pub sd_x: Option<f64>,
    pub sd_y: Option<f64>,
    pub variance_x: Option<f64>,
    pub variance_y: Option<f64>,
    pub script: Option<Vec<ScriptEntry>>,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptEntry {
    pub auv: u16,
    /// 1-based count of the AUV's surfacings.
    pub surfacing: u32,
    pub dx: f64,
    pub dy: f64,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ReplanFile {
    /// Policies available to every AUV, by the paper's names.
    pub policies: Option<Vec<String>>,
    /// Algorithm 1's sort: `fixed` (the order of `policies`), `predicted`
    /// (analytic estimates) or `learned` (docs/LEARNING.md).
    pub cost: Option<String>,
    /// `learned`: UCB's exploration constant c (default 0.5).
    pub ucb_c: Option<f64>,
    /// `learned`: episodes that explore; later ones are greedy (default 100).
    pub explore_episodes: Option<u32>,
    /// `learned`: episodes per learning batch (default 16).
    pub batch: Option<u32>,
    /// `learned`: start from the tables of a saved `learned.json`.
    pub table: Option<String>,
    /// `learned`: which cell of that file (default 0).
    pub table_cell: Option<u32>,
    /// Overrides of a policy's β: policy name -> rationale kinds.
    pub beta: Option<BTreeMap<String, Vec<String>>>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RunFile {
    /// Write `trace.jsonl` and `tracks.csv` (default true).
    pub trace: Option<bool>,
    /// With the trace on, trace only the first N episodes of the run (or of
    /// each experiment cell); default: every episode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trace_episodes: Option<u32>,
    /// An episode that has not finished by this simulated time is an error.
    pub max_sim_time_s: Option<f64>,
    /// What a lost vehicle does to the run: `abort` (default) or `continue`.
    pub on_vehicle_loss: Option<String>,
}

/// A vehicle killed by the fault plan: lost in `episode` from `at_us`, and from
/// the start of every later episode (its process is gone).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VehicleLoss {
    pub auv: u16,
    pub episode: u32,
    pub at_us: Micros,
}

/// An AUV whose mission computer the fault plan restarts: its process is
/// SIGKILLed at `at_us` of `episode` and a fresh one rejoins (FAULTS.md).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VehicleRestart {
    pub auv: u16,
    pub episode: u32,
    pub at_us: Micros,
}

/// A process other than an AUV (the ocean, the planner, a gate) that the
/// fault plan restarts: it crashes at `at_us` of `episode`, and a fresh
/// process recovers its durable log and rejoins (docs/FAULTS.md).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ProcessRestart {
    pub role: crate::ids::Role,
    pub episode: u32,
    pub at_us: Micros,
}

/// What a lost vehicle does to the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum OnVehicleLoss {
    /// The run ends with an error naming the vehicle.
    Abort,
    /// The vehicle is declared lost; the survivors finish the plan.
    Continue,
}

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
    pub exploration: crate::learning::Exploration,
    /// Per AUV: the table its first episode starts from (empty: from zero).
    pub start: BTreeMap<u16, crate::learning::CostTable>,
    /// Where `start` came from (absolute path, cell), echoed by `to_file`.
    pub source: Option<(String, u32)>,
}

/// A checked scenario, ready to run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scenario {
    pub name: String,
    pub seed: u64,
    /// Set only through [`Scenario::set_episodes`], which checks the fault plan.
    episodes: u32,
    pub params: Params,
    pub starts: Vec<DVec2>,
    #[serde(skip)]
    pub plan: TeamPlan,
    pub plan_text: String,
    pub current: CurrentModel,
    pub policies: Vec<PolicySpec>,
    pub cost: CostFunction,
    pub learning: Learning,
    pub trace: bool,
    /// `[run] trace_episodes`: only episodes below it are traced.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace_episodes: Option<u32>,
    pub max_sim_time_us: Micros,
    pub losses: Vec<VehicleLoss>,
    pub restarts: Vec<VehicleRestart>,
    /// Restarts of the ocean, the planner and the gates.
    pub process_restarts: Vec<ProcessRestart>,
    pub on_vehicle_loss: OnVehicleLoss,
    pub wall_faults: Vec<WallFault>,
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

    pub fn to_toml(&self) -> String {
        toml::to_string(&self.to_file()).expect("a scenario always serialises")
    }

    /// R-STAR-GOTO's radius, km: `readings.star_radius_km`, else the wifi range R.
    pub fn star_radius_km(&self) -> f64 {
        self.readings.star_radius_km.unwrap_or(self.params.wifi_range)
    }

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

/// toml's message, on one line, keeping its "line N, column M" and key.
fn toml_message(e: &toml::de::Error) -> String {
    let msg = e.message().trim().to_string();
    match e.span() {
        Some(_) => {
            let full = e.to_string();
            let loc = full.lines().next().unwrap_or("").trim_start_matches("TOML parse error at ").to_string();
            format!("{loc}: {msg}")
        }
        None => msg,
    }
}

fn finite(key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(format!("{key}: must be a finite number, got {v}")))
    }
}

fn positive(key: &str, v: Option<f64>, default: f64) -> Result<f64, ScenarioError> {
    let v = finite(key, v.unwrap_or(default))?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(bad(format!("{key}: must be positive, got {v}")))
    }
}

fn non_negative(key: &str, v: Option<f64>, default: f64) -> Result<f64, ScenarioError> {
    let v = finite(key, v.unwrap_or(default))?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(bad(format!("{key}: must not be negative, got {v}")))
    }
}

/// A number for a message: as Rust prints it, or in scientific notation when
/// it is very large or small (`1e300`, not 301 digits).
fn show(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e16).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// A simulated duration or instant in seconds, refused unless the co-sim can
/// represent it (`time::checked_secs_to_us`).
fn sim_duration(key: &str, seconds: f64) -> Result<f64, ScenarioError> {
    match checked_secs_to_us(seconds) {
        Some(_) => Ok(seconds),
        None => Err(bad(format!(
            "{key}: {} s is beyond the simulated time range (at most {MAX_SIM_SECS} s, about 285 years)",
            show(seconds)
        ))),
    }
}

/// Refuses a speed at which the plan's longest leg (straight lines from the
/// start through the plan's GOTO and YOYO points) takes longer than simulated
/// time can represent.
fn check_speed(plan: &TeamPlan, starts: &[DVec2], speed: f64) -> Result<(), ScenarioError> {
    let mut longest: Option<(f64, u16, usize)> = None;
    for (k, steps) in plan.auvs.iter().enumerate() {
        let mut at = starts[k];
        for step in steps {
            if let crate::plan::Action::Goto(p) | crate::plan::Action::Yoyo(p) = step.action {
                let d = at.distance(p);
                if longest.is_none_or(|(l, _, _)| d > l) {
                    longest = Some((d, k as u16 + 1, step.line));
                }
                at = p;
            }
        }
    }
    match longest {
        Some((d, auv, line)) if checked_secs_to_us(d / speed).is_none() => Err(bad(format!(
            "constants.speed_km_s: at {} km/s the plan's longest leg ({} km, AUV {auv}, plan line {line}) takes {} s, \
             beyond the simulated time range (at most {MAX_SIM_SECS} s)",
            show(speed),
            show(d),
            show(d / speed)
        ))),
        _ => Ok(()),
    }
}

/// A current displacement (km), bounded by [`MAX_DISPLACEMENT_KM`].
fn displacement(key: &str, v: f64) -> Result<f64, ScenarioError> {
    let v = finite(key, v)?;
    if v.abs() <= MAX_DISPLACEMENT_KM {
        Ok(v)
    } else {
        Err(bad(format!("{key}: {} km is beyond the ±{MAX_DISPLACEMENT_KM} km a surfacing may be displaced", show(v))))
    }
}

/// The longest a `pause` fault may stop a process, wall seconds (a day).
pub const MAX_PAUSE_S: f64 = 86_400.0;
/// The most wall time a `slow` fault may add to each step, ms (a minute).
pub const MAX_DELAY_MS: f64 = 60_000.0;

/// The optional fields each fault kind uses (the table of docs/FAULTS.md);
/// any other field given is refused. `target` and `kind` are always required.
pub const FAULT_FIELDS: [(&str, &[&str]); 7] = [
    ("kill", &["at", "episode"]),
    ("restart", &["at", "episode"]),
    ("pause", &["at", "episode", "duration_s"]),
    ("slow", &["at", "episode", "delay_ms"]),
    ("outage", &["at", "until", "episode", "mode"]),
    ("blackout", &["at", "until", "episode"]),
    ("drop", &["probability"]),
];

impl FaultFile {
    /// The optional fields given, by their names in the file.
    fn given(&self) -> impl Iterator<Item = &'static str> {
        [
            ("at", self.at.is_some()),
            ("until", self.until.is_some()),
            ("episode", self.episode.is_some()),
            ("duration_s", self.duration_s.is_some()),
            ("delay_ms", self.delay_ms.is_some()),
            ("mode", self.mode.is_some()),
            ("probability", self.probability.is_some()),
        ]
        .into_iter()
        .filter(|(_, given)| *given)
        .map(|(name, _)| name)
    }
}

/// The resolved fault plan.
struct FaultPlan {
    losses: Vec<VehicleLoss>,
    restarts: Vec<VehicleRestart>,
    process_restarts: Vec<ProcessRestart>,
    wall: Vec<WallFault>,
    channels: ChannelFaults,
}

/// A simulated time given as seconds or as a string like `"12000s"`.
fn sim_time(key: &str, v: Option<&toml::Value>) -> Result<Micros, ScenarioError> {
    let seconds = sim_seconds(key, v)?;
    Ok(checked_secs_to_us(sim_duration(key, seconds)?).expect("checked by sim_duration"))
}

/// A fault's `at`: a simulated time no later than `run.max_sim_time_s`.
fn fault_at(key: &str, v: Option<&toml::Value>, max_sim_us: Micros) -> Result<Micros, ScenarioError> {
    let at_us = sim_time(key, v)?;
    if at_us > max_sim_us {
        return Err(bad(format!(
            "{key}: {} s is after run.max_sim_time_s = {} s, so the fault could never fire",
            show(sim_seconds(key, v)?),
            show(crate::time::us_to_secs(max_sim_us))
        )));
    }
    Ok(at_us)
}

/// The seconds of a simulated time as written, not negative.
fn sim_seconds(key: &str, v: Option<&toml::Value>) -> Result<f64, ScenarioError> {
    let seconds = match v {
        None => return Err(bad(format!("{key}: required"))),
        Some(toml::Value::Float(v)) => *v,
        Some(toml::Value::Integer(v)) => *v as f64,
        Some(toml::Value::String(s)) => s
            .trim()
            .strip_suffix('s')
            .unwrap_or(s)
            .trim()
            .parse::<f64>()
            .map_err(|_| bad(format!("{key}: `{s}` is not a simulated time (e.g. \"12000s\" or 12000)")))?,
        Some(other) => return Err(bad(format!("{key}: `{other}` is not a simulated time"))),
    };
    non_negative(key, Some(seconds), 0.0)
}

fn resolve_faults(
    faults: Vec<FaultFile>,
    n: usize,
    satellite_cost: f64,
    max_sim_us: Micros,
) -> Result<FaultPlan, ScenarioError> {
    use crate::ids::Role;
    let mut plan = FaultPlan {
        losses: Vec::new(),
        restarts: Vec::new(),
        process_restarts: Vec::new(),
        wall: Vec::new(),
        channels: ChannelFaults::default(),
    };
    // The channels that have a drop fault, and which fault it is.
    let (mut drops, mut drop_keys) = (Vec::new(), Vec::new());
    for (k, f) in faults.into_iter().enumerate() {
        let key = format!("faults[{k}]");
        let target = if f.target == "clock" {
            FaultTarget::Clock
        } else {
            FaultTarget::Federate(f.target.parse().map_err(|e| bad(format!("{key}.target: {e} (or clock)")))?)
        };
        if let FaultTarget::Federate(Role::Auv(a)) = target {
            if a as usize > n {
                return Err(bad(format!("{key}.target: no AUV {a} in a team of {n}")));
            }
        }
        let Some((_, fields)) = FAULT_FIELDS.iter().find(|(kind, _)| *kind == f.kind) else {
            return Err(bad(format!(
                "{key}.kind: unknown fault `{}` (expected kill, restart, pause, slow, outage, blackout or drop)",
                f.kind
            )));
        };
        if let Some(field) = f.given().find(|g| !fields.contains(g)) {
            return Err(bad(format!("{key}.{field}: not used by kind `{}` (it uses {})", f.kind, fields.join(", "))));
        }
        let episode = f.episode.unwrap_or(0);
        let at = || fault_at(&format!("{key}.at"), f.at.as_ref(), max_sim_us);
        match f.kind.as_str() {
            "kill" => {
                let FaultTarget::Federate(Role::Auv(auv)) = target else {
                    return Err(bad(format!(
                        "{key}.target: only an AUV can be killed and survived; killing `{}` would just end the run",
                        f.target
                    )));
                };
                plan.losses.push(VehicleLoss { auv, episode, at_us: at()? });
            }
            "restart" if !matches!(target, FaultTarget::Federate(Role::Auv(_))) => {
                let FaultTarget::Federate(role) = target else {
                    return Err(bad(format!(
                        "{key}.target: the clock cannot be restarted; it is the one process whose death ends the run"
                    )));
                };
                if plan.process_restarts.iter().any(|r| r.role == role && r.episode == episode) {
                    return Err(bad(format!("{key}: {role} is already restarted in episode {episode}")));
                }
                let at_us = at()?;
                if at_us == 0 {
                    return Err(bad(format!("{key}.at: a restart must come after 0 s (the process has just started)")));
                }
                plan.process_restarts.push(ProcessRestart { role, episode, at_us });
            }
            "restart" => {
                let FaultTarget::Federate(Role::Auv(auv)) = target else { unreachable!("matched above") };
                if plan.restarts.iter().any(|r| r.auv == auv && r.episode == episode) {
                    return Err(bad(format!("{key}: auv:{auv} is already restarted in episode {episode}")));
                }
                let at_us = at()?;
                if at_us == 0 {
                    return Err(bad(format!("{key}.at: a restart must come after 0 s (the process has just started)")));
                }
                plan.restarts.push(VehicleRestart { auv, episode, at_us });
            }
            "pause" | "slow" => {
                let at_us = at()?;
                // Wall time, bounded so that a `Duration` can always hold it.
                let required = |field: &str, v: Option<f64>, max: f64, unit: &str| -> Result<f64, ScenarioError> {
                    let v = v.ok_or_else(|| bad(format!("{key}.{field}: required for `{}`", f.kind)))?;
                    let v = positive(&format!("{key}.{field}"), Some(v), 0.0)?;
                    if v > max {
                        let v = show(v);
                        return Err(bad(format!("{key}.{field}: {v} {unit} is more than the {max} {unit} allowed")));
                    }
                    Ok(v)
                };
                let kind = if f.kind == "pause" {
                    WallFaultKind::Pause { seconds: required("duration_s", f.duration_s, MAX_PAUSE_S, "s")? }
                } else {
                    WallFaultKind::Slow { millis: required("delay_ms", f.delay_ms, MAX_DELAY_MS, "ms")? }
                };
                plan.wall.push(WallFault { target, episode, at_us, kind });
            }
            "outage" | "blackout" => {
                let from_us = at()?;
                let until_us = sim_time(&format!("{key}.until"), f.until.as_ref())?;
                if until_us <= from_us {
                    return Err(bad(format!("{key}.until: must be after `at`")));
                }
                let window = Window { episode: f.episode, from_us, until_us };
                match (f.kind.as_str(), target) {
                    ("outage", FaultTarget::Federate(Role::Satellite)) => {
                        let mode = match f.mode.as_deref().unwrap_or("wait") {
                            "wait" => OutageMode::Wait,
                            "fail" if satellite_cost > 0.0 => OutageMode::Fail,
                            "fail" => return Err(bad(format!("{key}.mode: `fail` needs a satellite cost S > 0"))),
                            other => return Err(bad(format!("{key}.mode: `{other}` (expected fail or wait)"))),
                        };
                        plan.channels.sat_outages.push((window, mode));
                    }
                    ("blackout", FaultTarget::Federate(Role::Wifi)) => plan.channels.wifi_blackouts.push(window),
                    _ => {
                        return Err(bad(format!(
                            "{key}: `{}` is for the {} channel (target = \"{}\")",
                            f.kind,
                            if f.kind == "outage" { "satellite" } else { "wifi" },
                            if f.kind == "outage" { "satellite" } else { "wifi" }
                        )))
                    }
                }
            }
            "drop" => {
                let p = f.probability.ok_or_else(|| bad(format!("{key}.probability: required for `drop`")))?;
                let p = non_negative(&format!("{key}.probability"), Some(p), 0.0)?;
                if p >= 1.0 {
                    return Err(bad(format!("{key}.probability: must be below 1, or nothing ever gets through")));
                }
                if let Some(j) = drops.iter().position(|t| *t == target) {
                    return Err(bad(format!(
                        "{key}: the {} channel already has a drop fault (faults[{}])",
                        f.target, drop_keys[j]
                    )));
                }
                drops.push(target);
                drop_keys.push(k);
                match target {
                    FaultTarget::Federate(Role::Wifi) => plan.channels.wifi_drop = p,
                    FaultTarget::Federate(Role::Satellite) if satellite_cost > 0.0 => plan.channels.sat_drop = p,
                    FaultTarget::Federate(Role::Satellite) => {
                        return Err(bad(format!("{key}: dropping sessions needs a satellite cost S > 0")))
                    }
                    _ => return Err(bad(format!("{key}.target: `drop` is for the wifi or satellite channel"))),
                }
            }
            _ => unreachable!("every kind of FAULT_FIELDS is handled"),
        }
    }
    Ok(plan)
}

/// `[federates]`: every key a role of this team, every command non-empty.
pub fn resolve_federates(
    map: BTreeMap<String, String>,
    n_auvs: usize,
) -> Result<BTreeMap<String, String>, ScenarioError> {
    let mut out = BTreeMap::new();
    for (key, command) in map {
        let role: crate::ids::Role = key.parse().map_err(|e| bad(format!("federates.{key}: {e}")))?;
        if let crate::ids::Role::Auv(i) = role {
            if i as usize > n_auvs {
                return Err(bad(format!("federates.{key}: the team has only {n_auvs} AUVs")));
            }
        }
        if command.trim().is_empty() {
            return Err(bad(format!("federates.{key}: the command is empty")));
        }
        out.insert(role.to_string(), command);
    }
    Ok(out)
}

fn resolve_current(c: CurrentFile, n: usize, variance_as: VarianceAs) -> Result<CurrentModel, ScenarioError> {
    let model = c.model.clone().unwrap_or_else(|| {
        if c.script.is_some() {
            "scripted".into()
        } else if [c.mean_x, c.mean_y, c.sd_x, c.sd_y, c.variance_x, c.variance_y].iter().any(Option::is_some) {
            "gaussian".into()
        } else {
            "none".into()
        }
    });
    let gaussian_keys = [c.mean_x, c.mean_y, c.sd_x, c.sd_y, c.variance_x, c.variance_y];
    match model.as_str() {
        "none" => {
            if gaussian_keys.iter().any(Option::is_some) || c.script.is_some() {
                return Err(bad("current: model `none` takes no other keys"));
            }
            Ok(CurrentModel::None)
        }
        "gaussian" => {
            if c.script.is_some() {
                return Err(bad("current.script: only for model = \"scripted\""));
            }
            let spread = |axis: &str, sd: Option<f64>, var: Option<f64>| -> Result<f64, ScenarioError> {
                match (sd, var) {
                    (Some(_), Some(_)) => {
                        Err(bad(format!("current: give sd_{axis} (km) or variance_{axis} (km²), never both")))
                    }
                    (Some(s), None) if variance_as == VarianceAs::Sd => {
                        let key = format!("current.sd_{axis}");
                        displacement(&key, non_negative(&key, Some(s), 0.0)?)
                    }
                    // readings.variance_as = "variance": the number written as
                    // sd is the paper's "variance", km² (docs/DECISIONS.md 60).
                    (Some(v), None) | (None, Some(v)) => {
                        let key = if sd.is_some() {
                            format!("current.sd_{axis} (read as a variance)")
                        } else {
                            format!("current.variance_{axis}")
                        };
                        let v = non_negative(&key, Some(v), 0.0)?;
                        let max = MAX_DISPLACEMENT_KM * MAX_DISPLACEMENT_KM;
                        if v > max {
                            return Err(bad(format!(
                                "{key}: {} km² is beyond the {max} km² (a spread of {MAX_DISPLACEMENT_KM} km) allowed",
                                show(v)
                            )));
                        }
                        Ok(v.sqrt())
                    }
                    (None, None) => Ok(0.0),
                }
            };
            Ok(CurrentModel::Gaussian {
                mean: DVec2::new(
                    displacement("current.mean_x", c.mean_x.unwrap_or(0.0))?,
                    displacement("current.mean_y", c.mean_y.unwrap_or(0.0))?,
                ),
                sd: DVec2::new(spread("x", c.sd_x, c.variance_x)?, spread("y", c.sd_y, c.variance_y)?),
            })
        }
        "scripted" => {
            if gaussian_keys.iter().any(Option::is_some) {
                return Err(bad("current: model `scripted` takes only `script` entries"));
            }
            let mut map = BTreeMap::new();
            for (k, e) in c.script.unwrap_or_default().into_iter().enumerate() {
                let key = format!("current.script[{k}]");
                if e.auv == 0 || e.auv as usize > n {
                    return Err(bad(format!("{key}.auv: no AUV {} in a team of {n}", e.auv)));
                }
                if e.surfacing == 0 {
                    return Err(bad(format!("{key}.surfacing: counts from 1")));
                }
                let d =
                    DVec2::new(displacement(&format!("{key}.dx"), e.dx)?, displacement(&format!("{key}.dy"), e.dy)?);
                if map.insert((e.auv, e.surfacing), d).is_some() {
                    return Err(bad(format!("{key}: AUV {} surfacing {} is listed twice", e.auv, e.surfacing)));
                }
            }
            Ok(CurrentModel::Scripted(map))
        }
        other => Err(bad(format!("current.model: unknown model `{other}` (expected none, gaussian or scripted)"))),
    }
}

fn resolve_replan(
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

fn resolve_learning(r: &ReplanFile, cost: CostFunction, base: &Path) -> Result<Learning, ScenarioError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml(text, Path::new("."))
    }

    #[test]
    fn empty_scenario_is_table1_with_paper_constants() {
        let s = parse("").unwrap();
        assert_eq!(s.params, Params::default());
        assert_eq!(s.starts, vec![DEFAULT_START; 2]);
        assert_eq!(s.current, CurrentModel::None);
        assert_eq!(s.policies.len(), 2);
    }

    #[test]
    fn round_trips_through_its_file_form() {
        let s = parse(
            "seed = 9\n[current]\nmean_x = 1.0\nsd_x = 0.02\n[replan]\npolicies = [\"R-STAR-GOTO\", \"R-SATELLITE\"]\n",
        )
        .unwrap();
        let again = parse(&s.to_toml()).unwrap();
        assert_eq!(s, again);
    }

    #[test]
    fn refusals_name_their_key() {
        let cases = [
            ("bogus = 1", "bogus"),
            ("[constants]\nspeed_km_s = -1.0", "constants.speed_km_s"),
            ("[constants]\nwifi_range_km = nan", "constants.wifi_range_km"),
            ("[constants]\nspeed = 1.0", "speed"),
            ("[current]\nsd_x = 0.1\nvariance_x = 0.01", "never both"),
            ("[replan]\npolicies = [\"R-FLY\"]", "R-FLY"),
            ("[replan]\npolicies = [\"R-GOTO\"]", "no satellite policy"),
            ("[current]\nmodel = \"storm\"", "current.model"),
            ("[plan]\ninline = \"AUV 1\\nINITIAL\\nCONNECT 2\\nEND\\nAUV 2\\nINITIAL\\nEND\"", "plan"),
            ("[constants]\nspeed_km_s = \"fast\"", "speed_km_s"),
            ("episodes = 0", "episodes"),
        ];
        for (text, needle) in cases {
            let e = parse(text).unwrap_err();
            assert!(e.0.contains(needle), "`{text}` gave `{e}`, expected it to mention `{needle}`");
        }
    }

    #[test]
    fn variance_is_read_as_km_squared() {
        let s = parse("[current]\nvariance_x = 0.25").unwrap();
        assert_eq!(s.current, CurrentModel::Gaussian { mean: DVec2::ZERO, sd: DVec2::new(0.5, 0.0) });
    }

    fn refused(text: &str) -> String {
        match parse(text) {
            Ok(_) => panic!("`{text}` was accepted"),
            Err(e) => e.0,
        }
    }

    #[test]
    fn a_start_is_exactly_two_numbers() {
        let e = refused("[team]\nstart = [[1.0, 3.0], [1.0, 3.0, 5.0]]");
        assert!(e.starts_with("team.start[1]: a position is two numbers [x, y] in km, got 3"), "{e}");
        assert!(refused("[team]\nstart = [[1.0], [1.0, 3.0]]").starts_with("team.start[0]:"));
        let s = parse("[team]\nstart = [[1, 3], [2.5, -4.0]]").unwrap();
        assert_eq!(s.starts, vec![DVec2::new(1.0, 3.0), DVec2::new(2.5, -4.0)]);
        assert_eq!(parse(&s.to_toml()).unwrap(), s);
    }

    /// A valid fault of each kind, with only the fields it needs.
    const FAULT_OF: [(&str, &str); 7] = [
        ("kill", "target = \"auv:2\"\nkind = \"kill\"\nat = 10"),
        ("restart", "target = \"auv:2\"\nkind = \"restart\"\nat = 10"),
        ("pause", "target = \"wifi\"\nkind = \"pause\"\nat = 10\nduration_s = 0.1"),
        ("slow", "target = \"clock\"\nkind = \"slow\"\nat = 10\ndelay_ms = 1"),
        ("outage", "target = \"satellite\"\nkind = \"outage\"\nat = 10\nuntil = 20"),
        ("blackout", "target = \"wifi\"\nkind = \"blackout\"\nat = 10\nuntil = 20"),
        ("drop", "target = \"wifi\"\nkind = \"drop\"\nprobability = 0.1"),
    ];

    /// Each optional field with a value valid for the kinds that use it.
    const FIELD_VALUES: [(&str, &str); 7] = [
        ("at", "at = 5"),
        ("until", "until = 30"),
        ("episode", "episode = 0"),
        ("duration_s", "duration_s = 0.2"),
        ("delay_ms", "delay_ms = 2"),
        ("mode", "mode = \"fail\""),
        ("probability", "probability = 0.2"),
    ];

    #[test]
    fn a_fault_field_its_kind_does_not_use_is_refused() {
        let fault = |body: &str| format!("episodes = 2\n[[faults]]\n{body}\n");
        for (kind, body) in FAULT_OF {
            let uses = FAULT_FIELDS.iter().find(|(k, _)| *k == kind).unwrap().1;
            parse(&fault(body)).unwrap_or_else(|e| panic!("{kind}: {e}"));
            for (field, value) in FIELD_VALUES {
                // The kind's own field, given again or for the first time, is fine.
                let without: String =
                    body.lines().filter(|l| !l.starts_with(&format!("{field} "))).collect::<Vec<_>>().join("\n");
                let text = fault(&format!("{without}\n{value}"));
                if uses.contains(&field) {
                    parse(&text).unwrap_or_else(|e| panic!("{kind} with {field}: {e}"));
                } else {
                    let e = refused(&text);
                    let want = format!("faults[0].{field}: not used by kind `{kind}`");
                    assert!(e.starts_with(&want), "{kind} with {field}: `{e}`, expected `{want}`");
                }
            }
        }
        // The table and `given` cover every kind and every optional field of FaultFile.
        let all = FaultFile {
            target: "wifi".into(),
            kind: "drop".into(),
            at: Some(toml::Value::Integer(1)),
            until: Some(toml::Value::Integer(2)),
            episode: Some(0),
            duration_s: Some(1.0),
            delay_ms: Some(1.0),
            mode: Some("wait".into()),
            probability: Some(0.1),
        };
        let table = toml::Table::try_from(&all).unwrap();
        let mut keys: Vec<&str> =
            table.keys().map(String::as_str).filter(|k| !["target", "kind"].contains(k)).collect();
        let mut given: Vec<&str> = all.given().collect();
        keys.sort();
        given.sort();
        assert_eq!(keys, given);
        let kinds: Vec<&str> = FAULT_FIELDS.iter().map(|(k, _)| *k).collect();
        assert_eq!(kinds, FAULT_OF.map(|(k, _)| k));
        assert!(refused("[[faults]]\ntarget = \"wifi\"\nkind = \"reboot\"\nprobability = 0.1")
            .starts_with("faults[0].kind: unknown fault `reboot`"));
    }

    #[test]
    fn a_second_drop_on_one_channel_is_refused() {
        let drop = |t: &str| format!("[[faults]]\ntarget = \"{t}\"\nkind = \"drop\"\nprobability = 0.1\n");
        let e = refused(&format!("{}{}", drop("wifi"), drop("wifi")));
        assert_eq!(e, "faults[1]: the wifi channel already has a drop fault (faults[0])");
        let zero = |t: &str| format!("[[faults]]\ntarget = \"{t}\"\nkind = \"drop\"\nprobability = 0.0\n");
        assert!(refused(&format!("{}{}", zero("satellite"), drop("satellite"))).starts_with("faults[1]:"));
        parse(&format!("{}{}", drop("wifi"), drop("satellite"))).unwrap();
    }

    #[test]
    fn a_fault_in_an_episode_beyond_the_run_is_refused_also_after_an_override() {
        let kill = "[[faults]]\ntarget = \"auv:2\"\nkind = \"kill\"\nat = 10\nepisode = 2\n";
        let e = refused(&format!("episodes = 2\n{kill}"));
        assert!(e.starts_with("faults[0].episode: episode 2 is beyond a run of 2 episode(s)"), "{e}");
        assert!(refused(kill).starts_with("faults[0].episode: episode 2 is beyond a run of 1 episode(s)"));
        let mut s = parse(&format!("episodes = 3\n{kill}")).unwrap();
        assert_eq!(s.episodes(), 3);
        let e = s.set_episodes(2).unwrap_err();
        assert!(e.0.starts_with("faults[0].episode"), "{e}");
        assert_eq!(s.episodes(), 3, "a refused override changes nothing");
        assert!(s.set_episodes(0).unwrap_err().0.starts_with("episodes:"));
        s.set_episodes(7).unwrap();
        assert_eq!(s.episodes(), 7);
        // A channel window too; without `episode` it applies to every episode.
        let window = "[[faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = 10\nuntil = 20\n";
        assert!(refused(&format!("{window}episode = 1\n")).starts_with("faults[0].episode"));
        parse(window).unwrap().set_episodes(100).unwrap();
    }

    #[test]
    fn a_fault_after_the_time_limit_is_refused_naming_both_values() {
        let e = refused(
            "[run]\nmax_sim_time_s = 50000\n[[faults]]\ntarget = \"auv:1\"\nkind = \"kill\"\nat = \"60000s\"\n",
        );
        assert_eq!(e, "faults[0].at: 60000 s is after run.max_sim_time_s = 50000 s, so the fault could never fire");
        let e = refused("[[faults]]\ntarget = \"satellite\"\nkind = \"outage\"\nat = 2e7\nuntil = 3e7\n");
        assert!(e.starts_with("faults[0].at: 20000000 s is after run.max_sim_time_s = 10000000 s"), "{e}");
        // At the limit itself, and a window running past it, are fine.
        parse("[[faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = 1e7\nuntil = 3e7\n").unwrap();
    }

    #[test]
    fn simulated_times_must_be_representable() {
        for (text, key) in [
            ("[constants]\nsatellite_cost_s = 1e300", "constants.satellite_cost_s"),
            ("[constants]\nwifi_attempt_cost_s = 1e10", "constants.wifi_attempt_cost_s"),
            ("[constants]\nmax_wifi_wait_s = 1e16", "constants.max_wifi_wait_s"),
            ("[run]\nmax_sim_time_s = 1e300", "run.max_sim_time_s"),
            ("[[faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = 10\nuntil = 1e300", "faults[0].until"),
            ("[[faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = \"1e300s\"\nuntil = 20", "faults[0].at"),
        ] {
            let e = refused(text);
            assert!(
                e.starts_with(&format!("{key}: ")) && e.contains("beyond the simulated time range"),
                "`{text}` gave `{e}`"
            );
        }
        parse(&format!("[constants]\nmax_wifi_wait_s = {MAX_SIM_SECS}\n[run]\nmax_sim_time_s = {MAX_SIM_SECS}"))
            .unwrap();
    }

    #[test]
    fn wall_clock_fault_values_are_bounded() {
        let e = refused("[[faults]]\ntarget = \"wifi\"\nkind = \"pause\"\nat = 10\nduration_s = 1e300");
        assert!(e.starts_with("faults[0].duration_s: 1e300 s is more than the 86400 s allowed"), "{e}");
        let e = refused("[[faults]]\ntarget = \"wifi\"\nkind = \"slow\"\nat = 10\ndelay_ms = 60001");
        assert!(e.starts_with("faults[0].delay_ms: 60001 ms is more than the 60000 ms allowed"), "{e}");
        parse("[[faults]]\ntarget = \"wifi\"\nkind = \"pause\"\nat = 10\nduration_s = 86400").unwrap();
    }

    #[test]
    fn a_speed_too_slow_for_the_longest_leg_is_refused() {
        // Table I's legs are sqrt(50) km (7.07 km), the start's first leg too.
        let e = refused("[constants]\nspeed_km_s = 1e-12");
        assert!(
            e.starts_with("constants.speed_km_s: at 1e-12 km/s the plan's longest leg (7.0710678118654755 km"),
            "{e}"
        );
        assert!(e.contains("AUV 1, plan line"), "{e}");
        // A start far away makes the first leg the longest.
        let far = "[team]\nstart = [[1.0, 3.0], [1.0e6, 3.0]]\n[constants]\nspeed_km_s = 1e-4";
        assert!(refused(far).contains("AUV 2"), "{}", refused(far));
        parse("[constants]\nspeed_km_s = 1e-9").unwrap();
    }

    #[test]
    fn positions_and_the_current_are_bounded() {
        for (text, key) in [
            ("[team]\nstart = [[1.0, 3.0], [1.0, 2e6]]", "team.start[1]: [1, 2000000] is beyond ±1000000 km"),
            ("[current]\nsd_x = 1e300", "current.sd_x: 1e300 km is beyond the ±10000 km"),
            ("[current]\nmean_y = -2e4", "current.mean_y: -20000 km is beyond"),
            ("[current]\nvariance_y = 1.5e8", "current.variance_y: 150000000 km² is beyond"),
            (
                "[current]\nmodel = \"scripted\"\n[[current.script]]\nauv = 1\nsurfacing = 1\ndx = 0\ndy = 1e5",
                "current.script[0].dy: 100000 km is beyond",
            ),
            ("[plan]\ninline = \"AUV 1\\nINITIAL\\nGOTO 1 2e6\\nEND\"", "plan: plan line 3, column 8: `2e6` is beyond"),
        ] {
            let e = refused(text);
            assert!(e.starts_with(key), "`{text}` gave `{e}`, expected `{key}`");
        }
        parse("[current]\nsd_x = 1e4\nvariance_y = 1e8\n[team]\nstart = [[-1e6, 1e6], [1, 3]]").unwrap();
    }

    #[test]
    fn a_rendezvous_order_that_can_never_complete_is_refused() {
        let text = "[plan]\ninline = \"\"\"\nAUV 1\nINITIAL\nCONNECT 2\nCONNECT 3\nEND\n\
                    AUV 2\nINITIAL\nCONNECT 3\nCONNECT 1\nEND\nAUV 3\nINITIAL\nCONNECT 1\nCONNECT 2\nEND\n\"\"\"\n";
        assert_eq!(
            refused(text),
            "plan: the rendezvous can never complete: AUV 1 waits (line 3) for AUV 2, \
             which waits (line 8) for AUV 3, which waits (line 13) for AUV 1"
        );
        for n in [2, 3, 8, 60] {
            parse(&format!("[plan]\nauvs = {n}")).unwrap();
        }
    }

    proptest::proptest! {
        #[test]
        fn loader_never_panics(text in "(?s).{0,200}") {
            let _ = parse(&text);
        }
    }
}
