//! Per-federate episode statistics, combined into one episode record.

use crate::policy::PolicyKind;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AuvStats {
    /// Simulated µs at which the AUV reached END.
    pub completion_us: Option<i64>,
    pub surfaced_km: f64,
    pub submerged_km: f64,
    /// Algorithm 1 invocations.
    pub replans: u32,
    /// Policy runs, indexed like [`PolicyKind::ALL`].
    pub policy_runs: [u32; 5],
    /// Lost to the fault plan before the episode ended (nothing else is known).
    #[serde(default)]
    pub lost: bool,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WifiStats {
    pub links: u32,
    pub attempts: u32,
    /// Links lost to the fault plan's drop probability.
    #[serde(default)]
    pub dropped: u32,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SatelliteStats {
    pub calls: u32,
    pub busy_us: i64,
    /// Sessions that failed (outage in `fail` mode, or dropped).
    #[serde(default)]
    pub failed: u32,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlannerStats {
    pub holds: u32,
    pub gos: u32,
    pub proceeds: u32,
    pub go_ons: u32,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OceanStats {
    pub surfacings: u32,
}

/// One federate's statistics for one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum FedStats {
    Auv {
        id: u16,
        stats: AuvStats,
    },
    Wifi(WifiStats),
    Satellite(SatelliteStats),
    Planner(PlannerStats),
    Ocean(OceanStats),
    /// A role with nothing to do in this cell (an AUV beyond its team).
    Idle,
}

impl FedStats {
    /// Refuses a statistic that is not a finite number (JSON would write it
    /// as `null`, and a merge could not read it back): names the field.
    pub fn check_finite(&self) -> Result<(), String> {
        if let FedStats::Auv { id, stats } = self {
            for (name, v) in [("surfaced_km", stats.surfaced_km), ("submerged_km", stats.submerged_km)] {
                if !v.is_finite() {
                    return Err(format!("AUV {id}'s {name} is {v}, not a finite number"));
                }
            }
        }
        Ok(())
    }
}

impl AuvStats {
    pub fn count_policy(&mut self, kind: PolicyKind) {
        self.policy_runs[kind.index()] += 1;
    }
}
