//! `[readings]`: where the paper can be read two ways, which way (docs/DECISIONS.md 59-61).

use super::file::ReadingsFile;
use super::values::{displacement, show};
use super::{bad, ScenarioError};
use serde::Serialize;

/// How the planner holds an AUV that has reported from P while a partner has
/// not (MODEL.md §7 case 2; docs/DECISIONS.md 61).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub enum Eq5Hold {
    /// A wifi CONNECT of W (MODEL.md §7).
    #[default]
    Connect,
    /// A second satellite call, answered once every partner has reported.
    Satellite,
}

/// How the paper's "variance" numbers are read (docs/DECISIONS.md 60).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub enum VarianceAs {
    /// As the standard deviation, km (MODEL.md §4).
    #[default]
    Sd,
    /// As the variance, km²: sd = sqrt(value).
    Variance,
}

/// The resolved `[readings]` (default: MODEL.md's readings).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Readings {
    /// R-STAR-GOTO's radius, km; `None`: the wifi range R.
    pub star_radius_km: Option<f64>,
    /// How `current.sd_x`/`sd_y` are read.
    pub variance_as: VarianceAs,
    /// How the planner holds at P in eq. 5's case.
    pub eq5_hold: Eq5Hold,
}

impl Readings {
    /// Whether these are MODEL.md's readings (then `to_file` writes no
    /// `[readings]`, so other runs' files stay as they were).
    pub fn is_default(&self) -> bool {
        *self == Readings::default()
    }
}

pub(super) fn resolve_readings(r: ReadingsFile) -> Result<Readings, ScenarioError> {
    let star_radius_km = match r.star_radius_km {
        None => None,
        Some(v) => {
            let key = "readings.star_radius_km";
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(format!("{key}: must be a positive number of km, got {}", show(v))));
            }
            Some(displacement(key, v)?)
        }
    };
    let variance_as = match r.variance_as.as_deref() {
        None | Some("sd") => VarianceAs::Sd,
        Some("variance") => VarianceAs::Variance,
        Some(other) => {
            return Err(bad(format!("readings.variance_as: `{other}` (expected sd or variance)")));
        }
    };
    let eq5_hold = match r.eq5_hold.as_deref() {
        None | Some("connect") => Eq5Hold::Connect,
        Some("satellite") => Eq5Hold::Satellite,
        Some(other) => {
            return Err(bad(format!("readings.eq5_hold: `{other}` (expected connect or satellite)")));
        }
    };
    Ok(Readings { star_radius_km, variance_as, eq5_hold })
}
