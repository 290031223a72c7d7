//! The federates of the co-simulation, one module each.

pub mod auv;
pub mod ocean;
pub mod planner;
pub mod satellite;
pub mod wifi;

use crate::federate::Federate;
use crate::ids::Role;
use crate::scenario::Scenario;
use std::sync::Arc;

/// Builds the federate that plays `role` in `scenario`.
pub fn build(role: Role, scenario: Arc<Scenario>) -> Box<dyn Federate> {
    match role {
        Role::Ocean => Box::new(ocean::Ocean::new(scenario)),
        Role::Planner => Box::new(planner::Planner::new(scenario)),
        Role::Wifi => Box::new(wifi::WifiGate::new(scenario)),
        Role::Satellite => Box::new(satellite::SatelliteGate::new(scenario)),
        Role::Auv(i) if i as usize <= scenario.n_auvs() => Box::new(auv::Auv::new(i, scenario)),
        Role::Auv(_) => Box::new(Idle),
    }
}

/// A federate with nothing to do: an AUV role beyond a cell's team, when
/// cells of different team sizes share one co-sim.
pub struct Idle;

impl Federate for Idle {
    fn begin_episode(&mut self, _episode: u32, _out: &mut crate::federate::Outbox) {}
    fn advance(&mut self, _inbox: &[crate::msg::Envelope], _out: &mut crate::federate::Outbox) {}
    fn next_event(&self) -> Option<crate::time::Instant> {
        None
    }
    fn episode_stats(&self) -> crate::stats::FedStats {
        crate::stats::FedStats::Idle
    }
}

/// The fault plan's restart of the ocean, the planner or a gate: the process
/// crashes at `at` (microstep 0, before it handles anything due then), and a
/// fresh one takes over two microsteps later (docs/FAULTS.md).
#[derive(Clone, Copy, Debug, Default)]
pub struct Crash {
    at: Option<crate::time::Micros>,
    rejoin: Option<crate::time::Instant>,
}

impl Crash {
    /// The crash the fault plan schedules for `role` in `episode`, if any.
    pub fn planned(scenario: &Scenario, role: Role, episode: u32) -> Crash {
        Crash { at: scenario.restart_of(episode, role), rejoin: None }
    }

    /// Call first in `advance`: whether the process is down now (it crashes
    /// at its time; the host then takes its durable log and the clock
    /// replaces it).
    pub fn down(&mut self, out: &mut crate::federate::Outbox) -> bool {
        if self.rejoin.is_some() {
            return true;
        }
        if self.at.is_some_and(|t| out.now.us >= t) {
            self.at = None;
            self.rejoin = Some(out.now.next_micro().next_micro());
            out.restart = true;
            return true;
        }
        false
    }

    /// The federate's next event, given its own.
    pub fn next(&self, own: Option<crate::time::Instant>) -> Option<crate::time::Instant> {
        if self.rejoin.is_some() {
            return self.rejoin;
        }
        match (self.at.map(|t| crate::time::Instant::new(t, 0)), own) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }
}

/// A federate's durable log read back ([`crate::federate::Federate::restore`]).
pub fn read_log<T: serde::de::DeserializeOwned>(log: serde_json::Value) -> Result<T, crate::federate::RestoreError> {
    serde_json::from_value(log).map_err(crate::federate::RestoreError::Unreadable)
}

/// A fresh process's hello: a `Crashed` record from it tells each peer to
/// send again what it still waits on from this process.
pub fn hello(to: impl IntoIterator<Item = crate::ids::FedId>, out: &mut crate::federate::Outbox) {
    for id in to {
        out.send(id, crate::msg::Body::Crashed { log: crate::msg::MissionLog::default() });
    }
}

/// Every AUV of the team.
pub fn team(scenario: &Scenario) -> impl Iterator<Item = crate::ids::FedId> {
    (1..=scenario.n_auvs() as u16).map(crate::ids::FedId::auv)
}
