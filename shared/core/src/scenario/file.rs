//! The scenario file as written, key for key: every table of the TOML a
//! user writes, before any check (unknown keys are refused by serde).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The file format, key for key.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Shown in results and cell names (default `unnamed`).
    pub name: Option<String>,
    /// The run seed every random stream derives from (default 1).
    pub seed: Option<u64>,
    /// How many episodes to run (default 1).
    pub episodes: Option<u32>,
    /// `[constants]`: the paper's physical and communication constants.
    pub constants: Option<ConstantsFile>,
    /// `[team]`: where the AUVs start.
    pub team: Option<TeamFile>,
    /// `[plan]`: the team plan (default Table I).
    pub plan: Option<PlanFile>,
    /// `[current]`: the ocean current (default none).
    pub current: Option<CurrentFile>,
    /// `[replan]`: Algorithm 1's policies and cost function.
    pub replan: Option<ReplanFile>,
    /// `[run]`: tracing, the time limit, what a loss does.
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

/// The `[constants]` table; each absent key is MODEL.md §1's default.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantsFile {
    /// AUV speed `v`, km/s (0.00128).
    pub speed_km_s: Option<f64>,
    /// Wifi range `R`, km (0.1); 0 disables wifi.
    pub wifi_range_km: Option<f64>,
    /// Satellite session duration `S`, s (600).
    pub satellite_cost_s: Option<f64>,
    /// Wifi attempt cost `c_w`, s (3).
    pub wifi_attempt_cost_s: Option<f64>,
    /// Max wifi wait `W`, s (300).
    pub max_wifi_wait_s: Option<f64>,
    /// GPS tolerance `g` of "at a location", km (0.001).
    pub gps_tolerance_km: Option<f64>,
}

/// The `[team]` table.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TeamFile {
    /// Start position of AUV i at index i-1, `[x, y]` in km (exactly two
    /// numbers each: checked in `resolve`, which names the entry).
    pub start: Option<Vec<Vec<f64>>>,
}

/// The `[plan]` table: at most one of `file`, `inline`, `auvs`; none: Table I.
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

/// The `[current]` table: the displacement an AUV gets when it surfaces
/// from a YOYO (MODEL.md §4).
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentFile {
    /// `none`, `gaussian` or `scripted`.
    pub model: Option<String>,
    /// `gaussian`: mean displacement in x per surfacing, km.
    pub mean_x: Option<f64>,
    /// `gaussian`: mean displacement in y per surfacing, km.
    pub mean_y: Option<f64>,
    /// `gaussian`: standard deviation in x, km (see `[readings] variance_as`).
    pub sd_x: Option<f64>,
    /// `gaussian`: standard deviation in y, km (see `[readings] variance_as`).
    pub sd_y: Option<f64>,
    /// `gaussian`: variance in x, km², instead of `sd_x`.
    pub variance_x: Option<f64>,
    /// `gaussian`: variance in y, km², instead of `sd_y`.
    pub variance_y: Option<f64>,
    /// `scripted`: the displacements, one per listed surfacing.
    pub script: Option<Vec<ScriptEntry>>,
}

/// One displacement of a `scripted` current.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptEntry {
    /// The AUV's id, 1-based.
    pub auv: u16,
    /// 1-based count of the AUV's surfacings.
    pub surfacing: u32,
    /// Displacement in x, km.
    pub dx: f64,
    /// Displacement in y, km.
    pub dy: f64,
}

/// The `[replan]` table (MODEL.md §6, docs/LEARNING.md).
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

/// The `[run]` table.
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
