//! The sans-IO federate interface: (granted time, inbound messages) →
//! (outbound messages, next event time). No I/O and no OS time inside; the
//! transports (in-process, iceoryx2) drive federates through this trait only.

use crate::ids::FedId;
use crate::msg::{Body, Envelope, OrderKind};
use crate::plan::Partners;
use crate::stats::FedStats;
use crate::time::Instant;
use serde::{Deserialize, Serialize};

/// One line of the event trace.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceEvent {
    /// The campaign's cell.
    pub cell: u32,
    /// The episode's index within the cell.
    pub episode: u32,
    /// Simulated time, µs.
    pub t_us: i64,
    /// The microstep within `t_us`.
    pub micro: u32,
    /// The federate that traced it.
    pub fed: FedId,
    /// That federate's trace counter within the episode: the last tie-break.
    pub seq: u32,
    /// The event's kind, a fixed word (`surfaced`, `linked`, …).
    pub event: String,
    /// Words for people; readers of the trace read [`Facts`], never this.
    pub detail: String,
    /// What the event names, as values: the tap, the explorer and the
    /// Python SDK read these. Not a column of `trace.jsonl` (its lines, and
    /// so the trace hash, are the text alone); kept in part files.
    #[serde(default, skip_serializing_if = "Facts::is_empty")]
    pub facts: Facts,
}

/// The values a trace event names beside its text, so that no reader
/// parses words: only the federate that traces an event formats its
/// numbers into text, and only for people.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Facts {
    /// The place the event names: where the vehicle is (surfaced, a failed
    /// rationale, a crash, a rejoin, the end) or where it is sent (a GOTO,
    /// a YOYO, a planner's go order).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<[f64; 2]>,
    /// The vehicles the event names besides its federate: a listen's
    /// partners, a link's whole group, a reply's receiver.
    #[serde(default, skip_serializing_if = "Partners::is_empty")]
    pub vehicles: Partners,
    /// The planner's order an event carries (its reply, the AUV's orders).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub order: Option<OrderKind>,
}

impl Facts {
    /// An event that names nothing.
    pub const NONE: Facts = Facts { point: None, vehicles: Partners::NONE, order: None };

    /// An event at, or to, a place.
    pub fn at(point: impl Into<[f64; 2]>) -> Facts {
        Facts { point: Some(point.into()), ..Facts::NONE }
    }

    /// An event naming vehicles.
    pub fn naming(vehicles: Partners) -> Facts {
        Facts { vehicles, ..Facts::NONE }
    }

    /// Whether it names nothing (then it is not written).
    pub fn is_empty(&self) -> bool {
        *self == Facts::NONE
    }
}

impl TraceEvent {
    /// The merge order of traces from many federates: deterministic, and the
    /// same as the order in which the events were caused.
    pub fn order_key(&self) -> (u32, u32, i64, u32, FedId, u32) {
        (self.cell, self.episode, self.t_us, self.micro, self.fed, self.seq)
    }
}

/// What a federate emits while handling one grant.
#[derive(Debug)]
pub struct Outbox {
    /// The instant being handled (set by the host before each call):
    /// messages are sent, and events traced, at it.
    pub now: Instant,
    /// The federate that owns it.
    pub me: FedId,
    /// The episode slot it serves.
    pub slot: u16,
    /// The cell of the episode in the slot.
    pub cell: u32,
    /// The episode in the slot, within its cell.
    pub episode: u32,
    /// Messages sent; the host takes them after each call.
    pub messages: Vec<Envelope>,
    /// Trace events (traced episodes only).
    pub trace: Vec<TraceEvent>,
    /// Vehicle track points (traced episodes only; `tracks.rs`).
    pub tracks: Vec<crate::tracks::TrackPoint>,
    /// Whether this episode is traced: off, trace and track calls record nothing.
    pub tracing: bool,
    /// Set by a federate whose process must now be replaced by a fresh one
    /// (the fault plan's `restart`); the host passes it on in its report.
    pub restart: bool,
    /// Set by a federate that received what the protocol does not allow in
    /// its state (a message it does not expect): the host fails the run
    /// naming the sender, on both transports (docs/PROTOCOL.md §5).
    pub violation: Option<String>,
    seq: u32,
    trace_seq: u32,
    track_seq: u32,
}

impl Outbox {
    /// An empty outbox for federate `me` in `slot`, at time zero.
    pub fn new(me: FedId, slot: u16, tracing: bool) -> Self {
        Outbox {
            now: Instant::ZERO,
            me,
            slot,
            cell: 0,
            episode: 0,
            messages: Vec::new(),
            trace: Vec::new(),
            tracks: Vec::new(),
            tracing,
            restart: false,
            violation: None,
            seq: 0,
            trace_seq: 0,
            track_seq: 0,
        }
    }

    /// Starts a fresh episode: counters restart so numbering never depends on history.
    pub fn begin_episode(&mut self, cell: u32, episode: u32) {
        self.cell = cell;
        self.episode = episode;
        self.now = Instant::ZERO;
        self.seq = 0;
        self.trace_seq = 0;
        self.track_seq = 0;
    }

    /// Sends `body` to `to` at `now`; it is delivered at the next microstep.
    pub fn send(&mut self, to: FedId, body: Body) {
        self.messages.push(Envelope {
            slot: self.slot,
            episode: self.episode,
            from: self.me,
            to,
            sent: self.now,
            seq: self.seq,
            body,
        });
        self.seq += 1;
    }

    /// Records a protocol violation (the first one counts): the host ends
    /// the run with it after this entry.
    pub fn violation(&mut self, why: impl FnOnce() -> String) {
        if self.violation.is_none() {
            self.violation = Some(why());
        }
    }

    /// Records a trace event; the detail is only formatted when tracing is on.
    pub fn trace(&mut self, event: &'static str, detail: impl FnOnce() -> String) {
        self.trace_with(event, || (Facts::NONE, detail()))
    }

    /// Records a trace event with the values it names (only when tracing
    /// is on, like [`Outbox::trace`]).
    pub fn trace_with(&mut self, event: &'static str, what: impl FnOnce() -> (Facts, String)) {
        if !self.tracing {
            return;
        }
        let (facts, detail) = what();
        self.trace.push(TraceEvent {
            cell: self.cell,
            episode: self.episode,
            t_us: self.now.us,
            micro: self.now.micro,
            fed: self.me,
            seq: self.trace_seq,
            event: event.to_string(),
            detail,
            facts,
        });
        self.trace_seq += 1;
    }

    /// Records a vehicle track point (like the trace, only when tracing is on).
    pub fn track(&mut self, track: impl FnOnce() -> crate::tracks::Track) {
        if !self.tracing {
            return;
        }
        self.tracks.push(crate::tracks::TrackPoint {
            cell: self.cell,
            episode: self.episode,
            t_us: self.now.us,
            micro: self.now.micro,
            seq: self.track_seq,
            track: track(),
        });
        self.track_seq += 1;
    }
}

/// Why a fresh process could not take up its durable log
/// ([`Federate::restore`]); the host fails the run with it rather than start
/// from nothing and report wrong statistics.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RestoreError {
    /// The log is not what this federate writes (another version, or
    /// another role's).
    #[error("its durable log cannot be read: {0}")]
    Unreadable(serde_json::Error),
}

/// A federate: a deterministic state machine advanced by the clock.
pub trait Federate {
    /// Resets all state for a new episode, at time zero; may send messages.
    fn begin_episode(&mut self, episode: u32, out: &mut Outbox);

    /// Handles everything due at `out.now`: the inbound messages (sorted by
    /// [`Envelope::order_key`]) and the federate's own timer if it is due.
    fn advance(&mut self, inbox: &[Envelope], out: &mut Outbox);

    /// Starts a fresh instance in the middle of `episode` at `out.now`: its
    /// process was restarted by the fault plan. By default, like a new episode.
    fn rejoin(&mut self, episode: u32, out: &mut Outbox) {
        self.begin_episode(episode, out);
    }

    /// What survives a crash of this federate's process (the fault plan's
    /// `restart` of the ocean, the planner or a gate): its durable log, taken
    /// by the host at the crash and handed to the fresh process's
    /// [`Federate::restore`] before [`Federate::rejoin`].
    fn durable_log(&self) -> Option<serde_json::Value> {
        None
    }

    /// A fresh process's durable log (see [`Federate::durable_log`]). A log
    /// it cannot read is an error (why, in a sentence): starting from
    /// nothing instead would silently give wrong statistics.
    fn restore(&mut self, _log: serde_json::Value) -> Result<(), RestoreError> {
        Ok(())
    }

    /// The learned cost table this episode sees (AUVs with `learned` costs;
    /// handed in before `begin_episode`).
    fn set_costs(&mut self, _table: std::sync::Arc<crate::learning::CostTable>) {}

    /// What the federate learned in the episode, taken once it has ended.
    fn take_experience(&mut self) -> Vec<crate::learning::Experience> {
        Vec::new()
    }

    /// The federate's own next event (timer), if any.
    fn next_event(&self) -> Option<Instant>;

    /// Whether it has finished its part of the episode (an AUV at END): a
    /// loss the fault plan schedules after that no longer takes effect in
    /// this episode (docs/FAULTS.md).
    fn finished(&self) -> bool {
        false
    }

    /// The episode's statistics, once it has ended.
    fn episode_stats(&self) -> FedStats;
}
