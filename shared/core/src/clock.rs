//! Conservative next-event time management (the clock-master's core, sans-IO).
//!
//! Each federate reports its own next event (timer) after every grant, and the
//! clock knows which federates were sent messages: a message sent at `(t, m)`
//! is due at `(t, m + 1)`. The next grant is the least due instant; only
//! federates with work at that instant are woken. Nothing can arrive earlier
//! than the grant, so no federate ever sees its past change.

use crate::ids::{FedId, Role};
use crate::scenario::{OnVehicleLoss, Scenario};
use crate::time::{Instant, Micros};
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use std::sync::Arc;

pub use crate::fedset::FedSet;

/// One grant: the instant, and who is woken at it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grant {
    /// The least instant anything is due at.
    pub at: Instant,
    /// The federates with something due at `at` (a timer or a message).
    pub woken: FedSet,
    /// The earliest instant at which a federate not woken has anything
    /// due ([`Instant::NEVER`] if none): with one federate woken, nothing
    /// can reach it before this (docs/PROTOCOL.md §3, chains).
    pub others: Instant,
}

/// The clock's time management for one episode slot: per federate, its
/// next timer and its earliest undelivered message; grants the least.
#[derive(Clone, Debug)]
pub struct TimeKeeper {
    /// Per federate, side by side: one allocation per slot, so a report
    /// touches one place (BENCHMARKS.md §12).
    due: Vec<Due>,
}

/// What one federate of a slot has due, packed (see [`pack`]); `NONE` if nothing.
#[derive(Clone, Copy, Debug)]
struct Due {
    /// Its own next event.
    timer: u128,
    /// Its earliest undelivered message.
    inbound: u128,
}

impl Due {
    const NOTHING: Due = Due { timer: NONE, inbound: NONE };
}

/// No event.
const NONE: u128 = u128::MAX;

/// An instant as one integer with the same order: the clock compares these
/// for every federate of every episode in flight, every round.
fn pack(i: Instant) -> u128 {
    debug_assert!(i.us >= 0);
    ((i.us as u64 as u128) << 32) | i.micro as u128
}

fn unpack(k: u128) -> Instant {
    Instant { us: (k >> 32) as u64 as i64, micro: k as u32 }
}

impl TimeKeeper {
    /// Nothing due for any of `n_feds` federates; panics above
    /// [`crate::fedset::CAPACITY`].
    pub fn new(n_feds: usize) -> Self {
        assert!(n_feds <= crate::fedset::CAPACITY, "wake-up sets hold at most {} federates", crate::fedset::CAPACITY);
        TimeKeeper { due: vec![Due::NOTHING; n_feds] }
    }

    /// Drops a federate: it has no timer and no mail any more.
    pub fn forget(&mut self, fed: FedId) {
        self.due[fed.index()] = Due::NOTHING;
    }

    /// Forgets everything, for a new episode.
    pub fn reset(&mut self) {
        self.due.iter_mut().for_each(|d| *d = Due::NOTHING);
    }

    /// Records what `fed` reported after handling `at`: its next timer and the
    /// federates it sent messages to.
    pub fn report(&mut self, fed: FedId, at: Instant, next_timer: Option<Instant>, sent_to: FedSet) {
        if let Some(t) = next_timer {
            debug_assert!(t > at, "{fed} asked for {t}, not after {at}");
        }
        self.due[fed.index()].timer = next_timer.map_or(NONE, pack);
        let due = pack(at.next_micro());
        for to in sent_to.iter() {
            let slot = &mut self.due[to.index()].inbound;
            *slot = (*slot).min(due);
        }
    }

    /// The next grant, or `None` when no federate has anything left to do.
    pub fn next_grant(&mut self) -> Option<Grant> {
        // One pass: the least due instant, who has it, and the least
        // instant after it (what the others have).
        let mut at = NONE;
        let mut second = NONE;
        for due in &self.due {
            let d = due.timer.min(due.inbound);
            if d < at {
                second = at;
                at = d;
            } else if d > at && d < second {
                second = d;
            }
        }
        if at == NONE {
            return None;
        }
        // Then who has it: a second pass over a few words is cheaper than
        // rebuilding a 256-bit set at every new least (a profile in process
        // put 15 % of this function on that copy).
        let mut woken = FedSet::EMPTY;
        for (k, due) in self.due.iter().enumerate() {
            if due.timer.min(due.inbound) == at {
                woken.insert(FedId(k as u16));
            }
        }
        for k in woken.iter() {
            if self.due[k.index()].inbound == at {
                self.due[k.index()].inbound = NONE;
            }
        }
        let others = if second == NONE { Instant::NEVER } else { unpack(second) };
        Some(Grant { at: unpack(at), woken, others })
    }
}

/// What a grant asks of a federate for one episode slot.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend)]
pub enum GrantKind {
    /// Reset for episode `episode` of cell `cell`, at time zero.
    Begin {
        /// The campaign's cell.
        cell: u32,
        /// The episode's index within the cell.
        episode: u32,
    },
    /// Handle everything due at the entry's instant.
    Advance,
    /// A fresh process takes over the slot mid-episode at the entry's instant
    /// (the fault plan's `restart`).
    Rejoin {
        /// The campaign's cell.
        cell: u32,
        /// The episode's index within the cell.
        episode: u32,
    },
    /// The episode is over: record its statistics.
    End,
    /// The episode failed (time limit, a loss with `abort`, the whole team
    /// lost): hand over its trace so far, record no statistics.
    Abandon,
}

/// One federate's work for one slot in one round.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend)]
pub struct GrantEntry {
    /// The episode slot (episodes in flight are independent).
    pub slot: u16,
    /// The instant granted (an `Advance` may chain on up to `until`).
    pub at: Instant,
    /// What to do.
    pub kind: GrantKind,
    /// The chain bound (exclusive): an `Advance` may go on through the
    /// federate's own later instants before it, and hand the slot over to
    /// the receivers of what it sends (`chain.rs`). `at.next_micro()`
    /// allows `at` only.
    pub until: Instant,
    /// It may hand the slot over within `until` (not only chain through
    /// its own timers): `chain::hand_overs`.
    pub hand_over: bool,
}

impl GrantEntry {
    /// An entry for the instant `at` alone.
    pub fn at(slot: u16, at: Instant, kind: GrantKind) -> Self {
        GrantEntry { slot, at, kind, until: at.next_micro(), hand_over: false }
    }
}

/// A federate's answer to a `Begin` or `Advance` entry.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend)]
pub struct Report {
    /// The slot of the entry answered.
    pub slot: u16,
    /// Whether it has a timer pending (`next` is meaningful).
    pub has_next: bool,
    /// Its own next event, if `has_next`.
    pub next: Instant,
    /// The last instant it handled (the entry's `at`, or a later one of
    /// its own chain); what it sent, it sent at this instant.
    pub at: Instant,
    /// Who it sent messages to.
    pub sent_to: FedSet,
    /// It handed the slot over to the receivers of what it sent: they
    /// handle it in this round and report for it (`chain.rs`).
    pub handed_off: bool,
    /// The bound of the receivers' entries, if `handed_off`.
    pub handoff_until: Instant,
    /// Its process must be replaced by a fresh one, which rejoins at `next`.
    pub restart: bool,
    /// It has finished its part of the episode (an AUV at END).
    pub finished: bool,
}

impl GrantKind {
    /// Whether the federate answers this entry with a [`Report`].
    pub fn reports(self) -> bool {
        !matches!(self, GrantKind::End | GrantKind::Abandon)
    }
}

/// Why the scheduler stopped a campaign.
#[derive(Debug, Clone, thiserror::Error)]
pub enum CampaignError {
    #[error(
        "cell {cell} episode {episode} passed the simulated time limit of {limit_s} s (at {at}) without finishing"
    )]
    /// An episode ran past the scenario's `max_sim_time_us`.
    Exceeded {
        /// The cell.
        cell: u32,
        /// The episode within the cell.
        episode: u32,
        /// The limit, simulated seconds.
        limit_s: f64,
        /// The first grant past it.
        at: Instant,
    },
    #[error("cell {cell} episode {episode} reached a simulated time that cannot be represented ({why}) at {at}; the scenario's speeds, distances or costs are out of range")]
    /// A grant beyond 2^53 µs, or past 2^32 microsteps at one instant.
    Unrepresentable {
        /// The cell.
        cell: u32,
        /// The episode within the cell.
        episode: u32,
        /// The grant at which it happened.
        at: Instant,
        /// Which of the two.
        why: &'static str,
    },
    #[error("{fed} was lost (fault plan) at simulated time {at_s} s of cell {cell} episode {episode}; on_vehicle_loss = \"abort\" ends the run")]
    /// A vehicle was lost and the scenario's `on_vehicle_loss` is `abort`.
    VehicleLost {
        /// The AUV lost.
        fed: FedId,
        /// The cell.
        cell: u32,
        /// The episode within the cell.
        episode: u32,
        /// When, simulated seconds.
        at_s: f64,
    },
    #[error("every vehicle of cell {cell} episode {episode} was lost (fault plan) before it finished: the mission cannot complete")]
    /// Every AUV was lost before finishing: no one is left to end the episode.
    TeamLost {
        /// The cell.
        cell: u32,
        /// The episode within the cell.
        episode: u32,
    },
    #[error("{role}: cell {cell} episode {episode}: {what}")]
    /// A federate's statistics for an episode are not finite numbers.
    BadStatistics {
        /// The federate's role.
        role: Role,
        /// The cell.
        cell: u32,
        /// The episode within the cell.
        episode: u32,
        /// Which statistic.
        what: crate::stats::NotFinite,
    },
    /// The transport itself could not run (no episode is at fault).
    #[error("{0}")]
    Host(String),
}

impl CampaignError {
    /// The episode that failed: a failed run keeps only the episodes before
    /// it in campaign order, on every transport.
    pub fn episode(&self) -> Option<(u32, u32)> {
        Some(match *self {
            CampaignError::Exceeded { cell, episode, .. }
            | CampaignError::Unrepresentable { cell, episode, .. }
            | CampaignError::VehicleLost { cell, episode, .. }
            | CampaignError::TeamLost { cell, episode }
            | CampaignError::BadStatistics { cell, episode, .. } => (cell, episode),
            CampaignError::Host(_) => return None,
        })
    }
}

/// Cache lines of one slot's record.
const SLOT_LINES: usize = std::mem::size_of::<Slot>().div_ceil(64);

enum Slot {
    Idle,
    Running {
        cell: u32,
        episode: u32,
        tk: TimeKeeper,
        /// The latest instant handled (by a grant or a chain).
        granted: Instant,
        /// The instant this round granted.
        round_at: Instant,
        /// This round's chain bound: no report may name an instant at or
        /// after it (`chain.rs`).
        until: Instant,
        /// Federates whose next entry is a `Rejoin` (their process was restarted).
        rejoin: FedSet,
        /// Federates lost in this episode (fault plan), before they finished.
        lost: FedSet,
        /// Federates that have finished their part (a later loss does not count).
        finished: FedSet,
    },
}

/// One round: per federate, the entries granted to it, in slot order.
#[derive(Debug, Default)]
pub struct Round {
    /// By [`FedId::index`]: that federate's entries, in slot order.
    pub entries: Vec<Vec<GrantEntry>>,
    /// The federates with entries (kept by [`Round::push`]): a round
    /// touches only their lists, not every federate's.
    pub woken: FedSet,
    /// Episodes whose `End` is in this round.
    pub finished: Vec<(u32, u32)>,
    /// Federates lost (fault plan) for the first time in this round.
    pub lost: Vec<FedId>,
}

impl Round {
    /// Empties the round for `n_feds` federates, keeping every vector's capacity.
    fn clear(&mut self, n_feds: usize) {
        self.entries.resize_with(n_feds, Vec::new);
        for k in self.woken.iter() {
            self.entries[k.index()].clear();
        }
        self.woken = FedSet::EMPTY;
        self.finished.clear();
        self.lost.clear();
    }

    /// Adds federate `fed`'s entry (federates by index, `0..n_feds`).
    #[inline]
    pub fn push(&mut self, fed: usize, entry: GrantEntry) {
        self.entries[fed].push(entry);
        self.woken.insert(FedId(fed as u16));
    }
}

/// Keeps up to K episodes in flight, each with its own [`TimeKeeper`]: in one
/// round every in-flight episode advances to its own next instant, so the
/// rounds needed grow with the longest episode, not with K. Episodes start in
/// campaign order as slots free up; results do not depend on K, because an
/// episode only ever sees its own grants and messages.
pub struct Scheduler {
    n_feds: usize,
    slots: Vec<Slot>,
    /// Episodes not yet begun, per cell, as a range (the work is streamed:
    /// memory does not grow with the number of episodes).
    queues: Vec<std::ops::Range<u32>>,
    /// Cells in the order their first episode appears in the work.
    cell_order: Vec<u32>,
    /// Cells before this position in `cell_order` have nothing left to begin.
    first_open: usize,
    /// Per cell: episodes running, and the learning batch they belong to.
    running: Vec<(u32, u32)>,
    /// Each cell's scenario: its time limit and fault plan.
    cells: Vec<Arc<Scenario>>,
    /// Federates lost so far (they are never granted again).
    dead: FedSet,
    /// The slot whose episode made the campaign fail, for [`Scheduler::abandon`].
    failed_slot: Option<usize>,
    /// Time keepers of finished episodes, reused by the next ones.
    spare: Vec<TimeKeeper>,
    /// A failure found while beginning an episode (a vehicle lost from t = 0
    /// with `abort`), returned by the next call: the round that found it
    /// still ends the episodes before it, so their results are kept.
    deferred: Option<CampaignError>,
    /// Clock rounds issued (each serves every episode in flight).
    pub clock_rounds: u64,
    /// Instants granted, summed over episodes (what K = 1 would need as rounds).
    pub instants_granted: u64,
    /// Entries handed over within a round (`chain.rs`): one per receiver of a HANDED_OFF report.
    pub handoffs: u64,
    /// Whether a lone federate's grant may cover a chain (`chain.rs`); off
    /// when the wall clock paces simulated time grant by grant.
    chains: bool,
    /// Chains may hand slots over (`chain::hand_overs`).
    handovers: bool,
}

impl Scheduler {
    /// `work`: per cell, the episodes to run, in the order cells start.
    pub fn new(
        n_feds: usize,
        in_flight: usize,
        work: Vec<(u32, std::ops::Range<u32>)>,
        cells: Vec<Arc<Scenario>>,
    ) -> Self {
        let k = in_flight.clamp(1, u16::MAX as usize);
        let mut queues: Vec<std::ops::Range<u32>> = vec![0..0; cells.len()];
        let mut cell_order = Vec::new();
        for (cell, episodes) in work {
            debug_assert!(queues[cell as usize].is_empty(), "one range per cell");
            if !episodes.is_empty() {
                cell_order.push(cell);
                queues[cell as usize] = episodes;
            }
        }
        Scheduler {
            n_feds,
            slots: (0..k).map(|_| Slot::Idle).collect(),
            running: vec![(0, 0); cells.len()],
            queues,
            cell_order,
            first_open: 0,
            cells,
            dead: FedSet::EMPTY,
            failed_slot: None,
            spare: Vec::new(),
            deferred: None,
            clock_rounds: 0,
            instants_granted: 0,
            handoffs: 0,
            chains: true,
            handovers: true,
        }
    }

    /// Grants one instant at a time, never a chain (for `--rt-factor`, which
    /// paces each granted instant against the wall clock, and for measuring
    /// what chains save; results are the same either way).
    pub fn without_chains(mut self) -> Self {
        self.chains = false;
        self
    }

    /// Chains through own timers only, never a hand-over.
    pub fn without_handovers(mut self) -> Self {
        self.handovers = false;
        self
    }

    /// Whether `fed` is lost at time `t` of an episode (fault plan): only a
    /// vehicle that has not finished yet (`finished`) can be.
    fn lost(&self, cell: u32, episode: u32, fed: FedId, t: Micros, finished: FedSet) -> bool {
        match Role::of(fed) {
            Role::Auv(a) => !finished.contains(fed) && self.cells[cell as usize].is_lost(episode, a, t),
            _ => false,
        }
    }

    /// Takes note of a loss: the run ends (abort) or the federate is dropped.
    fn declare_lost(
        &mut self,
        round: &mut Round,
        cell: u32,
        episode: u32,
        fed: FedId,
        t: Micros,
    ) -> Result<(), CampaignError> {
        if self.cells[cell as usize].on_vehicle_loss == OnVehicleLoss::Abort {
            return Err(CampaignError::VehicleLost { fed, cell, episode, at_s: crate::time::us_to_secs(t) });
        }
        for slot in &mut self.slots {
            if let Slot::Running { cell: c, episode: e, lost, .. } = slot {
                if (*c, *e) == (cell, episode) {
                    lost.insert(fed);
                }
            }
        }
        if !self.dead.contains(fed) {
            self.dead.insert(fed);
            round.lost.push(fed);
        }
        Ok(())
    }

    /// The next round, or `None` when the campaign is done. On an error,
    /// [`Scheduler::abandon`] gives the round that hands the failed
    /// episode's trace over.
    pub fn next_round(&mut self) -> Result<Option<Round>, CampaignError> {
        let mut round = Round::default();
        Ok(self.next_round_into(&mut round)?.then_some(round))
    }

    /// [`Scheduler::next_round`] into a round the caller keeps: its vectors
    /// are cleared and refilled, so a round allocates nothing once they have
    /// grown. Returns `false` when the campaign is done.
    pub fn next_round_into(&mut self, round: &mut Round) -> Result<bool, CampaignError> {
        self.next_round_of(0..self.slots.len(), round)
    }

    /// The slots in flight, `0..K`.
    pub fn in_flight(&self) -> usize {
        self.slots.len()
    }

    /// The next round of the slots in `slots` only: the others keep their
    /// time. Episodes begin, in campaign order, in whichever free slot asks
    /// first, so a transport that keeps two groups of slots in flight at once
    /// (the co-sim's pipeline) still begins them in order. Returns `false`
    /// when these slots have nothing to do.
    pub fn next_round_of(&mut self, slots: std::ops::Range<usize>, round: &mut Round) -> Result<bool, CampaignError> {
        if let Some(e) = self.deferred.take() {
            return Err(e);
        }
        round.clear(self.n_feds);
        for s in slots {
            let s16 = s as u16;
            if let Slot::Running { cell, episode, .. } = self.slots[s] {
                let advanced = self.advance_slot(s, round);
                let advanced = advanced.inspect_err(|_| self.failed_slot = Some(s))?;
                match advanced {
                    Some(g) => {
                        let Slot::Running { rejoin, .. } = &mut self.slots[s] else { unreachable!() };
                        for id in g.woken.iter() {
                            let kind = if rejoin.contains(id) {
                                rejoin.remove(id);
                                GrantKind::Rejoin { cell, episode }
                            } else {
                                GrantKind::Advance
                            };
                            let until = if kind == GrantKind::Advance { g.others } else { g.at.next_micro() };
                            let hand_over = self.handovers && kind == GrantKind::Advance;
                            round.push(id.index(), GrantEntry { slot: s16, at: g.at, kind, until, hand_over });
                        }
                        continue;
                    }
                    None => {
                        self.end_slot(s, round).inspect_err(|_| self.failed_slot = Some(s))?;
                    }
                }
            }
            if let Some((cell, episode)) = self.next_episode() {
                for k in 0..self.n_feds {
                    let id = FedId(k as u16);
                    if self.lost(cell, episode, id, 0, FedSet::EMPTY) {
                        if let Err(e) = self.declare_lost(round, cell, episode, id, 0) {
                            // The episode never begins; the ends already in
                            // this round still go out (docs/FAULTS.md: the
                            // episodes before the failed one are kept).
                            for (k, entries) in round.entries.iter_mut().enumerate() {
                                entries.retain(|g| g.slot != s16 || !matches!(g.kind, GrantKind::Begin { .. }));
                                if entries.is_empty() {
                                    round.woken.remove(FedId(k as u16));
                                }
                            }
                            self.deferred = Some(e);
                            break;
                        }
                    } else {
                        let kind = GrantKind::Begin { cell, episode };
                        round.push(k, GrantEntry::at(s16, Instant::ZERO, kind));
                    }
                }
                if self.deferred.is_some() {
                    break;
                }
                let lost = (0..self.n_feds)
                    .map(|k| FedId(k as u16))
                    .filter(|id| self.lost(cell, episode, *id, 0, FedSet::EMPTY))
                    .collect::<FedSet>();
                let tk = match self.spare.pop() {
                    Some(mut tk) => {
                        tk.reset();
                        tk
                    }
                    None => TimeKeeper::new(self.n_feds),
                };
                self.slots[s] = Slot::Running {
                    cell,
                    episode,
                    tk,
                    granted: Instant::ZERO,
                    round_at: Instant::ZERO,
                    until: Instant::ZERO.next_micro(),
                    rejoin: FedSet::EMPTY,
                    lost,
                    finished: FedSet::EMPTY,
                };
            }
        }
        if round.woken.is_empty() && round.lost.is_empty() {
            return match self.deferred.take() {
                Some(e) => Err(e),
                None => Ok(false),
            };
        }
        self.clock_rounds += 1;
        Ok(true)
    }

    /// Ends the episode of slot `s`: `End` to every federate not lost in it.
    /// An episode whose every vehicle was lost before it finished is not a
    /// completed mission: the campaign fails.
    fn end_slot(&mut self, s: usize, round: &mut Round) -> Result<(), CampaignError> {
        let Slot::Running { cell, episode, granted, finished, .. } = self.slots[s] else { return Ok(()) };
        for k in 0..self.n_feds {
            let id = FedId(k as u16);
            if self.lost(cell, episode, id, granted.us, finished) {
                self.declare_lost(round, cell, episode, id, granted.us)?;
            }
        }
        let Slot::Running { lost, .. } = self.slots[s] else { unreachable!() };
        let team = self.cells[cell as usize].n_auvs();
        let team_set = FedSet::of((1..=team as u16).map(|a| Role::Auv(a).id()));
        if !team_set.is_empty() && team_set.is_subset(&lost) {
            return Err(CampaignError::TeamLost { cell, episode });
        }
        round.finished.push((cell, episode));
        self.running[cell as usize].0 -= 1;
        for k in 0..self.n_feds {
            if !lost.contains(FedId(k as u16)) {
                round.push(k, GrantEntry::at(s as u16, granted, GrantKind::End));
            }
        }
        if let Slot::Running { tk, .. } = std::mem::replace(&mut self.slots[s], Slot::Idle) {
            self.spare.push(tk);
        }
        Ok(())
    }

    /// After an error: the round that asks every federate not lost in the
    /// failed episode for its trace so far (`Abandon`), so the failure can be
    /// read; `None` if no episode was running.
    pub fn abandon(&mut self) -> Option<Round> {
        let s = self.failed_slot.take()?;
        let Slot::Running { granted, lost, .. } = self.slots[s] else { return None };
        let mut round = Round::default();
        round.clear(self.n_feds);
        for k in 0..self.n_feds {
            if !lost.contains(FedId(k as u16)) && !self.dead.contains(FedId(k as u16)) {
                round.push(k, GrantEntry::at(s as u16, granted, GrantKind::Abandon));
            }
        }
        self.slots[s] = Slot::Idle;
        self.clock_rounds += 1;
        Some(round)
    }

    /// The next episode to begin: the first in work order whose cell allows
    /// it. A learning cell begins no episode of a new batch while episodes of
    /// the previous batch still run (`learning.rs`), so what an episode learns
    /// from never depends on how many run at once.
    fn next_episode(&mut self) -> Option<(u32, u32)> {
        while self.first_open < self.cell_order.len()
            && self.queues[self.cell_order[self.first_open] as usize].is_empty()
        {
            self.first_open += 1;
        }
        for k in self.first_open..self.cell_order.len() {
            let cell = self.cell_order[k];
            let Some(episode) = self.queues[cell as usize].clone().next() else { continue };
            let scenario = &self.cells[cell as usize];
            let batch = scenario.learning_batch(episode).unwrap_or(0);
            let (running, running_batch) = &mut self.running[cell as usize];
            if *running > 0 && *running_batch != batch {
                continue;
            }
            *running += 1;
            *running_batch = batch;
            self.queues[cell as usize].start += 1;
            return Some((cell, episode));
        }
        None
    }

    /// The running slot's next grant, without the federates lost by then;
    /// `None` when the episode is over.
    fn advance_slot(&mut self, s: usize, round: &mut Round) -> Result<Option<Grant>, CampaignError> {
        loop {
            let Slot::Running { cell, episode, tk, finished, .. } = &mut self.slots[s] else { return Ok(None) };
            let (cell, episode, finished) = (*cell, *episode, *finished);
            let Some(g) = tk.next_grant() else { return Ok(None) };
            let limit = self.cells[cell as usize].max_sim_time_us;
            if !crate::time::representable(g.at.us) || g.at.micro == u32::MAX {
                let why = if g.at.micro == u32::MAX {
                    "more than 2^32 microsteps at one instant: a loop that takes no time"
                } else {
                    "beyond 2^53 µs"
                };
                return Err(CampaignError::Unrepresentable { cell, episode, at: g.at, why });
            }
            if g.at.us > limit {
                return Err(CampaignError::Exceeded {
                    cell,
                    episode,
                    limit_s: crate::time::us_to_secs(limit),
                    at: g.at,
                });
            }
            // A vehicle lost by now is dropped (and reported) at its loss time,
            // whether or not it had anything due.
            let mut woken = g.woken;
            if !self.cells[cell as usize].losses.is_empty() {
                for k in 0..self.n_feds {
                    let id = FedId(k as u16);
                    if self.lost(cell, episode, id, g.at.us, finished) {
                        let at = match Role::of(id) {
                            Role::Auv(a) => self.cells[cell as usize].lost_at(episode, a).unwrap_or(g.at.us),
                            _ => g.at.us,
                        };
                        self.declare_lost(round, cell, episode, id, at)?;
                        woken.remove(id);
                        if let Slot::Running { tk, .. } = &mut self.slots[s] {
                            tk.forget(id);
                        }
                    }
                }
            }
            if woken.is_empty() {
                continue;
            }
            let until = self.chain_bound(cell, episode, finished, &g, woken);
            if let Slot::Running { granted, round_at, until: u, .. } = &mut self.slots[s] {
                *granted = g.at;
                *round_at = g.at;
                *u = until;
            }
            self.instants_granted += 1;
            return Ok(Some(Grant { at: g.at, woken, others: until }));
        }
    }

    /// How far a grant at `g.at` may reach (exclusive): with one federate
    /// woken, up to the earliest instant anything else has due, the
    /// episode's time limit and the next loss the fault plan has in store
    /// (each of those ends a chain where a grant would have stopped);
    /// otherwise `g.at` alone. The rule and its argument: docs/PROTOCOL.md §3.
    fn chain_bound(&self, cell: u32, episode: u32, finished: FedSet, g: &Grant, woken: FedSet) -> Instant {
        if !self.chains || woken.len() != 1 {
            return g.at.next_micro();
        }
        let scenario = &self.cells[cell as usize];
        let limit = Instant::new(scenario.max_sim_time_us.saturating_add(1), 0);
        let mut until = g.others.min(limit);
        if !scenario.losses.is_empty() {
            for k in 0..self.n_feds {
                let id = FedId(k as u16);
                if let Role::Auv(a) = Role::of(id) {
                    if !finished.contains(id) {
                        if let Some(t) = scenario.lost_at(episode, a).filter(|t| *t > g.at.us) {
                            until = until.min(Instant::new(t, 0));
                        }
                    }
                }
            }
        }
        until.max(g.at.next_micro())
    }

    /// The (cell, episode) a slot is running, if any.
    #[inline]
    pub fn slot_of(&self, slot: u16) -> Option<(u32, u32)> {
        match self.slots.get(slot as usize) {
            Some(Slot::Running { cell, episode, .. }) => Some((*cell, *episode)),
            _ => None,
        }
    }

    /// Hints the CPU to load `slot`'s state before its report is taken
    /// ([`crate::prefetch`]); no effect on any result.
    #[inline]
    pub fn prefetch(&self, slot: u16, stage: crate::prefetch::Stage) {
        match (stage, self.slots.get(slot as usize)) {
            (crate::prefetch::Stage::Record, _) => {
                crate::prefetch::lines(self.slots.as_ptr().wrapping_add(slot as usize), SLOT_LINES)
            }
            (crate::prefetch::Stage::Contents, Some(Slot::Running { tk, .. })) => {
                let bytes = std::mem::size_of_val(tk.due.as_slice());
                crate::prefetch::lines(tk.due.as_ptr(), bytes.div_ceil(64).min(16))
            }
            _ => {}
        }
    }

    /// The instants a report for `slot` may name in the current round:
    /// from the round's grant to its chain bound (exclusive).
    #[inline]
    pub fn window(&self, slot: u16) -> Option<(Instant, Instant)> {
        match self.slots.get(slot as usize) {
            Some(Slot::Running { round_at, until, .. }) => Some((*round_at, *until)),
            _ => None,
        }
    }

    /// Records a federate's report for a slot granted in the current round
    /// (a federate's reports for one slot in the order it made them).
    /// What a federate that handed the slot over sent is not mail for the
    /// clock: its receivers handled it and report themselves.
    #[inline]
    pub fn report(&mut self, fed: FedId, r: &Report) {
        if let Some(Slot::Running { tk, granted, rejoin, finished, .. }) = self.slots.get_mut(r.slot as usize) {
            let sent_to = if r.handed_off { FedSet::EMPTY } else { r.sent_to };
            tk.report(fed, r.at, r.has_next.then_some(r.next), sent_to);
            *granted = (*granted).max(r.at);
            self.handoffs += if r.handed_off { r.sent_to.len() as u64 } else { 0 };
            if r.restart {
                rejoin.insert(fed);
            }
            if r.finished {
                finished.insert(fed);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grants_the_least_due_instant_to_exactly_its_federates() {
        let mut tk = TimeKeeper::new(4);
        tk.report(FedId(0), Instant::ZERO, Some(Instant::new(10, 0)), FedSet::EMPTY);
        tk.report(FedId(1), Instant::ZERO, Some(Instant::new(5, 0)), FedSet::of([FedId(2)]));
        tk.report(FedId(3), Instant::ZERO, Some(Instant::new(5, 0)), FedSet::EMPTY);
        let g = tk.next_grant().unwrap();
        assert_eq!(g, Grant { at: Instant::new(0, 1), woken: FedSet::of([FedId(2)]), others: Instant::new(5, 0) });
        tk.report(FedId(2), g.at, None, FedSet::EMPTY);
        let g = tk.next_grant().unwrap();
        assert_eq!(
            g,
            Grant { at: Instant::new(5, 0), woken: FedSet::of([FedId(1), FedId(3)]), others: Instant::new(10, 0) }
        );
        tk.report(FedId(1), g.at, None, FedSet::EMPTY);
        tk.report(FedId(3), g.at, None, FedSet::EMPTY);
        assert_eq!(tk.next_grant().unwrap().at, Instant::new(10, 0));
        tk.report(FedId(0), Instant::new(10, 0), None, FedSet::EMPTY);
        assert_eq!(tk.next_grant(), None);
    }

    /// A report with nothing further to do.
    fn done(slot: u16) -> Report {
        Report {
            slot,
            has_next: false,
            next: Instant::ZERO,
            at: Instant::ZERO,
            sent_to: FedSet::EMPTY,
            handed_off: false,
            handoff_until: Instant::ZERO,
            restart: false,
            finished: false,
        }
    }

    #[test]
    fn scheduler_keeps_k_episodes_in_flight_and_refills_slots() {
        // Two federates; federate 0 has one timer at 5 s in every episode.
        let work = vec![(0, 0..3)];
        let cell = Arc::new(Scenario::default_mission());
        let mut sch = Scheduler::new(2, 2, work, vec![cell]);
        let r = sch.next_round().unwrap().unwrap();
        assert_eq!(r.entries[0].len(), 2, "two episodes begin at once");
        for e in &r.entries[0] {
            sch.report(FedId(0), &Report { slot: e.slot, has_next: true, next: Instant::new(5, 0), ..done(e.slot) });
        }
        for e in &r.entries[1] {
            sch.report(FedId(1), &done(e.slot));
        }
        let r = sch.next_round().unwrap().unwrap();
        assert_eq!(r.entries[0].len(), 2, "both slots advance in one round");
        assert!(r.entries[1].is_empty(), "only federates with work are woken");
        for e in &r.entries[0] {
            sch.report(FedId(0), &done(e.slot));
        }
        let r = sch.next_round().unwrap().unwrap();
        assert_eq!(r.finished, vec![(0, 0), (0, 1)]);
        // Slot 0 ends episode 0 and begins episode 2 in the same round.
        let kinds: Vec<GrantKind> = r.entries[1].iter().map(|e| e.kind).collect();
        assert_eq!(kinds, vec![GrantKind::End, GrantKind::Begin { cell: 0, episode: 2 }, GrantKind::End]);
    }
}
