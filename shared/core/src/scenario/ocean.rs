//! `[current]`: the ocean's current model, resolved and checked.

use super::file::CurrentFile;
use super::readings::VarianceAs;
use super::values::{displacement, non_negative, show};
use super::{bad, ScenarioError};
use crate::current::CurrentModel;
use crate::params::MAX_DISPLACEMENT_KM;
use glam::DVec2;
use std::collections::BTreeMap;

pub(super) fn resolve_current(
    c: CurrentFile,
    n: usize,
    variance_as: VarianceAs,
) -> Result<CurrentModel, ScenarioError> {
    let model = c.model.clone().unwrap_or_else(|| {
        if c.script.is_some() {
            "scripted".into()
        } else if [c.mean_x, c.mean_y, c.sd_x, c.sd_y, c.variance_x, c.variance_y].iter().any(Option::is_some) {
            "gaussian".into()
        } else {
            "none".into()
        }
    });
    let gaussian_keys = [c.mean_x, c.mean_y, c.sd_x, c.sd_y, c.variance_x, c.variance_y];
    match model.as_str() {
        "none" => {
            if gaussian_keys.iter().any(Option::is_some) || c.script.is_some() {
                return Err(bad("current: model `none` takes no other keys"));
            }
            Ok(CurrentModel::None)
        }
        "gaussian" => {
            if c.script.is_some() {
                return Err(bad("current.script: only for model = \"scripted\""));
            }
            let spread = |axis: &str, sd: Option<f64>, var: Option<f64>| -> Result<f64, ScenarioError> {
                match (sd, var) {
                    (Some(_), Some(_)) => {
                        Err(bad(format!("current: give sd_{axis} (km) or variance_{axis} (km²), never both")))
                    }
                    (Some(s), None) if variance_as == VarianceAs::Sd => {
                        let key = format!("current.sd_{axis}");
                        displacement(&key, non_negative(&key, Some(s), 0.0)?)
                    }
                    // readings.variance_as = "variance": the number written as
                    // sd is the paper's "variance", km² (docs/DECISIONS.md 60).
                    (Some(v), None) | (None, Some(v)) => {
                        let key = if sd.is_some() {
                            format!("current.sd_{axis} (read as a variance)")
                        } else {
                            format!("current.variance_{axis}")
                        };
                        let v = non_negative(&key, Some(v), 0.0)?;
                        let max = MAX_DISPLACEMENT_KM * MAX_DISPLACEMENT_KM;
                        if v > max {
                            return Err(bad(format!(
                                "{key}: {} km² is beyond the {max} km² (a spread of {MAX_DISPLACEMENT_KM} km) allowed",
                                show(v)
                            )));
                        }
                        Ok(v.sqrt())
                    }
                    (None, None) => Ok(0.0),
                }
            };
            Ok(CurrentModel::Gaussian {
                mean: DVec2::new(
                    displacement("current.mean_x", c.mean_x.unwrap_or(0.0))?,
                    displacement("current.mean_y", c.mean_y.unwrap_or(0.0))?,
                ),
                sd: DVec2::new(spread("x", c.sd_x, c.variance_x)?, spread("y", c.sd_y, c.variance_y)?),
            })
        }
        "scripted" => {
            if gaussian_keys.iter().any(Option::is_some) {
                return Err(bad("current: model `scripted` takes only `script` entries"));
            }
            let mut map = BTreeMap::new();
            for (k, e) in c.script.unwrap_or_default().into_iter().enumerate() {
                let key = format!("current.script[{k}]");
                if e.auv == 0 || e.auv as usize > n {
                    return Err(bad(format!("{key}.auv: no AUV {} in a team of {n}", e.auv)));
                }
                if e.surfacing == 0 {
                    return Err(bad(format!("{key}.surfacing: counts from 1")));
                }
                let d =
                    DVec2::new(displacement(&format!("{key}.dx"), e.dx)?, displacement(&format!("{key}.dy"), e.dy)?);
                if map.insert((e.auv, e.surfacing), d).is_some() {
                    return Err(bad(format!("{key}: AUV {} surfacing {} is listed twice", e.auv, e.surfacing)));
                }
            }
            Ok(CurrentModel::Scripted(map))
        }
        other => Err(bad(format!("current.model: unknown model `{other}` (expected none, gaussian or scripted)"))),
    }
}
