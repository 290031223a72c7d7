//! Random fault schedules: generated from (seed, k), written as ordinary
//! scenario TOML.

use auvsim_core::scenario::FaultKind;
use auvsim_core::scenario::{FaultFile, Scenario, ScenarioFile};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::Path;

/// One fault schedule: the faults, the episodes it runs and what a loss does.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Schedule {
    /// Its index in the exploration (schedule k derives from (seed, k)).
    pub index: u64,
    /// Episodes the schedule runs.
    pub episodes: u32,
    /// `run.on_vehicle_loss = "continue"` (else `abort`).
    pub continue_on_loss: bool,
    /// The faults, as the scenario's `[[faults]]` entries.
    pub faults: Vec<FaultFile>,
}

/// What the generator needs to know about the scenario.
#[derive(Clone, Debug)]
pub struct Space {
    /// AUVs in the team (fault targets `auv:1` … `auv:n`).
    pub n_auvs: usize,
    /// The latest team completion of the fault-free run, s: faults fire in
    /// `[1, 1.1 × horizon]`.
    pub horizon_s: f64,
    /// Satellite cost S > 0 (a `fail` outage and a satellite drop need it).
    pub satellite: bool,
    /// Restarts are allowed (not with learned costs).
    pub restarts: bool,
    /// The most episodes a schedule runs.
    pub max_episodes: u32,
    /// The most faults in one schedule.
    pub max_faults: usize,
    /// Processes other than AUVs that can be restarted.
    pub restartable: Vec<&'static str>,
}

/// Processes other than AUVs that the fault plan can restart.
pub const RESTARTABLE: [&str; 4] = ["ocean", "planner", "wifi", "satellite"];

/// The fault kinds the generator draws from, with a name for the report.
pub const KINDS: [&str; 9] =
    ["kill", "restart", "pause", "slow", "outage-wait", "outage-fail", "blackout", "drop-wifi", "drop-satellite"];

fn blank(target: &str, kind: &str) -> FaultFile {
    FaultFile {
        target: target.into(),
        kind: kind.into(),
        at: None,
        until: None,
        episode: None,
        duration_s: None,
        delay_ms: None,
        mode: None,
        probability: None,
    }
}

/// Simulated seconds as the TOML value of `at` or `until`.
pub fn secs(s: u64) -> toml::Value {
    toml::Value::Integer(s as i64)
}

/// A fault's `at`, whole simulated seconds (`None`: not set or not an integer).
pub fn at_s(f: &FaultFile) -> Option<u64> {
    f.at.as_ref().and_then(|v| v.as_integer()).map(|v| v as u64)
}

/// A fault's `until`, whole simulated seconds (`None`: not set or not an integer).
pub fn until_s(f: &FaultFile) -> Option<u64> {
    f.until.as_ref().and_then(|v| v.as_integer()).map(|v| v as u64)
}

/// The k-th schedule of an exploration with this seed.
pub fn generate(seed: u64, k: u64, space: &Space) -> Schedule {
    // A stream of its own per schedule: schedule k never depends on the others.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6578_706c_6f72_6521u64.wrapping_mul(k.wrapping_add(1)));
    rng.set_stream(k);
    let episodes = rng.random_range(1..=space.max_episodes.max(1));
    let n_faults = rng.random_range(1..=space.max_faults.max(1));
    let horizon = (space.horizon_s * 1.1).max(10.0) as u64;
    let mut faults: Vec<FaultFile> = Vec::new();
    let auv = |rng: &mut ChaCha8Rng| format!("auv:{}", rng.random_range(1..=space.n_auvs.max(1)));
    let process = |rng: &mut ChaCha8Rng| {
        let n = space.n_auvs + 5;
        match rng.random_range(0..n) {
            0 => "clock".to_string(),
            1 => "ocean".to_string(),
            2 => "planner".to_string(),
            3 => "wifi".to_string(),
            4 => "satellite".to_string(),
            a => format!("auv:{}", a - 4),
        }
    };
    let mut tries = 0;
    while faults.len() < n_faults && tries < 100 {
        tries += 1;
        let kind = KINDS[rng.random_range(0..KINDS.len())];
        let episode = rng.random_range(0..episodes);
        let at = rng.random_range(1..=horizon);
        let f = match kind {
            "kill" => {
                let mut f = blank(&auv(&mut rng), "kill");
                f.at = Some(secs(at));
                f.episode = Some(episode);
                f
            }
            "restart" if space.restarts => {
                let target = if !space.restartable.is_empty() && rng.random_bool(0.5) {
                    space.restartable[rng.random_range(0..space.restartable.len())].to_string()
                } else {
                    auv(&mut rng)
                };
                if faults
                    .iter()
                    .any(|g| g.kind() == Some(FaultKind::Restart) && g.target == target && g.episode == Some(episode))
                {
                    continue;
                }
                let mut f = blank(&target, "restart");
                f.at = Some(secs(at));
                f.episode = Some(episode);
                f
            }
            "restart" => continue,
            "pause" => {
                let mut f = blank(&process(&mut rng), "pause");
                f.at = Some(secs(at));
                f.episode = Some(episode);
                f.duration_s = Some(rng.random_range(1..=30) as f64 / 100.0);
                f
            }
            "slow" => {
                let mut f = blank(&process(&mut rng), "slow");
                f.at = Some(secs(at));
                f.episode = Some(episode);
                f.delay_ms = Some(rng.random_range(1..=20) as f64 / 100.0);
                f
            }
            "outage-wait" | "outage-fail" | "blackout" => {
                let fail = kind == "outage-fail";
                if fail && !space.satellite {
                    continue;
                }
                let mut f = if kind == "blackout" { blank("wifi", "blackout") } else { blank("satellite", "outage") };
                if kind != "blackout" {
                    f.mode = Some(if fail { "fail" } else { "wait" }.into());
                }
                f.at = Some(secs(at));
                f.until = Some(secs(at + rng.random_range(1..=3000)));
                // Most windows in one episode, some in all of them.
                if rng.random_bool(0.7) {
                    f.episode = Some(episode);
                }
                f
            }
            _ => {
                let channel = if kind == "drop-wifi" { "wifi" } else { "satellite" };
                if (channel == "satellite" && !space.satellite)
                    || faults.iter().any(|g| g.kind() == Some(FaultKind::Drop) && g.target == channel)
                {
                    continue;
                }
                let mut f = blank(channel, "drop");
                f.probability = Some(rng.random_range(1..=60) as f64 / 100.0);
                f
            }
        };
        faults.push(f);
    }
    Schedule { index: k, episodes, continue_on_loss: rng.random_bool(0.7), faults }
}

/// The scenario of a schedule: the base scenario, self-contained, with the
/// schedule's faults, episodes and loss rule, and the trace on.
pub fn scenario_file(base: &Scenario, s: &Schedule) -> ScenarioFile {
    let mut file = base.to_file();
    file.name = Some(format!("{}-explore-{}", base.name, s.index));
    file.episodes = Some(s.episodes);
    file.faults = (!s.faults.is_empty()).then(|| s.faults.clone());
    if let Some(run) = file.run.as_mut() {
        run.trace = Some(true);
        run.on_vehicle_loss = Some(if s.continue_on_loss { "continue" } else { "abort" }.into());
    }
    file
}

/// The schedule as TOML text (what a reproducer file holds).
pub fn to_toml(base: &Scenario, s: &Schedule) -> String {
    toml::to_string(&scenario_file(base, s)).expect("a scenario always serialises")
}

/// The schedule as a checked scenario (an error means the generator made a
/// schedule the fault plan refuses: a bug of the generator, reported).
pub fn to_scenario(base: &Scenario, s: &Schedule) -> Result<Scenario, String> {
    Scenario::from_toml(&to_toml(base, s), Path::new(".")).map_err(|e| e.0)
}

/// One line per fault, for the report.
pub fn describe(f: &FaultFile) -> String {
    let mut s = format!("{} {}", f.kind, f.target);
    if let Some(a) = at_s(f) {
        s.push_str(&format!(" at {a} s"));
    }
    if let Some(u) = until_s(f) {
        s.push_str(&format!(" until {u} s"));
    }
    if let Some(m) = &f.mode {
        s.push_str(&format!(" ({m})"));
    }
    if let Some(p) = f.probability {
        s.push_str(&format!(" p = {p}"));
    }
    if let Some(d) = f.duration_s {
        s.push_str(&format!(" for {d} s"));
    }
    if let Some(d) = f.delay_ms {
        s.push_str(&format!(" +{d} ms/step"));
    }
    if let Some(e) = f.episode {
        s.push_str(&format!(", episode {e}"));
    }
    s
}
