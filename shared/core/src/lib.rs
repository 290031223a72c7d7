//! The model core of the AUV team-plan-repair co-simulation (Cooksey &
//! Veloso): units and time, ids, team plans, scenarios, messages, the replan
//! policies and Algorithm 1, learning, the sans-IO federates, the clock's
//! `TimeKeeper`/`Scheduler`, the per-slot `RoleHost`/`Mailbox`, campaigns,
//! results, timing data and vehicle tracks.
//!
//! **Invariant:** the core never reads the OS clock, spawns a thread or a
//! process, or touches shared memory or the network; its only IO is reading
//! the input files a scenario or experiment names while it is parsed
//! (`Scenario::load`, `Campaign::load`, `Experiment::load`). It depends on no
//! transport, plotting or CLI crate (`tests/layering.rs` checks this). A
//! federate is a plain state machine: (granted instant, inbound messages) →
//! (outbound messages, next event).
//!
//! See ARCHITECTURE.md at the repository root for the map.

pub mod campaign;
pub mod chain;
pub mod clock;
pub mod current;
pub mod experiment;
pub mod federate;
pub mod federates;
pub mod fedset;
pub mod host;
pub mod ids;
pub mod input;
pub mod learning;
pub mod loss;
pub mod msg;
pub mod params;
pub mod plan;
pub mod policy;
pub mod predict;
pub mod prefetch;
pub mod results;
pub mod rng;
pub mod run_output;
pub mod scenario;
pub mod selector;
pub mod shown;
pub mod stats;
pub mod time;
pub mod timing;
pub mod tracks;
