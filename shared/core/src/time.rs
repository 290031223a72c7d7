//! Simulated time: integer microseconds plus a microstep (superdense time).
//!
//! Integer time keeps every comparison exact, so a listener whose limit ends at
//! the very instant its partner starts is decided the same way on every machine.
//! The microstep orders causally chained interactions inside one instant.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Simulated microseconds since the start of an episode.
pub type Micros = i64;

/// Microstep of the *late phase*: wifi listen timeouts at time `t` are decided
/// at `(t, LATE_PHASE)`, after every causal chain that started at `t` by other
/// means has run, so a CONNECT started at `t` still meets a listener whose limit
/// ends at `t` (MODEL.md §3).
pub const LATE_PHASE: u32 = 1 << 20;

/// The largest simulated time the co-sim represents: 2^53 µs (about 9.0e9 s,
/// 285 years), the range in which seconds and microseconds convert exactly
/// through `f64`. Scenario values beyond it are refused at input; a time
/// computed beyond it at run time becomes [`NEVER`].
pub const MAX_SIM_US: Micros = 1 << 53;
/// [`MAX_SIM_US`] in seconds.
pub const MAX_SIM_SECS: f64 = MAX_SIM_US as f64 / 1e6;

/// A time that cannot be represented (a duration or instant computed beyond
/// [`MAX_SIM_US`], or from a non-finite number). It compares after every
/// representable time, so the scheduler meets it at the time limit and ends
/// the run naming it, instead of wrapping around to a plausible small number.
pub const NEVER: Micros = Micros::MAX;

/// Converts seconds to microseconds, rounding to the nearest microsecond, or
/// `None` if the value is not finite, negative or beyond [`MAX_SIM_SECS`].
pub fn checked_secs_to_us(s: f64) -> Option<Micros> {
    let us = (s * 1e6).round();
    (us.is_finite() && (0.0..=MAX_SIM_US as f64).contains(&us)).then_some(us as Micros)
}

/// Converts a duration computed at run time to microseconds: [`NEVER`] if it
/// cannot be represented (see [`checked_secs_to_us`]).
pub fn secs_to_us(s: f64) -> Micros {
    checked_secs_to_us(s).unwrap_or(NEVER)
}

/// `t + d` on simulated time: [`NEVER`] once either is, or the sum leaves
/// the representable range (checked, never wrapping).
pub fn later(t: Micros, d: Micros) -> Micros {
    match t.checked_add(d) {
        Some(sum) if sum <= MAX_SIM_US && t != NEVER && d != NEVER => sum,
        _ => NEVER,
    }
}

/// The time from `from` to `to` (`to − from`): zero if `to` is not later,
/// [`NEVER`] once either is (checked, never wrapping).
pub fn elapsed(from: Micros, to: Micros) -> Micros {
    if from == NEVER || to == NEVER {
        return NEVER;
    }
    to.checked_sub(from).map_or(NEVER, |d| d.max(0))
}

/// Whether `t` is a representable simulated time.
pub fn representable(t: Micros) -> bool {
    (0..=MAX_SIM_US).contains(&t)
}

/// Converts microseconds to seconds.
pub fn us_to_secs(us: Micros) -> f64 {
    us as f64 / 1e6
}

/// A point in superdense time; ordered by `(us, micro)`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, ZeroCopySend, Serialize, Deserialize)]
pub struct Instant {
    /// Simulated time, µs.
    pub us: Micros,
    /// The microstep within `us`: the order of zero-time steps at one time.
    pub micro: u32,
}

impl Instant {
    /// Time zero, microstep zero: the start of an episode.
    pub const ZERO: Instant = Instant { us: 0, micro: 0 };
    /// After every instant that can be granted (no event).
    pub const NEVER: Instant = Instant { us: NEVER, micro: 0 };

    /// The instant (`us`, `micro`).
    pub fn new(us: Micros, micro: u32) -> Self {
        Instant { us, micro }
    }

    /// The next microstep of the same instant: when a message sent now arrives.
    /// Saturates at `u32::MAX`, which the scheduler refuses to grant (a
    /// zero-time loop), so it never wraps to an earlier instant.
    pub fn next_micro(self) -> Self {
        Instant { us: self.us, micro: self.micro.saturating_add(1) }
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

    /// The time in seconds (the microstep dropped).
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
    fn unrepresentable_times_become_never_and_never_wrap() {
        assert_eq!(checked_secs_to_us(MAX_SIM_SECS), Some(MAX_SIM_US));
        assert_eq!(checked_secs_to_us(MAX_SIM_SECS * 1.01), None);
        assert_eq!(checked_secs_to_us(f64::INFINITY), None);
        assert_eq!(checked_secs_to_us(f64::NAN), None);
        assert_eq!(checked_secs_to_us(-1.0), None);
        assert_eq!(secs_to_us(1e300), NEVER);
        assert_eq!(later(MAX_SIM_US, 1), NEVER);
        assert_eq!(later(NEVER, 5), NEVER);
        assert_eq!(later(5, NEVER), NEVER);
        assert_eq!(later(Micros::MAX - 1, Micros::MAX - 1), NEVER);
        assert_eq!(later(5, 7), 12);
        assert_eq!(Instant::new(0, u32::MAX).next_micro().micro, u32::MAX);
        assert_eq!(elapsed(5, 12), 7);
        assert_eq!(elapsed(12, 5), 0);
        assert_eq!(elapsed(NEVER, 5), NEVER);
        assert_eq!(elapsed(5, NEVER), NEVER);
        assert_eq!(elapsed(Micros::MIN, MAX_SIM_US), NEVER);
    }

    #[test]
    fn seconds_round_to_microseconds() {
        assert_eq!(secs_to_us(100.0), 100_000_000);
        assert_eq!(secs_to_us((100.0 * 0.00128) / 0.00128), 100_000_000);
    }
}
