//! The wifi gate: decides when two listening AUVs link (MODEL.md §3).
//!
//! A link between i and j forms at the first instant both listen for each other,
//! surfaced and stopped (listening implies both), closer than R. Listens that end
//! at `t` expire in the late phase of `t`, so a partner starting at `t` still links.

use crate::federate::{Federate, Outbox};
use crate::ids::{FedId, Role};
use crate::msg::{Body, Envelope};
use crate::rng::{stream, Purpose};
use crate::scenario::Scenario;
use crate::stats::{FedStats, WifiStats};
use crate::time::{Instant, Micros};
use glam::DVec2;
use rand::Rng;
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
    /// When a blackout that held back a link ends: try every pair again then.
    recheck: Option<Instant>,
    /// Potential links so far in the episode: the counter of the drop stream.
    draws: u64,
    stats: WifiStats,
}

impl WifiGate {
    pub fn new(scenario: Arc<Scenario>) -> Self {
        WifiGate {
            scenario,
            episode: 0,
            listeners: BTreeMap::new(),
            recheck: None,
            draws: 0,
            stats: WifiStats::default(),
        }
    }

    /// Whether `me` (listening at `position`) and `partner` can link now.
    fn linkable(&self, me: u16, partner: u16, position: DVec2, now: Micros) -> bool {
        self.listeners.get(&partner).is_some_and(|l| {
            l.partner == me && l.until_us >= now && l.position.distance(position) < self.scenario.params.wifi_range
        }) && !self.scenario.is_lost(self.episode, partner, now)
    }

    /// Forms the link, unless the fault plan's drop probability loses it.
    fn link(&mut self, me: u16, partner: u16, out: &mut Outbox) -> bool {
        let p = self.scenario.channels.wifi_drop;
        if p > 0.0 {
            let mut rng = stream(self.scenario.seed, self.episode as u64, 0, Purpose::WifiDrop, self.draws);
            self.draws += 1;
            if rng.random::<f64>() < p {
                self.stats.dropped += 1;
                out.trace("dropped", || format!("the link of auv:{me} and auv:{partner} is lost"));
                return false;
            }
        }
        self.listeners.remove(&me);
        self.listeners.remove(&partner);
        self.stats.links += 1;
        let complete_us = out.now.us + self.scenario.params.cw_us();
        out.trace("link", || format!("auv:{me} and auv:{partner} linked; CONNECTs complete at {complete_us} µs"));
        out.send(FedId::auv(me), Body::Linked { partner, complete_us });
        out.send(FedId::auv(partner), Body::Linked { partner: me, complete_us });
        true
    }

    fn listen(&mut self, me: u16, partner: u16, position: DVec2, until_us: Micros, out: &mut Outbox) {
        self.stats.attempts += 1;
        let now = out.now.us;
        let linkable = self.linkable(me, partner, position, now);
        self.listeners.insert(me, Listener { partner, position, until_us });
        if !linkable {
            return;
        }
        if let Some(w) = self.scenario.channels.wifi_blackout(self.episode, now) {
            out.trace("blackout", || format!("no link for auv:{me} and auv:{partner} until {} µs", w.until_us));
            let at = Instant::new(w.until_us, 0);
            self.recheck = Some(self.recheck.map_or(at, |r| r.min(at)));
            return;
        }
        self.link(me, partner, out);
    }

    /// After a blackout: every mutual pair still in range links now.
    fn retry_all(&mut self, out: &mut Outbox) {
        let now = out.now.us;
        if let Some(w) = self.scenario.channels.wifi_blackout(self.episode, now) {
            self.recheck = Some(Instant::new(w.until_us, 0));
            return;
        }
        let pairs: Vec<(u16, u16)> = self
            .listeners
            .iter()
            .filter(|(me, l)| **me < l.partner && self.linkable(**me, l.partner, l.position, now))
            .map(|(me, l)| (*me, l.partner))
            .collect();
        for (me, partner) in pairs {
            self.link(me, partner, out);
        }
    }
}

impl Federate for WifiGate {
    fn begin_episode(&mut self, episode: u32, _out: &mut Outbox) {
        self.episode = episode;
        self.listeners.clear();
        self.recheck = None;
        self.draws = 0;
        self.stats = WifiStats::default();
    }

    fn advance(&mut self, inbox: &[Envelope], out: &mut Outbox) {
        for m in inbox {
            match (m.body, Role::of(m.from)) {
                (Body::Listen { partner, position, until_us }, Role::Auv(me)) => {
                    self.listen(me, partner, position.into(), until_us, out)
                }
                // Its radio went down with its mission computer.
                (Body::Crashed { .. }, Role::Auv(me)) if self.listeners.remove(&me).is_some() => {
                    out.trace("expired", || format!("auv:{me} crashed; its listen is dropped"));
                }
                _ => {}
            }
        }
        if self.recheck.is_some_and(|t| t <= out.now) {
            self.recheck = None;
            self.retry_all(out);
        }
        let expired: Vec<u16> = self
            .listeners
            .iter()
            .filter(|(_, l)| Instant::new(l.until_us, crate::time::LATE_PHASE) <= out.now)
            .map(|(k, _)| *k)
            .collect();
        for me in expired {
            let l = self.listeners.remove(&me).expect("listed");
            out.trace("expired", || format!("auv:{me} heard nothing from auv:{}", l.partner));
            out.send(FedId::auv(me), Body::ListenExpired { partner: l.partner });
        }
    }

    fn next_event(&self) -> Option<Instant> {
        let expiry = self.listeners.values().map(|l| Instant::new(l.until_us, crate::time::LATE_PHASE)).min();
        match (expiry, self.recheck) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    fn episode_stats(&self) -> FedStats {
        FedStats::Wifi(self.stats.clone())
    }
}
