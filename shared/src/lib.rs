//! The AUV team-plan-repair co-simulation (Cooksey & Veloso): model, sans-IO
//! federates, the clock's time management, and the transports that drive them.
//!
//! See ARCHITECTURE.md at the repository root for the map.

pub mod campaign;
pub mod clock;
pub mod current;
pub mod experiment;
pub mod federate;
pub mod federates;
pub mod host;
pub mod ids;
pub mod inproc;
pub mod ipc;
pub mod launch;
pub mod learning;
pub mod logging;
pub mod msg;
pub mod params;
pub mod plan;
pub mod plot;
pub mod policy;
pub mod predict;
pub mod results;
pub mod rng;
pub mod scenario;
pub mod selector;
pub mod stats;
pub mod time;
pub mod timing;
pub mod timing_plot;
