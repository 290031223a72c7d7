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
        Role::Auv(i) => Box::new(auv::Auv::new(i, scenario)),
    }
}
