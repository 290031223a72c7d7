//! The satellite gate: a session of length S between an AUV and the planner.
//! The uplink reaches the planner at the session's start; the planner is asked
//! for its reply at the session's end, and the reply is forwarded at once.
//!
//! The fault plan's outages and drops act here: a call inside an outage
//! either waits for its end or fails after S; a dropped session fails after S
//! (seeded: the same seed drops the same sessions). A failed session reaches
//! no planner and answers `Failed`.
//!
//! A session's channel time is S, plus the time its line stays open after
//! that for the planner's answer: zero under MODEL.md, whose planner answers
//! at the session's end; a second call under `[readings] eq5_hold =
//! "satellite"` waits for its partner's report (docs/DECISIONS.md 61).

use crate::federate::{Federate, Outbox};
use crate::ids::{FedId, Role};
use crate::msg::{Body, Envelope, Order, Uplink};
use crate::rng::{stream, Purpose};
use crate::scenario::{OutageMode, Scenario};
use crate::stats::{FedStats, SatelliteStats};
use crate::time::{elapsed, later, Instant, Micros};
use rand::Rng;
use std::collections::BTreeMap;
use std::sync::Arc;

#[derive(Clone, Copy, Debug)]
enum Session {
    /// Called inside an outage (`wait`): opens at `start`.
    Waiting { start: Instant, uplink: Uplink },
    /// Open: the planner has the uplink; its reply is due at `end`.
    Open { end: Instant, uplink: Uplink },
    /// Will fail at `end`.
    Failing { end: Instant },
}

impl Session {
    fn due(&self) -> Instant {
        match *self {
            Session::Waiting { start, .. } => start,
            Session::Open { end, .. } | Session::Failing { end } => end,
        }
    }
}

/// The satellite federate: sessions between AUVs and the planner (module doc).
pub struct SatelliteGate {
    scenario: Arc<Scenario>,
    episode: u32,
    sessions: BTreeMap<u16, Session>,
    /// Calls per AUV in the episode: the counter of the drop stream.
    calls: BTreeMap<u16, u64>,
    /// Sessions whose end the planner was told of and has not answered yet:
    /// when, and the uplink (sent again to a restarted planner).
    unanswered: BTreeMap<u16, (Micros, Uplink)>,
    stats: SatelliteStats,
    crash: super::Crash,
}

/// What survives a crash of the satellite gate: its counters.
#[derive(serde::Serialize, serde::Deserialize)]
struct SatelliteLog {
    calls: BTreeMap<u16, u64>,
    stats: SatelliteStats,
}

impl SatelliteGate {
    /// The gate for `scenario`, before any episode.
    pub(crate) fn new(scenario: Arc<Scenario>) -> Self {
        SatelliteGate {
            scenario,
            episode: 0,
            sessions: BTreeMap::new(),
            calls: BTreeMap::new(),
            unanswered: BTreeMap::new(),
            stats: SatelliteStats::default(),
            crash: Default::default(),
        }
    }

    fn open(&mut self, auv: u16, uplink: Uplink, out: &mut Outbox) {
        let end_us = later(out.now.us, self.scenario.params.s_us());
        self.stats.busy_us = later(self.stats.busy_us, self.scenario.params.s_us());
        self.sessions.insert(auv, Session::Open { end: out.now.schedule(end_us), uplink });
        out.trace("session", || format!("auv:{auv} opens a session until {end_us} µs"));
        out.send(Role::Planner.id(), Body::Uplinked { uplink, session_end_us: end_us });
    }

    /// Nobody is left to answer a crashed AUV's session: it ends unanswered.
    fn crashed(&mut self, auv: u16, out: &mut Outbox) {
        self.unanswered.remove(&auv);
        if self.sessions.remove(&auv).is_some() {
            out.trace("session", || format!("auv:{auv} crashed; its session is dropped"));
        }
    }

    /// A restarted planner lost the uplinks it held: each open session's
    /// uplink is sent again, and each session waiting for its answer asks
    /// again (uplink, then its end).
    fn planner_restarted(&mut self, out: &mut Outbox) {
        for (auv, s) in &self.sessions {
            if let Session::Open { end, uplink } = s {
                out.send(Role::Planner.id(), Body::Uplinked { uplink: *uplink, session_end_us: end.us });
                out.trace("resend", || format!("auv:{auv}'s open session to the restarted planner"));
            }
        }
        for (auv, (end, uplink)) in &self.unanswered {
            out.send(Role::Planner.id(), Body::Uplinked { uplink: *uplink, session_end_us: *end });
            out.send(Role::Planner.id(), Body::SessionEnd { auv: *auv });
            out.trace("resend", || format!("auv:{auv}'s unanswered session to the restarted planner"));
        }
    }

    fn request(&mut self, auv: u16, uplink: Uplink, out: &mut Outbox) {
        self.stats.calls += 1;
        let k = self.calls.entry(auv).or_default();
        let counter = *k;
        *k += 1;
        let ch = &self.scenario.channels;
        let end = out.now.schedule(later(out.now.us, self.scenario.params.s_us()));
        if let Some((w, mode)) = ch.sat_outage(self.episode, out.now.us) {
            match mode {
                OutageMode::Wait => {
                    let start = out.now.schedule(w.until_us);
                    out.trace("outage", || format!("auv:{auv} waits for the outage to end at {} µs", w.until_us));
                    self.sessions.insert(auv, Session::Waiting { start, uplink });
                }
                OutageMode::Fail => {
                    out.trace("outage", || format!("auv:{auv}'s session will fail (outage)"));
                    self.stats.busy_us = later(self.stats.busy_us, self.scenario.params.s_us());
                    self.sessions.insert(auv, Session::Failing { end });
                }
            }
            return;
        }
        if ch.sat_drop > 0.0 {
            let mut rng = stream(self.scenario.seed, self.episode as u64, auv as u64, Purpose::SatDrop, counter);
            if rng.random::<f64>() < ch.sat_drop {
                out.trace("dropped", || format!("auv:{auv}'s session is lost"));
                self.stats.busy_us = later(self.stats.busy_us, self.scenario.params.s_us());
                self.sessions.insert(auv, Session::Failing { end });
                return;
            }
        }
        self.open(auv, uplink, out);
    }
}

impl Federate for SatelliteGate {
    fn begin_episode(&mut self, episode: u32, _out: &mut Outbox) {
        self.episode = episode;
        self.sessions.clear();
        self.calls.clear();
        self.unanswered.clear();
        self.stats = SatelliteStats::default();
        self.crash = super::Crash::planned(&self.scenario, Role::Satellite, episode);
    }

    /// A fresh gate: the sessions it carried were lost with the process;
    /// every AUV still waiting on one calls again on the hello (cost S).
    fn rejoin(&mut self, episode: u32, out: &mut Outbox) {
        self.episode = episode;
        out.trace("rejoined", || "a fresh satellite gate process; AUVs in a session call again".to_string());
        super::hello(super::team(&self.scenario), out);
    }

    fn durable_log(&self) -> Option<serde_json::Value> {
        serde_json::to_value(SatelliteLog { calls: self.calls.clone(), stats: self.stats.clone() }).ok()
    }

    fn restore(&mut self, log: serde_json::Value) -> Result<(), crate::federate::RestoreError> {
        let l: SatelliteLog = super::read_log(log)?;
        self.calls = l.calls;
        self.stats = l.stats;
        Ok(())
    }

    fn advance(&mut self, inbox: &[Envelope], out: &mut Outbox) {
        if self.crash.down(out) {
            return;
        }
        for m in inbox {
            match (m.body, Role::of(m.from)) {
                (Body::SatRequest { uplink }, Role::Auv(auv)) => self.request(auv, uplink, out),
                (Body::Crashed { .. }, Role::Planner) => self.planner_restarted(out),
                (Body::Reply { auv, order }, Role::Planner) => {
                    if let Some((end, _)) = self.unanswered.remove(&auv) {
                        // The line stayed open from the session's end until now.
                        self.stats.busy_us = later(self.stats.busy_us, elapsed(end, out.now.us));
                    }
                    out.send(FedId::auv(auv), Body::Reply { auv, order });
                }
                (Body::Crashed { .. }, Role::Auv(auv)) => self.crashed(auv, out),
                _ => {}
            }
        }
        let due: Vec<(u16, Session)> =
            self.sessions.iter().filter(|(_, s)| s.due() <= out.now).map(|(a, s)| (*a, *s)).collect();
        for (auv, session) in due {
            self.sessions.remove(&auv);
            match session {
                Session::Waiting { uplink, .. } => self.open(auv, uplink, out),
                Session::Open { uplink, .. } => {
                    self.unanswered.insert(auv, (out.now.us, uplink));
                    out.send(Role::Planner.id(), Body::SessionEnd { auv });
                }
                Session::Failing { .. } => {
                    self.stats.failed += 1;
                    out.send(FedId::auv(auv), Body::Reply { auv, order: Order::Failed });
                }
            }
        }
    }

    fn next_event(&self) -> Option<Instant> {
        self.crash.next(self.sessions.values().map(Session::due).min())
    }

    fn episode_stats(&self) -> FedStats {
        FedStats::Satellite(self.stats.clone())
    }
}
