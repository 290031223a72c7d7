//! The wifi gate: decides when two listening AUVs link (MODEL.md §3).
//!
//! A link between i and j forms at the first instant both listen for each other,
//! surfaced and stopped (listening implies both), closer than R. Listens that end
//! at `t` expire in the late phase of `t`, so a partner starting at `t` still links.

use crate::federate::{Federate, Outbox};
use crate::ids::{FedId, Role};
use crate::msg::{Body, Envelope};
use crate::scenario::Scenario;
use crate::stats::{FedStats, WifiStats};
use crate::time::{Instant, Micros};
use glam::DVec2;
use std::collections::BTreeMap;
use std::sync::Arc;

struct Listener {
    partner: u16,
    position: DVec2,
    until_us: Micros,
}

pub struct WifiGate {
    scenario: Arc<Scenario>,
    episode: u32,
    listeners: BTreeMap<u16, Listener>,
    stats: WifiStats,
}

impl WifiGate {
    pub fn new(scenario: Arc<Scenario>) -> Self {
        WifiGate { scenario, episode: 0, listeners: BTreeMap::new(), stats: WifiStats::default() }
    }

    fn listen(&mut self, me: u16, partner: u16, position: DVec2, until_us: Micros, out: &mut Outbox) {
        self.stats.attempts += 1;
        let r = self.scenario.params.wifi_range;
        let linkable = self
            .listeners
            .get(&partner)
            .is_some_and(|l| l.partner == me && l.until_us >= out.now.us && l.position.distance(position) < r)
            && !self.scenario.is_lost(self.episode, partner, out.now.us);
        if linkable {
            self.listeners.remove(&partner);
            self.stats.links += 1;
            let complete_us = out.now.us + self.scenario.params.cw_us();
            out.trace("link", || format!("auv:{me} and auv:{partner} linked; CONNECTs complete at {complete_us} µs"));
            out.send(FedId::auv(me), Body::Linked { partner, complete_us });
            out.send(FedId::auv(partner), Body::Linked { partner: me, complete_us });
        } else {
            self.listeners.insert(me, Listener { partner, position, until_us });
        }
    }
}

impl Federate for WifiGate {
    fn begin_episode(&mut self, episode: u32, _out: &mut Outbox) {
        self.episode = episode;
        self.listeners.clear();
        self.stats = WifiStats::default();
    }

    fn advance(&mut self, inbox: &[Envelope], out: &mut Outbox) {
        for m in inbox {
            if let (Body::Listen { partner, position, until_us }, Role::Auv(me)) = (m.body, Role::of(m.from)) {
                self.listen(me, partner, position.into(), until_us, out);
            }
        }
        if self.next_event().is_some_and(|t| t <= out.now) {
            let now = out.now.us;
            let expired: Vec<u16> = self.listeners.iter().filter(|(_, l)| l.until_us <= now).map(|(k, _)| *k).collect();
            for me in expired {
                let l = self.listeners.remove(&me).expect("listed");
                out.trace("expired", || format!("auv:{me} heard nothing from auv:{}", l.partner));
                out.send(FedId::auv(me), Body::ListenExpired { partner: l.partner });
            }
        }
    }

    fn next_event(&self) -> Option<Instant> {
        self.listeners.values().map(|l| Instant::new(l.until_us, crate::time::LATE_PHASE)).min()
    }

    fn episode_stats(&self) -> FedStats {
        FedStats::Wifi(self.stats.clone())
    }
}
