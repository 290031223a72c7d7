//! Simulated time: integer microseconds plus a microstep (superdense time).
//!
//! Integer time keeps every comparison exact, so a listener whose limit ends at
//! the very instant its partner starts is decided the same way on every machine.
//! The microstep orders causally chained interactions inside one instant.

use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Simulated microseconds since the start of an episode.
pub type Micros = i64;

/// Microstep of the *late phase*: wifi listen timeouts at time `t` are decided
/// at `(t, LATE_PHASE)`, after every causal chain that started at `t` by other
/// means has run, so a CONNECT started at `t` still meets a listener whose limit
/// ends at `t` (MODEL.md §3).
pub const LATE_PHASE: u32 = 1 << 20;

/// Converts seconds to microseconds, rounding to the nearest microsecond.
pub fn secs_to_us(s: f64) -> Micros {
    (s * 1e6).round() as Micros
}

/// Converts microseconds to seconds.
pub fn us_to_secs(us: Micros) -> f64 {
    us as f64 / 1e6
}

/// A point in superdense time; ordered by `(us, micro)`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, ZeroCopySend, Serialize, Deserialize)]
pub struct Instant {
    pub us: Micros,
    pub micro: u32,
}

impl Instant {
    pub const ZERO: Instant = Instant { us: 0, micro: 0 };

    pub fn new(us: Micros, micro: u32) -> Self {
        Instant { us, micro }
    }

    /// The next microstep of the same instant: when a message sent now arrives.
    pub fn next_micro(self) -> Self {
        Instant { us: self.us, micro: self.micro + 1 }
    }

    /// When an event due at time `us`, decided now, takes place: at microstep 0 of
    /// a later time, or at the next microstep if it is due now (zero durations).
    pub fn schedule(self, us: Micros) -> Self {
        if us > self.us {
            Instant { us, micro: 0 }
        } else {
            self.next_micro()
        }
    }

    pub fn secs(self) -> f64 {
        us_to_secs(self.us)
    }
}

impl std::fmt::Display for Instant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.6}s#{}", self.secs(), self.micro)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_in_the_future_is_microstep_zero() {
        let now = Instant::new(10, 3);
        assert_eq!(now.schedule(20), Instant::new(20, 0));
        assert_eq!(now.schedule(10), Instant::new(10, 4));
        assert_eq!(now.schedule(5), Instant::new(10, 4));
    }

    #[test]
    fn late_phase_follows_ordinary_microsteps() {
        assert!(Instant::new(10, 1000) < Instant::new(10, LATE_PHASE));
        assert!(Instant::new(10, LATE_PHASE) < Instant::new(11, 0));
        assert_eq!(Instant::new(10, LATE_PHASE).schedule(10), Instant::new(10, LATE_PHASE + 1));
    }

    #[test]
    fn seconds_round_to_microseconds() {
        assert_eq!(secs_to_us(100.0), 100_000_000);
        assert_eq!(secs_to_us((100.0 * 0.00128) / 0.00128), 100_000_000);
    }
}
