//! The model's constants (MODEL.md §1), in km and s, as floats and as integer times.

use crate::time::{secs_to_us, Micros};
use serde::{Deserialize, Serialize};

/// The largest coordinate a position may have, km (team starts and plan
/// points): a thousand times the Earth's diameter, so no input can make a
/// position or a distance non-finite at run time (docs/DECISIONS.md).
pub const MAX_COORDINATE_KM: f64 = 1.0e6;

/// The largest displacement one surfacing may get from the current, km (its
/// mean, standard deviation or scripted `dx`/`dy`; a variance up to its
/// square): a quarter of the Earth's circumference.
pub const MAX_DISPLACEMENT_KM: f64 = 1.0e4;

/// Physical and communication constants of one scenario.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// AUV speed `v`, km/s.
    pub speed: f64,
    /// Wifi range `R`, km (links need a distance strictly below it).
    pub wifi_range: f64,
    /// Satellite session duration `S`, s.
    pub satellite_cost: f64,
    /// Cost `c_w` of forming a link, and the length of one policy attempt, s.
    pub wifi_attempt_cost: f64,
    /// Maximum wifi wait `W` of a plan or planner CONNECT, s.
    pub max_wifi_wait: f64,
    /// GPS tolerance `g` of AT, km.
    pub gps_tolerance: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            speed: 0.00128,
            wifi_range: 0.1,
            satellite_cost: 600.0,
            wifi_attempt_cost: 3.0,
            max_wifi_wait: 300.0,
            gps_tolerance: 0.001,
        }
    }
}

impl Params {
    /// Time to travel `km` at speed `v`, in whole microseconds.
    pub fn travel_us(&self, km: f64) -> Micros {
        secs_to_us(km / self.speed)
    }
    /// `S`, the satellite session duration, µs.
    pub(crate) fn s_us(&self) -> Micros {
        secs_to_us(self.satellite_cost)
    }
    /// `c_w`, the cost of forming a link and the length of one policy attempt, µs.
    pub(crate) fn cw_us(&self) -> Micros {
        secs_to_us(self.wifi_attempt_cost)
    }
    /// `W`, the maximum wifi wait of a plan or planner CONNECT, µs.
    pub(crate) fn w_us(&self) -> Micros {
        secs_to_us(self.max_wifi_wait)
    }
    /// Radius within which the planner counts a report as made "from P".
    pub fn report_radius(&self) -> f64 {
        self.wifi_range.max(self.gps_tolerance)
    }
}
