//! The instances of one federate role, one per episode slot, and how a grant
//! entry is applied to them. Both transports use this, so a federate is
//! driven the same way in process and over iceoryx2.

use crate::campaign::Campaign;
use crate::clock::{FedSet, GrantEntry, GrantKind, Report};
use crate::federate::{Federate, Outbox, TraceEvent};
use crate::federates;
use crate::ids::{FedId, Role};
use crate::learning::{CellLearner, CostTable};
use crate::msg::Envelope;
use crate::prefetch::Stage;
use crate::scenario::Scenario;
use crate::stats::FedStats;
use std::sync::Arc;

/// Builds the federate that plays a role in a cell's scenario. It is called
/// when a slot begins an episode of another cell than its last one, and for a
/// rejoin: never per message. [`RoleHost::new`] uses [`federates::build`], the
/// built-ins; [`RoleHost::with_factory`] takes a federate written elsewhere
/// (examples/rust-federate).
pub type Factory = Box<dyn Fn(Role, Arc<Scenario>) -> Box<dyn Federate>>;

/// A finished episode as one federate saw it.
#[derive(Debug)]
pub struct Finished {
    /// The campaign cell.
    pub cell: u32,
    /// The episode within the cell.
    pub episode: u32,
    /// The federate's statistics for the episode.
    pub stats: FedStats,
    /// Its trace events (in traced episodes).
    pub trace: Vec<TraceEvent>,
    /// Its vehicle track points (an AUV's, in traced episodes).
    pub tracks: Vec<crate::tracks::TrackPoint>,
    /// The episode failed (`Abandon`): only its trace so far counts.
    pub abandoned: bool,
}

/// What applying a grant entry produced.
#[derive(Debug)]
pub enum Applied {
    /// The report owed to the clock (for `Begin` and `Advance`).
    Reported(Report),
    /// The episode's results (for `End`).
    Finished(Finished),
    /// A fresh process could not take over the slot (`Rejoin`): its
    /// durable log cannot be read; or the federate received a message the
    /// protocol does not allow in its state. The run fails, naming why
    /// (for a violation, the sender).
    Failed(String),
}

struct Instance {
    cell: u32,
    fed: Box<dyn Federate>,
    outbox: Outbox,
    /// Trace events and track points of the episode already handed to the live tap.
    tapped: (usize, usize),
}

/// Cache lines of one slot's record.
const INSTANCE_LINES: usize = std::mem::size_of::<Option<Instance>>().div_ceil(64);

/// The instances of one federate role, one per episode slot, and what a restart hands on.
pub struct RoleHost {
    role: Role,
    campaign: Arc<Campaign>,
    factory: Factory,
    slots: Vec<Option<Instance>>,
    /// Per cell with `learned` costs: this AUV's learner (shared by its slots).
    learners: std::collections::BTreeMap<u32, CellLearner>,
    /// Per slot: the durable log of a federate whose process crashed (the
    /// fault plan's restart), for the fresh one (over iceoryx2 it travels in
    /// a file of the run folder: `auvsim-ipc` `parts.rs`).
    durable: std::collections::BTreeMap<u16, serde_json::Value>,
}

/// What survives a restarted process (see [`RoleHost::durable_state`]).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct DurableState {
    /// Durable logs of crashed federates, by slot.
    pub logs: std::collections::BTreeMap<u16, serde_json::Value>,
    /// Per cell with `learned` costs: the AUV's learner.
    pub learners: std::collections::BTreeMap<u32, CellLearner>,
}

impl RoleHost {
    /// The host of a built-in federate ([`federates::build`]).
    pub fn new(role: Role, campaign: Arc<Campaign>) -> Self {
        // A function item is zero-sized: boxing it allocates nothing.
        Self::with_factory(role, campaign, Box::new(federates::build))
    }

    /// The host of the federates `factory` builds (one per slot and cell).
    pub fn with_factory(role: Role, campaign: Arc<Campaign>, factory: Factory) -> Self {
        RoleHost {
            role,
            campaign,
            factory,
            slots: Vec::new(),
            learners: Default::default(),
            durable: Default::default(),
        }
    }

    /// This AUV's learner for a cell with `learned` costs.
    fn learner(&mut self, cell: u32) -> Option<&mut CellLearner> {
        let Role::Auv(auv) = self.role else { return None };
        let scenario = &self.campaign.cell(cell).scenario;
        scenario.learning_batch(0)?;
        let start = scenario.learning.start.get(&auv).cloned().unwrap_or_default();
        Some(self.learners.entry(cell).or_insert_with(|| CellLearner::new(start)))
    }

    /// What this process leaves on disk when the fault plan restarts one of
    /// its federates: the durable logs of crashed federates by slot, and the
    /// learners of `learned` costs (over iceoryx2 the fresh process reads it
    /// back with [`RoleHost::set_durable_state`]; in process the host
    /// simply lives on).
    pub fn durable_state(&self) -> DurableState {
        DurableState { logs: self.durable.clone(), learners: self.learners.clone() }
    }

    /// Hands a fresh process what its predecessor left on disk.
    pub fn set_durable_state(&mut self, state: DurableState) {
        self.durable = state.logs;
        self.learners = state.learners;
    }

    /// The learned tables, every finished episode applied (for `learned.json`).
    pub fn learned_tables(&mut self) -> std::collections::BTreeMap<u32, CostTable> {
        self.learners.iter_mut().map(|(cell, l)| (*cell, l.final_table())).collect()
    }

    /// The trace events and track points of `slot` recorded since the last
    /// call (for the live tap, which sees them round by round; the trace
    /// itself is handed over whole when the episode ends).
    pub fn untapped(&mut self, slot: u16) -> (&[TraceEvent], &[crate::tracks::TrackPoint]) {
        match self.slots.get_mut(slot as usize) {
            Some(Some(inst)) => {
                let o = &inst.outbox;
                let from = (inst.tapped.0.min(o.trace.len()), inst.tapped.1.min(o.tracks.len()));
                inst.tapped = (o.trace.len(), o.tracks.len());
                (&o.trace[from.0..], &o.tracks[from.1..])
            }
            _ => (&[], &[]),
        }
    }

    /// Hints the CPU to load `slot`'s record (stage 1: address arithmetic
    /// only, no load) or, a few entries later, what the record points at:
    /// the federate and its outbox's message buffer (stage 2). See
    /// [`crate::prefetch`]; no effect on any result.
    #[inline]
    pub fn prefetch(&self, slot: u16, stage: Stage) {
        match stage {
            Stage::Record => crate::prefetch::lines(self.slots.as_ptr().wrapping_add(slot as usize), INSTANCE_LINES),
            Stage::Contents => {
                if let Some(Some(inst)) = self.slots.get(slot as usize) {
                    let fed: &dyn Federate = &*inst.fed;
                    let lines = std::mem::size_of_val(fed).div_ceil(64).min(16);
                    crate::prefetch::lines(fed as *const dyn Federate, lines);
                    crate::prefetch::lines(inst.outbox.messages.as_ptr(), 2);
                }
            }
        }
    }

    /// Applies one entry. `inbound` are this slot's messages due now, sorted by
    /// [`Envelope::order_key`]; what the federate sends is appended to `sent`.
    /// Returns the report owed to the clock, or the finished episode for `End`.
    pub fn apply(&mut self, entry: &GrantEntry, inbound: &[Envelope], sent: &mut Vec<Envelope>) -> Applied {
        let s = entry.slot as usize;
        if self.slots.len() <= s {
            self.slots.resize_with(s + 1, || None);
        }
        if let GrantKind::Begin { cell, .. } | GrantKind::Rejoin { cell, .. } = entry.kind {
            if cell as usize >= self.campaign.cells.len() {
                return Applied::Failed(format!(
                    "{}: slot {}: granted cell {cell}, but the campaign has {} cells",
                    self.role,
                    entry.slot,
                    self.campaign.cells.len()
                ));
            }
        }
        match entry.kind {
            GrantKind::Begin { cell, episode } => self.begin(entry, cell, episode),
            GrantKind::Rejoin { cell, episode } => {
                if let Err(why) = self.rejoin(entry, cell, episode) {
                    return Applied::Failed(why);
                }
            }
            _ => {}
        }
        // A grant (or a hand-over, or a record replayed) for a slot no BEGIN
        // started is a named failure, not a panic of the process.
        let Some(inst) = self.slots[s].as_mut() else {
            return Applied::Failed(format!(
                "{}: slot {} was granted before any BEGIN started it",
                self.role, entry.slot
            ));
        };
        match entry.kind {
            GrantKind::Begin { .. } | GrantKind::Rejoin { .. } => {}
            GrantKind::Advance => {
                let scenario = &self.campaign.cell(inst.cell).scenario;
                if let Err(why) = inst.advance(scenario, entry, inbound) {
                    return Applied::Failed(format!("{}: {why}", self.role));
                }
            }
            GrantKind::End => return self.end(s),
            GrantKind::Abandon => return Applied::Finished(inst.finished(FedStats::Idle, true)),
        }
        self.report(entry, sent)
    }

    /// `Begin`: the slot's instance (kept when it played the same cell
    /// before), its learned costs, and the start of its episode.
    fn begin(&mut self, entry: &GrantEntry, cell: u32, episode: u32) {
        let s = entry.slot as usize;
        let me = self.role.id();
        let scenario = &self.campaign.cell(cell).scenario;
        let traced = scenario.traces(episode);
        let reuse = matches!(&self.slots[s], Some(i) if i.cell == cell);
        if !reuse {
            self.slots[s] = Some(Instance {
                cell,
                fed: (self.factory)(self.role, scenario.clone()),
                outbox: Outbox::new(me, entry.slot, scenario.trace),
                tapped: (0, 0),
            });
        }
        let batch = scenario.learning.exploration.batch;
        let table = self.learner(cell).map(|l| l.table_for(episode, batch));
        let inst = self.slots[s].as_mut().expect("just made");
        if let Some(t) = table {
            inst.fed.set_costs(t);
        }
        inst.outbox.begin_episode(cell, episode);
        inst.tapped = (0, 0);
        inst.outbox.tracing = traced;
        inst.fed.begin_episode(episode, &mut inst.outbox);
    }

    /// `Rejoin`: a fresh instance, as a fresh process has: what the old one
    /// held (its trace of the episode included) died with it; it takes back
    /// the learned table and the durable log the crashed process left.
    fn rejoin(&mut self, entry: &GrantEntry, cell: u32, episode: u32) -> Result<(), String> {
        let scenario = &self.campaign.cell(cell).scenario;
        let mut inst = Instance {
            cell,
            fed: (self.factory)(self.role, scenario.clone()),
            outbox: Outbox::new(self.role.id(), entry.slot, scenario.trace),
            tapped: (0, 0),
        };
        inst.outbox.begin_episode(cell, episode);
        inst.outbox.tracing = scenario.traces(episode);
        inst.outbox.now = entry.at;
        // The learned table the crashed process had (the host's
        // learners are durable): the fresh one sorts by it too.
        let batch = scenario.learning.exploration.batch;
        if let Some(t) = self.learner(cell).map(|l| l.table_for(episode, batch)) {
            inst.fed.set_costs(t);
        }
        if let Some(log) = self.durable.remove(&entry.slot) {
            if let Err(why) = inst.fed.restore(log) {
                return Err(format!("{}: slot {}: {why}", self.role, entry.slot));
            }
        }
        inst.fed.rejoin(episode, &mut inst.outbox);
        self.slots[entry.slot as usize] = Some(inst);
        Ok(())
    }

    /// `End` of slot `s`: its experience to the cell's learner, its
    /// statistics, trace and tracks to the caller.
    fn end(&mut self, s: usize) -> Applied {
        let inst = self.slots[s].as_mut().expect("a slot is begun before it is used");
        let (cell, episode) = (inst.cell, inst.outbox.episode);
        let experience = inst.fed.take_experience();
        if let Some(l) = self.learner(cell) {
            l.finished(episode, experience);
        }
        let inst = self.slots[s].as_mut().expect("a slot is begun before it is used");
        let stats = inst.fed.episode_stats();
        Applied::Finished(inst.finished(stats, false))
    }

    /// The report owed for an entry the federate handled: a violation it
    /// raised, or what it sent, when it next has an event, and the bound it
    /// may hand over.
    fn report(&mut self, entry: &GrantEntry, sent: &mut Vec<Envelope>) -> Applied {
        let inst = self.slots[entry.slot as usize].as_mut().expect("a slot is begun before it is used");
        if let Some(why) = inst.outbox.violation.take() {
            return Applied::Failed(format!(
                "{}: cell {} episode {}: {why}",
                self.role, inst.cell, inst.outbox.episode
            ));
        }
        drop_unreachable(&self.campaign.cell(inst.cell).scenario, &mut inst.outbox);
        let restart = std::mem::take(&mut inst.outbox.restart);
        if restart {
            if let Some(log) = inst.fed.durable_log() {
                self.durable.insert(entry.slot, log);
            }
        }
        let sent_to = FedSet::of(inst.outbox.messages.iter().map(|m| m.to));
        sent.append(&mut inst.outbox.messages);
        let next = inst.fed.next_event();
        let at = inst.outbox.now.max(entry.at);
        let handoff = match restart || !entry.hand_over {
            false => crate::chain::handoff_bound(at, entry.until, next, sent_to),
            true => None,
        };
        Applied::Reported(Report {
            slot: entry.slot,
            has_next: next.is_some(),
            next: next.unwrap_or_default(),
            at,
            sent_to,
            handed_off: handoff.is_some(),
            handoff_until: handoff.unwrap_or_default(),
            restart,
            finished: inst.fed.finished(),
        })
    }
}

impl Instance {
    /// `Advance` to the entry's instant with its messages, then on through
    /// the federate's own timers while it sends nothing, within the entry's
    /// bound (a chain, `chain.rs`).
    fn advance(&mut self, scenario: &Scenario, entry: &GrantEntry, inbound: &[Envelope]) -> Result<(), String> {
        // Never granted: a slot's time goes forward only. A hand-over
        // whose bound reached past its sender's own next event could
        // make it go back (docs/PROTOCOL.md §3); named, not absorbed.
        if entry.at < self.outbox.now {
            return Err(format!(
                "cell {} episode {}: granted {} after it had handled {} (simulated time went back)",
                self.cell, self.outbox.episode, entry.at, self.outbox.now
            ));
        }
        self.outbox.now = entry.at;
        self.fed.advance(inbound, &mut self.outbox);
        loop {
            drop_unreachable(scenario, &mut self.outbox);
            if self.outbox.violation.is_some() || self.outbox.restart || !self.outbox.messages.is_empty() {
                break;
            }
            match self.fed.next_event() {
                Some(t) if crate::chain::may_continue(t, entry.until) => {
                    self.outbox.now = t;
                    self.fed.advance(&[], &mut self.outbox);
                }
                _ => break,
            }
        }
        Ok(())
    }

    /// The episode this instance played, handed over: `stats`, and the trace
    /// and tracks it gathered.
    fn finished(&mut self, stats: FedStats, abandoned: bool) -> Finished {
        Finished {
            cell: self.cell,
            episode: self.outbox.episode,
            stats,
            trace: std::mem::take(&mut self.outbox.trace),
            tracks: std::mem::take(&mut self.outbox.tracks),
            abandoned,
        }
    }
}

/// Nothing reaches a vehicle lost by the fault plan (its process is gone),
/// nor one at the instant its process is restarted.
fn drop_unreachable(scenario: &Scenario, outbox: &mut Outbox) {
    if scenario.has_process_deaths() && !outbox.messages.is_empty() {
        let (episode, now) = (outbox.episode, outbox.now);
        outbox.messages.retain(|m| match Role::of(m.to) {
            Role::Auv(a) => scenario.reaches(episode, a, now),
            role => scenario.reaches_process(episode, role, now),
        });
    }
}

/// The entries a report hands over (`chain.rs`): one per receiver, for the
/// instant after the report's, in the same round.
pub fn handoffs(r: &Report) -> impl Iterator<Item = (FedId, GrantEntry)> + '_ {
    let entry = GrantEntry {
        slot: r.slot,
        at: r.at.next_micro(),
        kind: GrantKind::Advance,
        until: r.handoff_until,
        hand_over: true,
    };
    (if r.handed_off { r.sent_to } else { crate::fedset::FedSet::EMPTY }).iter().map(move |to| (to, entry))
}

/// Messages a federate has received but not yet handled, by slot.
///
/// A message is handled at the grant of its slot that reaches its delivery
/// instant (`sent` + one microstep). Messages sent during the current round
/// can arrive while the receiver is still working on it; they wait here for
/// their own instant, so arrival timing never matters.
#[derive(Debug, Default)]
pub struct Mailbox {
    /// Per slot (slots are dense, `0..K`): what waits for it. The vectors
    /// keep their capacity, so a message costs no allocation once a slot's
    /// list has grown.
    pending: Vec<Vec<Envelope>>,
}

impl Mailbox {
    /// Inlined: the in-process engine calls it for every message, across
    /// crates (a plain call copied each `Envelope` twice: +1.3 % instructions).
    #[inline]
    pub fn put(&mut self, m: Envelope) {
        let s = m.slot as usize;
        if self.pending.len() <= s {
            self.pending.resize_with(s + 1, Vec::new);
        }
        self.pending[s].push(m);
    }

    /// Like [`RoleHost::prefetch`], for the messages waiting for `slot`.
    #[inline]
    pub fn prefetch(&self, slot: u16, stage: Stage) {
        match stage {
            Stage::Record => crate::prefetch::lines(self.pending.as_ptr().wrapping_add(slot as usize), 1),
            Stage::Contents => {
                if let Some(list) = self.pending.get(slot as usize) {
                    let bytes = list.len() * std::mem::size_of::<Envelope>();
                    crate::prefetch::lines(list.as_ptr(), bytes.div_ceil(64).min(8));
                }
            }
        }
    }

    /// The messages of `slot` due by `at`, in delivery order.
    pub fn take_due(&mut self, slot: u16, at: crate::time::Instant) -> Vec<Envelope> {
        let mut due = Vec::new();
        self.take_due_into(slot, at, &mut due);
        due
    }

    /// [`Mailbox::take_due`] into `due` (cleared first), so the caller can
    /// reuse one buffer for every entry: no allocation per entry.
    #[inline]
    pub fn take_due_into(&mut self, slot: u16, at: crate::time::Instant, due: &mut Vec<Envelope>) {
        due.clear();
        let Some(list) = self.pending.get_mut(slot as usize) else { return };
        if list.is_empty() {
            return;
        }
        if list.iter().all(|m| m.delivery() <= at) {
            // The usual case: everything waiting for the slot is due now.
            // The buffers trade places: nothing is copied or allocated.
            std::mem::swap(list, due);
        } else {
            due.extend(list.extract_if(.., |m| m.delivery() <= at));
        }
        if due.len() > 1 {
            due.sort_by_key(Envelope::order_key);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::Instant;

    /// A message the AUV's state does not allow (a SURFACED it never asked
    /// for) is a typed failure naming the sender, not a trace line: the
    /// same on both transports.
    #[test]
    fn an_unexpected_message_fails_the_entry_naming_the_sender() {
        use crate::ids::FedId;
        use crate::msg::{Body, Pos};
        let campaign = Arc::new(Campaign::single(Arc::new(Scenario::default_mission())));
        let mut host = RoleHost::new(Role::Auv(1), campaign);
        let begin = GrantEntry::at(0, Instant::ZERO, GrantKind::Begin { cell: 0, episode: 0 });
        assert!(matches!(host.apply(&begin, &[], &mut Vec::new()), Applied::Reported(_)));
        let m = Envelope {
            slot: 0,
            episode: 0,
            from: FedId(0),
            to: Role::Auv(1).id(),
            sent: Instant::new(1, 0),
            seq: 0,
            body: Body::Surfaced { position: Pos { x: 1.0, y: 3.0 } },
        };
        let advance = GrantEntry::at(0, Instant::new(1, 1), GrantKind::Advance);
        match host.apply(&advance, &[m], &mut Vec::new()) {
            Applied::Failed(why) => {
                assert!(why.contains("protocol violation by ocean") && why.contains("surfaced"), "{why}")
            }
            other => panic!("{other:?}"),
        }
    }

    /// A grant for a slot no BEGIN started, or for a cell the campaign does
    /// not have (a forged hand-over, a crafted record), fails the entry
    /// naming it instead of panicking the process.
    #[test]
    fn a_grant_for_an_unbegun_slot_or_a_missing_cell_fails_naming_it() {
        let campaign = Arc::new(Campaign::single(Arc::new(Scenario::default_mission())));
        let mut host = RoleHost::new(Role::Wifi, campaign);
        let advance = GrantEntry::at(5, Instant::new(1, 0), GrantKind::Advance);
        match host.apply(&advance, &[], &mut Vec::new()) {
            Applied::Failed(why) => assert!(why.contains("slot 5 was granted before any BEGIN"), "{why}"),
            other => panic!("{other:?}"),
        }
        let begin = GrantEntry::at(0, Instant::ZERO, GrantKind::Begin { cell: 7, episode: 0 });
        match host.apply(&begin, &[], &mut Vec::new()) {
            Applied::Failed(why) => assert!(why.contains("cell 7, but the campaign has 1 cells"), "{why}"),
            other => panic!("{other:?}"),
        }
    }

    /// A fresh process whose durable log cannot be read fails the run,
    /// naming the role and slot, instead of starting from nothing.
    #[test]
    fn an_unreadable_durable_log_fails_the_rejoin() {
        let campaign = Arc::new(Campaign::single(Arc::new(Scenario::default_mission())));
        for role in [Role::Ocean, Role::Planner, Role::Wifi, Role::Satellite] {
            let mut host = RoleHost::new(role, campaign.clone());
            let mut logs = std::collections::BTreeMap::new();
            logs.insert(0u16, serde_json::json!("not a log"));
            host.set_durable_state(DurableState { logs, learners: Default::default() });
            let entry = GrantEntry::at(0, Instant::new(1_000_000, 0), GrantKind::Rejoin { cell: 0, episode: 0 });
            match host.apply(&entry, &[], &mut Vec::new()) {
                Applied::Failed(why) => {
                    assert!(why.contains(&role.to_string()) && why.contains("durable log"), "{why}")
                }
                other => panic!("{role}: {other:?}"),
            }
        }
    }
}
