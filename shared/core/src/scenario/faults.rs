//! The fault plan: what a `[[faults]]` entry means once resolved (vehicle
//! losses, process restarts, wall-clock faults, channel faults) and the
//! checks that refuse a fault that could never fire or means nothing.

use super::file::FaultFile;
use super::values::{fault_at, non_negative, positive, show, sim_time};
use super::{bad, ScenarioError};
use crate::time::Micros;
use serde::Serialize;
use std::collections::BTreeMap;

/// The process a wall-clock fault hits: a federate, or the clock (no federate).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum FaultTarget {
    /// The clock process.
    Clock,
    /// The process of the federate with this role.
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
    /// The process it hits.
    pub target: FaultTarget,
    /// The episode, within every cell, in which it fires.
    pub episode: u32,
    /// When it fires, simulated µs into the episode.
    pub at_us: Micros,
    /// What it does.
    pub kind: WallFaultKind,
}

/// What a wall-clock fault does to its process.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum WallFaultKind {
    /// SIGSTOP for this many wall seconds, then SIGCONT.
    Pause {
        /// Wall seconds stopped (at most [`MAX_PAUSE_S`]).
        seconds: f64,
    },
    /// This many wall milliseconds added to each step from then on.
    Slow {
        /// Wall ms per step (at most [`MAX_DELAY_MS`]).
        millis: f64,
    },
}

/// A window of simulated time `[from, until)`, in one episode or in all.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Window {
    /// The episode it applies in; `None`: every episode.
    pub episode: Option<u32>,
    /// Its start, simulated µs (inclusive).
    pub from_us: Micros,
    /// Its end, simulated µs (exclusive).
    pub until_us: Micros,
}

impl Window {
    /// Whether time `t` of `episode` is inside it.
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
    /// Windows in which the satellite is out, and how a call in one behaves.
    pub sat_outages: Vec<(Window, OutageMode)>,
    /// Windows in which no wifi link forms.
    pub wifi_blackouts: Vec<Window>,
    /// Probability that a satellite session is lost (seeded draw); 0: none.
    pub sat_drop: f64,
    /// Probability that a wifi link is lost (seeded draw); 0: none.
    pub wifi_drop: f64,
}

impl ChannelFaults {
    /// The outage covering time `t`, if any.
    pub fn sat_outage(&self, episode: u32, t: Micros) -> Option<(Window, OutageMode)> {
        self.sat_outages.iter().copied().find(|(w, _)| w.contains(episode, t))
    }

    /// The blackout covering time `t`, if any.
    pub fn wifi_blackout(&self, episode: u32, t: Micros) -> Option<Window> {
        self.wifi_blackouts.iter().copied().find(|w| w.contains(episode, t))
    }
}

/// A vehicle killed by the fault plan: lost in `episode` from `at_us`, and from
/// the start of every later episode (its process is gone).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VehicleLoss {
    /// The AUV's id, 1-based.
    pub auv: u16,
    /// The episode, within every cell, in which it is lost.
    pub episode: u32,
    /// When, simulated µs into that episode.
    pub at_us: Micros,
}

/// An AUV whose mission computer the fault plan restarts: its process is
/// SIGKILLed at `at_us` of `episode` and a fresh one rejoins (FAULTS.md).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VehicleRestart {
    /// The AUV's id, 1-based.
    pub auv: u16,
    /// The episode, within every cell, in which it restarts.
    pub episode: u32,
    /// When it is killed, simulated µs into that episode.
    pub at_us: Micros,
}

/// A process other than an AUV (the ocean, the planner, a gate) that the
/// fault plan restarts: it crashes at `at_us` of `episode`, and a fresh
/// process recovers its durable log and rejoins (docs/FAULTS.md).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ProcessRestart {
    /// The process's role.
    pub role: crate::ids::Role,
    /// The episode, within every cell, in which it crashes.
    pub episode: u32,
    /// When, simulated µs into that episode.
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

/// The longest a `pause` fault may stop a process, wall seconds (a day).
pub const MAX_PAUSE_S: f64 = 86_400.0;

/// The most wall time a `slow` fault may add to each step, ms (a minute).
pub const MAX_DELAY_MS: f64 = 60_000.0;

/// What a `[[faults]]` entry does (docs/FAULTS.md): to a process
/// (`kill`, `restart`, `pause`, `slow`) or to a channel (`outage`,
/// `blackout`, `drop`). The file keeps the word as written
/// ([`FaultFile::kind`]); everything that acts on it reads this.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultKind {
    /// A vehicle is lost for good ([`VehicleLoss`]).
    Kill,
    /// A process crashes and a fresh one rejoins ([`VehicleRestart`], [`ProcessRestart`]).
    Restart,
    /// A process is stopped for a while, wall time ([`WallFaultKind::Pause`]).
    Pause,
    /// A process's every step is delayed, wall time ([`WallFaultKind::Slow`]).
    Slow,
    /// The satellite is out for a window.
    Outage,
    /// Wifi links cannot form for a window.
    Blackout,
    /// Links or sessions are lost with a probability.
    Drop,
}

impl FaultKind {
    /// Every kind, in the order docs/FAULTS.md lists them.
    pub const ALL: [FaultKind; 7] = [
        FaultKind::Kill,
        FaultKind::Restart,
        FaultKind::Pause,
        FaultKind::Slow,
        FaultKind::Outage,
        FaultKind::Blackout,
        FaultKind::Drop,
    ];

    /// Its word in a scenario file.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Kill => "kill",
            FaultKind::Restart => "restart",
            FaultKind::Pause => "pause",
            FaultKind::Slow => "slow",
            FaultKind::Outage => "outage",
            FaultKind::Blackout => "blackout",
            FaultKind::Drop => "drop",
        }
    }

    /// The kind a scenario file's word names; `None` for an unknown word.
    pub fn parse(word: &str) -> Option<FaultKind> {
        FaultKind::ALL.into_iter().find(|k| k.name() == word)
    }

    /// The optional fields it uses (the table of docs/FAULTS.md); any
    /// other field given is refused. `target` and `kind` are always required.
    pub fn fields(self) -> &'static [&'static str] {
        match self {
            FaultKind::Kill | FaultKind::Restart => &["at", "episode"],
            FaultKind::Pause => &["at", "episode", "duration_s"],
            FaultKind::Slow => &["at", "episode", "delay_ms"],
            FaultKind::Outage => &["at", "until", "episode", "mode"],
            FaultKind::Blackout => &["at", "until", "episode"],
            FaultKind::Drop => &["probability"],
        }
    }
}

impl std::fmt::Display for FaultKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FaultFile {
    /// What it does, if its `kind` is a word [`FaultKind`] knows.
    pub fn kind(&self) -> Option<FaultKind> {
        FaultKind::parse(&self.kind)
    }

    /// The optional fields given, by their names in the file.
    pub(super) fn given(&self) -> impl Iterator<Item = &'static str> {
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
pub(super) struct FaultPlan {
    pub(super) losses: Vec<VehicleLoss>,
    pub(super) restarts: Vec<VehicleRestart>,
    pub(super) process_restarts: Vec<ProcessRestart>,
    pub(super) wall: Vec<WallFault>,
    pub(super) channels: ChannelFaults,
}

pub(super) fn resolve_faults(
    faults: Vec<FaultFile>,
    n: usize,
    satellite_cost: f64,
    max_sim_us: Micros,
) -> Result<FaultPlan, ScenarioError> {
    let mut resolver = Resolver {
        plan: FaultPlan {
            losses: Vec::new(),
            restarts: Vec::new(),
            process_restarts: Vec::new(),
            wall: Vec::new(),
            channels: ChannelFaults::default(),
        },
        n,
        satellite_cost,
        max_sim_us,
        drops: Vec::new(),
    };
    for (k, f) in faults.into_iter().enumerate() {
        resolver.fault(k, f)?;
    }
    Ok(resolver.plan)
}

/// The fault plan as it is built, fault by fault, with what a fault is
/// checked against: the team's size, the satellite's cost, the longest
/// simulated time, and the channels that already have a drop fault.
struct Resolver {
    plan: FaultPlan,
    n: usize,
    satellite_cost: f64,
    max_sim_us: Micros,
    /// The channels that have a drop fault, and the index of that fault.
    drops: Vec<(FaultTarget, usize)>,
}

impl Resolver {
    /// `faults[k]`: its target and kind checked, the fields its kind uses,
    /// then into the plan.
    fn fault(&mut self, k: usize, f: FaultFile) -> Result<(), ScenarioError> {
        use crate::ids::Role;
        let n = self.n;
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
        let Some(kind) = f.kind() else {
            return Err(bad(format!(
                "{key}.kind: unknown fault `{}` (expected kill, restart, pause, slow, outage, blackout or drop)",
                f.kind
            )));
        };
        let fields = kind.fields();
        if let Some(field) = f.given().find(|g| !fields.contains(g)) {
            return Err(bad(format!("{key}.{field}: not used by kind `{}` (it uses {})", f.kind, fields.join(", "))));
        }
        let episode = f.episode.unwrap_or(0);
        let max_sim_us = self.max_sim_us;
        let at = || fault_at(&format!("{key}.at"), f.at.as_ref(), max_sim_us);
        match kind {
            FaultKind::Kill => {
                let FaultTarget::Federate(Role::Auv(auv)) = target else {
                    return Err(bad(format!(
                        "{key}.target: only an AUV can be killed and survived; killing `{}` would just end the run",
                        f.target
                    )));
                };
                let at_us = at()?;
                self.plan.losses.push(VehicleLoss { auv, episode, at_us });
            }
            FaultKind::Restart => self.restart(&key, target, episode, at)?,
            FaultKind::Pause | FaultKind::Slow => {
                let at_us = at()?;
                self.plan.wall.push(WallFault { target, episode, at_us, kind: wall_kind(&key, &f, kind)? });
            }
            FaultKind::Outage | FaultKind::Blackout => {
                let from_us = at()?;
                self.window(&key, &f, kind, target, from_us)?
            }
            FaultKind::Drop => self.drop(&key, k, &f, target)?,
        }
        Ok(())
    }

    /// A restart: of a vehicle (its AUV process and the vehicle go on), or
    /// of another federate's process; never of the clock, once per episode,
    /// after 0 s.
    fn restart(
        &mut self,
        key: &str,
        target: FaultTarget,
        episode: u32,
        at: impl Fn() -> Result<Micros, ScenarioError>,
    ) -> Result<(), ScenarioError> {
        use crate::ids::Role;
        let after_zero = |at_us: Micros| match at_us {
            0 => Err(bad(format!("{key}.at: a restart must come after 0 s (the process has just started)"))),
            _ => Ok(at_us),
        };
        match target {
            FaultTarget::Federate(Role::Auv(auv)) => {
                if self.plan.restarts.iter().any(|r| r.auv == auv && r.episode == episode) {
                    return Err(bad(format!("{key}: auv:{auv} is already restarted in episode {episode}")));
                }
                let at_us = after_zero(at()?)?;
                self.plan.restarts.push(VehicleRestart { auv, episode, at_us });
            }
            FaultTarget::Federate(role) => {
                if self.plan.process_restarts.iter().any(|r| r.role == role && r.episode == episode) {
                    return Err(bad(format!("{key}: {role} is already restarted in episode {episode}")));
                }
                let at_us = after_zero(at()?)?;
                self.plan.process_restarts.push(ProcessRestart { role, episode, at_us });
            }
            FaultTarget::Clock => {
                return Err(bad(format!(
                    "{key}.target: the clock cannot be restarted; it is the one process whose death ends the run"
                )))
            }
        }
        Ok(())
    }

    /// An outage of the satellite (waiting, or failing sessions) or a
    /// blackout of the wifi, from `from_us` until `until`.
    fn window(
        &mut self,
        key: &str,
        f: &FaultFile,
        kind: FaultKind,
        target: FaultTarget,
        from_us: Micros,
    ) -> Result<(), ScenarioError> {
        use crate::ids::Role;
        let until_us = sim_time(&format!("{key}.until"), f.until.as_ref())?;
        if until_us <= from_us {
            return Err(bad(format!("{key}.until: must be after `at`")));
        }
        let window = Window { episode: f.episode, from_us, until_us };
        let outage = kind == FaultKind::Outage;
        match (kind, target) {
            (FaultKind::Outage, FaultTarget::Federate(Role::Satellite)) => {
                let mode = match f.mode.as_deref().unwrap_or("wait") {
                    "wait" => OutageMode::Wait,
                    "fail" if self.satellite_cost > 0.0 => OutageMode::Fail,
                    "fail" => return Err(bad(format!("{key}.mode: `fail` needs a satellite cost S > 0"))),
                    other => return Err(bad(format!("{key}.mode: `{other}` (expected fail or wait)"))),
                };
                self.plan.channels.sat_outages.push((window, mode));
            }
            (FaultKind::Blackout, FaultTarget::Federate(Role::Wifi)) => self.plan.channels.wifi_blackouts.push(window),
            _ => {
                return Err(bad(format!(
                    "{key}: `{}` is for the {} channel (target = \"{}\")",
                    f.kind,
                    if outage { "satellite" } else { "wifi" },
                    if outage { "satellite" } else { "wifi" }
                )))
            }
        }
        Ok(())
    }

    /// `faults[k]` drops a share of the wifi's messages or the satellite's
    /// sessions; one drop fault per channel.
    fn drop(&mut self, key: &str, k: usize, f: &FaultFile, target: FaultTarget) -> Result<(), ScenarioError> {
        use crate::ids::Role;
        let p = f.probability.ok_or_else(|| bad(format!("{key}.probability: required for `drop`")))?;
        let p = non_negative(&format!("{key}.probability"), Some(p), 0.0)?;
        if p >= 1.0 {
            return Err(bad(format!("{key}.probability: must be below 1, or nothing ever gets through")));
        }
        if let Some((_, first)) = self.drops.iter().find(|(t, _)| *t == target) {
            return Err(bad(format!("{key}: the {} channel already has a drop fault (faults[{first}])", f.target)));
        }
        self.drops.push((target, k));
        match target {
            FaultTarget::Federate(Role::Wifi) => self.plan.channels.wifi_drop = p,
            FaultTarget::Federate(Role::Satellite) if self.satellite_cost > 0.0 => self.plan.channels.sat_drop = p,
            FaultTarget::Federate(Role::Satellite) => {
                return Err(bad(format!("{key}: dropping sessions needs a satellite cost S > 0")))
            }
            _ => return Err(bad(format!("{key}.target: `drop` is for the wifi or satellite channel"))),
        }
        Ok(())
    }
}

/// A pause's length or a slow-down's delay (wall time, bounded so that a
/// `Duration` can always hold it).
fn wall_kind(key: &str, f: &FaultFile, kind: FaultKind) -> Result<WallFaultKind, ScenarioError> {
    let required = |field: &str, v: Option<f64>, max: f64, unit: &str| -> Result<f64, ScenarioError> {
        let v = v.ok_or_else(|| bad(format!("{key}.{field}: required for `{}`", f.kind)))?;
        let v = positive(&format!("{key}.{field}"), Some(v), 0.0)?;
        if v > max {
            let v = show(v);
            return Err(bad(format!("{key}.{field}: {v} {unit} is more than the {max} {unit} allowed")));
        }
        Ok(v)
    };
    Ok(match kind {
        FaultKind::Pause => WallFaultKind::Pause { seconds: required("duration_s", f.duration_s, MAX_PAUSE_S, "s")? },
        _ => WallFaultKind::Slow { millis: required("delay_ms", f.delay_ms, MAX_DELAY_MS, "ms")? },
    })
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
