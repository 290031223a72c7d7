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
