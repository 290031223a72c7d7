//! Per-federate episode statistics, combined into one episode record.

use crate::policy::PolicyKind;
use serde::{Deserialize, Serialize};

/// One AUV's statistics for one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AuvStats {
    /// Simulated µs at which the AUV reached END.
    pub completion_us: Option<i64>,
    /// Distance travelled on the surface, km.
    pub surfaced_km: f64,
    /// Distance travelled submerged, km.
    pub submerged_km: f64,
    /// Algorithm 1 invocations.
    pub replans: u32,
    /// Policy runs, indexed like [`PolicyKind::ALL`].
    pub policy_runs: [u32; 5],
    /// Lost to the fault plan before the episode ended (nothing else is known).
    #[serde(default)]
    pub lost: bool,
}

/// The wifi channel's statistics for one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WifiStats {
    /// Pairs of AUVs linked (a link of n AUVs counts n(n−1)/2).
    pub links: u32,
    /// Listens begun.
    pub attempts: u32,
    /// Links lost to the fault plan's drop probability.
    #[serde(default)]
    pub dropped: u32,
}

/// The satellite's statistics for one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SatelliteStats {
    /// Sessions requested.
    pub calls: u32,
    /// Simulated time spent in sessions (S each), µs.
    pub busy_us: i64,
    /// Sessions that failed (outage in `fail` mode, or dropped).
    #[serde(default)]
    pub failed: u32,
}

/// The central planner's orders in one episode, by kind.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlannerStats {
    /// Holds: CONNECT, or a call again (`eq5_hold = "satellite"`).
    pub holds: u32,
    /// GOTO_CONNECT orders.
    pub gos: u32,
    /// PROCEED_AT orders.
    pub proceeds: u32,
    /// GOTO_GO_ON orders for a failing AT or NEAR.
    pub go_ons: u32,
}

/// The ocean's statistics for one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OceanStats {
    /// Surfacings it displaced.
    pub surfacings: u32,
}

/// One federate's statistics for one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum FedStats {
    /// An AUV's.
    Auv {
        /// The AUV's id, 1-based.
        id: u16,
        /// Its statistics.
        stats: AuvStats,
    },
    /// The wifi channel's.
    Wifi(WifiStats),
    /// The satellite's.
    Satellite(SatelliteStats),
    /// The central planner's.
    Planner(PlannerStats),
    /// The ocean's.
    Ocean(OceanStats),
    /// A role with nothing to do in this cell (an AUV beyond its team).
    Idle,
}

impl FedStats {
    /// Refuses a statistic that is not a finite number (JSON would write it
    /// as `null`, and a merge could not read it back): names the field.
    pub fn check_finite(&self) -> Result<(), NotFinite> {
        if let FedStats::Auv { id, stats } = self {
            for (field, value) in [("surfaced_km", stats.surfaced_km), ("submerged_km", stats.submerged_km)] {
                if !value.is_finite() {
                    return Err(NotFinite { id: *id, field, value });
                }
            }
        }
        Ok(())
    }
}

/// A statistic [`FedStats::check_finite`] refused: it would be written to
/// JSON as `null` and could not be merged back.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("AUV {id}'s {field} is {value}, not a finite number")]
pub struct NotFinite {
    /// The AUV's id, 1-based.
    pub id: u16,
    /// The field of [`AuvStats`] (`surfaced_km`, `submerged_km`).
    pub field: &'static str,
    /// What it held (infinite or NaN).
    pub value: f64,
}

impl AuvStats {
    /// Counts one run of policy `kind`.
    pub(crate) fn count_policy(&mut self, kind: PolicyKind) {
        self.policy_runs[kind.index()] += 1;
    }
}
