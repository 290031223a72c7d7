//! Conservative next-event time management (the clock-master's core, sans-IO).
//!
//! Each federate reports its own next event (timer) after every grant, and the
//! clock knows which federates were sent messages: a message sent at `(t, m)`
//! is due at `(t, m + 1)`. The next grant is the least due instant; only
//! federates with work at that instant are woken. Nothing can arrive earlier
//! than the grant, so no federate ever sees its past change.

use crate::ids::FedId;
use crate::time::Instant;

/// Bitmask of federates (dense ids < 64).
pub type FedMask = u64;

pub fn mask_of(ids: impl IntoIterator<Item = FedId>) -> FedMask {
    ids.into_iter().fold(0, |m, id| m | (1u64 << id.0))
}

pub fn ids_of(mask: FedMask) -> impl Iterator<Item = FedId> {
    (0..64u16)
        .filter(move |i| mask & (1u64 << i) != 0)
        .map(FedId)
}

/// One grant: the instant, and who is woken at it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grant {
    pub at: Instant,
    pub woken: FedMask,
}

#[derive(Clone, Debug)]
pub struct TimeKeeper {
    timers: Vec<Option<Instant>>,
    /// Earliest undelivered message per federate.
    inbound: Vec<Option<Instant>>,
    pub rounds: u64,
}

impl TimeKeeper {
    pub fn new(n_feds: usize) -> Self {
        assert!(n_feds <= 64, "wake-up masks hold at most 64 federates");
        TimeKeeper {
            timers: vec![None; n_feds],
            inbound: vec![None; n_feds],
            rounds: 0,
        }
    }

    /// Forgets everything, for a new episode.
    pub fn reset(&mut self) {
        self.timers.iter_mut().for_each(|t| *t = None);
        self.inbound.iter_mut().for_each(|t| *t = None);
    }

    /// Records what `fed` reported after handling `at`: its next timer and the
    /// federates it sent messages to.
    pub fn report(
        &mut self,
        fed: FedId,
        at: Instant,
        next_timer: Option<Instant>,
        sent_to: FedMask,
    ) {
        if let Some(t) = next_timer {
            debug_assert!(t > at, "{fed} asked for {t}, not after {at}");
        }
        self.timers[fed.index()] = next_timer;
        let due = at.next_micro();
        for to in ids_of(sent_to) {
            let slot = &mut self.inbound[to.index()];
            *slot = Some(slot.map_or(due, |d| d.min(due)));
        }
    }

    /// The next grant, or `None` when no federate has anything left to do.
    pub fn next_grant(&mut self) -> Option<Grant> {
        let due = |k: usize| match (self.timers[k], self.inbound[k]) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let at = (0..self.timers.len()).filter_map(due).min()?;
        let woken = (0..self.timers.len())
            .filter(|k| due(*k) == Some(at))
            .fold(0u64, |m, k| m | (1u64 << k));
        for k in ids_of(woken) {
            if self.inbound[k.index()] == Some(at) {
                self.inbound[k.index()] = None;
            }
        }
        self.rounds += 1;
        Some(Grant { at, woken })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grants_the_least_due_instant_to_exactly_its_federates() {
        let mut tk = TimeKeeper::new(4);
        tk.report(FedId(0), Instant::ZERO, Some(Instant::new(10, 0)), 0);
        tk.report(
            FedId(1),
            Instant::ZERO,
            Some(Instant::new(5, 0)),
            mask_of([FedId(2)]),
        );
        tk.report(FedId(3), Instant::ZERO, Some(Instant::new(5, 0)), 0);
        let g = tk.next_grant().unwrap();
        assert_eq!(
            g,
            Grant {
                at: Instant::new(0, 1),
                woken: mask_of([FedId(2)])
            }
        );
        tk.report(FedId(2), g.at, None, 0);
        let g = tk.next_grant().unwrap();
        assert_eq!(
            g,
            Grant {
                at: Instant::new(5, 0),
                woken: mask_of([FedId(1), FedId(3)])
            }
        );
        tk.report(FedId(1), g.at, None, 0);
        tk.report(FedId(3), g.at, None, 0);
        assert_eq!(tk.next_grant().unwrap().at, Instant::new(10, 0));
        tk.report(FedId(0), Instant::new(10, 0), None, 0);
        assert_eq!(tk.next_grant(), None);
    }
}
