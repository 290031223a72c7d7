//! Chains: how far one grant entry may carry a federate (docs/PROTOCOL.md §3).
//!
//! The clock grants an `Advance` at `at` with a bound `until`: when the
//! federate is the only one woken in its slot, `until` is the earliest
//! instant at which any other federate has anything due (and no later than
//! the episode's time limit or the next loss of the fault plan); otherwise
//! it is `at.next_micro()`, which allows `at` alone. Below `until` the
//! federate is the only one that can act in the slot, so it may
//!
//! 1. go on through its own later timers while it sends nothing
//!    ([`may_continue`]): nothing can reach it before `until`, and what it
//!    does not send cannot change anybody else;
//! 2. once it sends, hand the slot over to the receivers
//!    ([`handoff_bound`]): they are then the only ones with anything due
//!    before the bound, so each may handle its messages at once, in the
//!    same round, without the clock — one receiver with the bound lowered
//!    to the sender's own next timer (it becomes the lone federate), several
//!    receivers for that one instant only (they act together, as a grant
//!    would wake them).
//!
//! Each step handles exactly the instant a grant of one instant would have
//! granted next, with the same messages, so the results are the same bytes.
//! Pure functions: both transports use them through [`crate::host::RoleHost`].

use crate::campaign::Campaign;
use crate::fedset::FedSet;
use crate::time::Instant;

/// Hand-overs are granted only with at most this many episodes in flight.
/// A hand-over saves a clock round of one slot but costs a sample and a
/// wake-up of its own; with many slots a round batches them all, and
/// hand-overs made `experiment all` through the co-sim 1.6× slower
/// (BENCHMARKS.md §11). Own-timer chains cost nothing and stay on.
pub const HANDOVER_MAX_IN_FLIGHT: usize = 2;

/// Whether a run may hand over: what both transports decide from the
/// campaign and the requested `--in-flight` (a fault plan with process
/// deaths, or pacing, runs one episode at a time).
pub fn hand_overs(campaign: &Campaign, in_flight: usize, paced: bool) -> bool {
    let one_at_a_time = paced || campaign.cells.iter().any(|c| c.scenario.has_process_deaths());
    one_at_a_time || in_flight <= HANDOVER_MAX_IN_FLIGHT
}

/// Whether a federate that sent nothing at its last instant may go on to its
/// own next timer `next` within the bound `until`.
#[inline]
pub fn may_continue(next: Instant, until: Instant) -> bool {
    // An instant at the last microstep is one the clock refuses to grant
    // (a zero-time loop): it stops here and lets the clock name it.
    next < until && next.micro < u32::MAX
}

/// After a federate handled `at` within the bound `until` and sent to
/// `receivers` (not empty), whose own next timer is `next`: the bound its
/// receivers get if it may hand the slot over to them (they handle
/// `at.next_micro()` in this round), or `None` if the clock must decide.
#[inline]
pub fn handoff_bound(at: Instant, until: Instant, next: Option<Instant>, receivers: FedSet) -> Option<Instant> {
    let due = at.next_micro();
    if receivers.is_empty() || due.micro == u32::MAX {
        return None;
    }
    if receivers.len() == 1 {
        // The receiver becomes the lone federate: nothing else may be due
        // before its bound, the sender's own next timer included.
        let bound = next.map_or(until, |t| until.min(t));
        (due < bound).then_some(bound)
    } else {
        // Several receivers act together at `due`, as one grant would wake
        // them: that instant only.
        (due < until).then(|| due.next_micro())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ids::FedId;

    fn i(us: i64, micro: u32) -> Instant {
        Instant::new(us, micro)
    }

    #[test]
    fn a_quiet_federate_goes_on_only_below_the_bound() {
        assert!(may_continue(i(5, 0), i(6, 0)));
        assert!(!may_continue(i(6, 0), i(6, 0)), "the bound is exclusive: another federate acts there");
        assert!(!may_continue(i(7, 0), i(6, 0)));
        assert!(!may_continue(i(5, u32::MAX), i(6, 0)), "the clock names a zero-time loop");
    }

    #[test]
    fn one_receiver_gets_the_bound_lowered_to_the_senders_timer() {
        let one = FedSet::of([FedId(4)]);
        assert_eq!(handoff_bound(i(5, 0), i(9, 0), None, one), Some(i(9, 0)));
        assert_eq!(handoff_bound(i(5, 0), i(9, 0), Some(i(7, 0)), one), Some(i(7, 0)));
        // The sender's timer at the receiver's instant: both act there.
        assert_eq!(handoff_bound(i(5, 0), i(9, 0), Some(i(5, 1)), one), None);
        // A grant of one instant: the clock decides.
        assert_eq!(handoff_bound(i(5, 0), i(5, 1), None, one), None);
    }

    #[test]
    fn several_receivers_get_their_instant_only() {
        let two = FedSet::of([FedId(4), FedId(5)]);
        assert_eq!(handoff_bound(i(5, 0), i(9, 0), Some(i(5, 1)), two), Some(i(5, 2)));
        assert_eq!(handoff_bound(i(5, 0), i(5, 1), None, two), None);
        assert_eq!(handoff_bound(i(5, 0), i(9, 0), None, FedSet::EMPTY), None, "nothing sent: nothing to hand over");
        assert_eq!(handoff_bound(i(5, u32::MAX - 1), Instant::NEVER, None, two), None);
    }
}
