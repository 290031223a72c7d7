//! The satellite gate: a session of length S between an AUV and the planner.
//! The uplink reaches the planner at the session's start; the planner is asked
//! for its reply at the session's end, and the reply is forwarded at once.

use crate::federate::{Federate, Outbox};
use crate::ids::{FedId, Role};
use crate::msg::{Body, Envelope};
use crate::scenario::Scenario;
use crate::stats::{FedStats, SatelliteStats};
use crate::time::Instant;
use std::collections::BTreeMap;
use std::sync::Arc;

pub struct SatelliteGate {
    scenario: Arc<Scenario>,
    /// Open sessions: AUV -> the instant its session ends.
    sessions: BTreeMap<u16, Instant>,
    stats: SatelliteStats,
}

impl SatelliteGate {
    pub fn new(scenario: Arc<Scenario>) -> Self {
        SatelliteGate { scenario, sessions: BTreeMap::new(), stats: SatelliteStats::default() }
    }
}

impl Federate for SatelliteGate {
    fn begin_episode(&mut self, _episode: u32, _out: &mut Outbox) {
        self.sessions.clear();
        self.stats = SatelliteStats::default();
    }

    fn advance(&mut self, inbox: &[Envelope], out: &mut Outbox) {
        let s = self.scenario.params.s_us();
        for m in inbox {
            match (m.body, Role::of(m.from)) {
                (Body::SatRequest { uplink }, Role::Auv(auv)) => {
                    let end_us = out.now.us + s;
                    self.stats.calls += 1;
                    self.stats.busy_us += s;
                    self.sessions.insert(auv, out.now.schedule(end_us));
                    out.trace("session", || format!("auv:{auv} opens a session until {end_us} µs"));
                    out.send(Role::Planner.id(), Body::Uplinked { uplink, session_end_us: end_us });
                }
                (Body::Reply { auv, order }, Role::Planner) => {
                    out.send(FedId::auv(auv), Body::Reply { auv, order });
                }
                _ => {}
            }
        }
        let due: Vec<u16> = self.sessions.iter().filter(|(_, t)| **t <= out.now).map(|(a, _)| *a).collect();
        for auv in due {
            self.sessions.remove(&auv);
            out.send(Role::Planner.id(), Body::SessionEnd { auv });
        }
    }

    fn next_event(&self) -> Option<Instant> {
        self.sessions.values().min().copied()
    }

    fn episode_stats(&self) -> FedStats {
        FedStats::Satellite(self.stats.clone())
    }
}
