//! The checks every key's value goes through: finite, positive, a
//! simulated time or duration, a displacement, a reachable plan; each
//! failure names the key.

use super::{bad, ScenarioError};
use crate::params::MAX_DISPLACEMENT_KM;
use crate::plan::TeamPlan;
use crate::time::{checked_secs_to_us, Micros, MAX_SIM_SECS};
use glam::DVec2;

/// toml's message, on one line, keeping its "line N, column M" and key.
pub(super) fn toml_message(e: &toml::de::Error) -> String {
    let msg = e.message().trim().to_string();
    match e.span() {
        Some(_) => {
            let full = e.to_string();
            let loc = full.lines().next().unwrap_or("").trim_start_matches("TOML parse error at ").to_string();
            format!("{loc}: {msg}")
        }
        None => msg,
    }
}

pub(super) fn finite(key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(format!("{key}: must be a finite number, got {v}")))
    }
}

pub(super) fn positive(key: &str, v: Option<f64>, default: f64) -> Result<f64, ScenarioError> {
    let v = finite(key, v.unwrap_or(default))?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(bad(format!("{key}: must be positive, got {v}")))
    }
}

pub(super) fn non_negative(key: &str, v: Option<f64>, default: f64) -> Result<f64, ScenarioError> {
    let v = finite(key, v.unwrap_or(default))?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(bad(format!("{key}: must not be negative, got {v}")))
    }
}

/// A number for a message: as Rust prints it, or in scientific notation when
/// it is very large or small (`1e300`, not 301 digits).
pub(super) fn show(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e16).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// A simulated duration or instant in seconds, refused unless the co-sim can
/// represent it (`time::checked_secs_to_us`).
pub(super) fn sim_duration(key: &str, seconds: f64) -> Result<f64, ScenarioError> {
    match checked_secs_to_us(seconds) {
        Some(_) => Ok(seconds),
        None => Err(bad(format!(
            "{key}: {} s is beyond the simulated time range (at most {MAX_SIM_SECS} s, about 285 years)",
            show(seconds)
        ))),
    }
}

/// Refuses a speed at which the plan's longest leg (straight lines from the
/// start through the plan's GOTO and YOYO points) takes longer than simulated
/// time can represent.
pub(super) fn check_speed(plan: &TeamPlan, starts: &[DVec2], speed: f64) -> Result<(), ScenarioError> {
    let mut longest: Option<(f64, u16, usize)> = None;
    for (k, steps) in plan.auvs.iter().enumerate() {
        let mut at = starts[k];
        for step in steps {
            if let crate::plan::Action::Goto(p) | crate::plan::Action::Yoyo(p) = step.action {
                let d = at.distance(p);
                if longest.is_none_or(|(l, _, _)| d > l) {
                    longest = Some((d, k as u16 + 1, step.line));
                }
                at = p;
            }
        }
    }
    match longest {
        Some((d, auv, line)) if checked_secs_to_us(d / speed).is_none() => Err(bad(format!(
            "constants.speed_km_s: at {} km/s the plan's longest leg ({} km, AUV {auv}, plan line {line}) takes {} s, \
             beyond the simulated time range (at most {MAX_SIM_SECS} s)",
            show(speed),
            show(d),
            show(d / speed)
        ))),
        _ => Ok(()),
    }
}

/// A current displacement (km), bounded by [`MAX_DISPLACEMENT_KM`].
pub(super) fn displacement(key: &str, v: f64) -> Result<f64, ScenarioError> {
    let v = finite(key, v)?;
    if v.abs() <= MAX_DISPLACEMENT_KM {
        Ok(v)
    } else {
        Err(bad(format!("{key}: {} km is beyond the ±{MAX_DISPLACEMENT_KM} km a surfacing may be displaced", show(v))))
    }
}

/// A simulated time given as seconds or as a string like `"12000s"`.
pub(super) fn sim_time(key: &str, v: Option<&toml::Value>) -> Result<Micros, ScenarioError> {
    let seconds = sim_seconds(key, v)?;
    Ok(checked_secs_to_us(sim_duration(key, seconds)?).expect("checked by sim_duration"))
}

/// A fault's `at`: a simulated time no later than `run.max_sim_time_s`.
pub(super) fn fault_at(key: &str, v: Option<&toml::Value>, max_sim_us: Micros) -> Result<Micros, ScenarioError> {
    let at_us = sim_time(key, v)?;
    if at_us > max_sim_us {
        return Err(bad(format!(
            "{key}: {} s is after run.max_sim_time_s = {} s, so the fault could never fire",
            show(sim_seconds(key, v)?),
            show(crate::time::us_to_secs(max_sim_us))
        )));
    }
    Ok(at_us)
}

/// The seconds of a simulated time as written, not negative.
pub(super) fn sim_seconds(key: &str, v: Option<&toml::Value>) -> Result<f64, ScenarioError> {
    let seconds = match v {
        None => return Err(bad(format!("{key}: required"))),
        Some(toml::Value::Float(v)) => *v,
        Some(toml::Value::Integer(v)) => *v as f64,
        Some(toml::Value::String(s)) => s
            .trim()
            .strip_suffix('s')
            .unwrap_or(s)
            .trim()
            .parse::<f64>()
            .map_err(|_| bad(format!("{key}: `{s}` is not a simulated time (e.g. \"12000s\" or 12000)")))?,
        Some(other) => return Err(bad(format!("{key}: `{other}` is not a simulated time"))),
    };
    non_negative(key, Some(seconds), 0.0)
}
