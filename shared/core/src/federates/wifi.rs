//! The wifi gate: decides when two listening AUVs link (MODEL.md §3).
//!
//! A link between i and j forms at the first instant both listen for each other,
//! surfaced and stopped (listening implies both), closer than R. Listens that end
//! at `t` expire in the late phase of `t`, so a partner starting at `t` still links.
//! A CONNECT listing several partners links when the whole group is there at
//! once: every member listening for the same group, every pair closer than R.
//! All their CONNECTs then complete c_w later. For two AUVs this is the pair
//! link of MODEL.md.

use crate::federate::{Facts, Federate, Outbox};
use crate::ids::{FedId, Role};
use crate::msg::{Body, Envelope};
use crate::plan::Partners;
use crate::rng::{stream, Purpose};
use crate::scenario::Scenario;
use crate::stats::{FedStats, WifiStats};
use crate::time::{later, Instant, Micros};
use glam::DVec2;
use rand::Rng;
use std::sync::Arc;

/// The listening AUVs by id, in id order (what a `BTreeMap` gives), in one
/// vector that keeps its capacity: a listen costs no allocation.
#[derive(Default)]
struct Listeners(Vec<(u16, Listener)>);

impl Listeners {
    fn find(&self, auv: u16) -> Result<usize, usize> {
        self.0.binary_search_by_key(&auv, |(a, _)| *a)
    }

    fn get(&self, auv: u16) -> Option<&Listener> {
        self.find(auv).ok().map(|i| &self.0[i].1)
    }

    fn insert(&mut self, auv: u16, l: Listener) {
        match self.find(auv) {
            Ok(i) => self.0[i].1 = l,
            Err(i) => self.0.insert(i, (auv, l)),
        }
    }

    fn remove(&mut self, auv: u16) -> Option<Listener> {
        self.find(auv).ok().map(|i| self.0.remove(i).1)
    }

    fn clear(&mut self) {
        self.0.clear();
    }

    fn iter(&self) -> impl Iterator<Item = (u16, &Listener)> {
        self.0.iter().map(|(a, l)| (*a, l))
    }

    fn keys(&self) -> impl Iterator<Item = u16> + '_ {
        self.0.iter().map(|(a, _)| *a)
    }

    fn values(&self) -> impl Iterator<Item = &Listener> {
        self.0.iter().map(|(_, l)| l)
    }
}

struct Listener {
    partner: Partners,
    position: DVec2,
    until_us: Micros,
}

/// The wifi federate: links listening AUVs (module doc).
pub struct WifiGate {
    scenario: Arc<Scenario>,
    episode: u32,
    listeners: Listeners,
    /// When a blackout that held back a link ends: try every pair again then.
    recheck: Option<Instant>,
    /// Potential links so far in the episode: the counter of the drop stream.
    draws: u64,
    stats: WifiStats,
    crash: super::Crash,
}

/// What survives a crash of the wifi gate: its counters.
#[derive(serde::Serialize, serde::Deserialize)]
struct WifiLog {
    draws: u64,
    stats: WifiStats,
}

impl WifiGate {
    /// The gate for `scenario`, before any episode.
    pub(crate) fn new(scenario: Arc<Scenario>) -> Self {
        WifiGate {
            scenario,
            episode: 0,
            listeners: Listeners::default(),
            recheck: None,
            draws: 0,
            stats: WifiStats::default(),
            crash: Default::default(),
        }
    }

    /// Whether `a` is listening for the group `group` (itself and its partners) now.
    fn listens_for(&self, a: u16, group: Partners, now: Micros) -> Option<DVec2> {
        let l = self.listeners.get(a)?;
        (l.partner.with(a) == group && l.until_us >= now && !self.scenario.is_lost(self.episode, a, now))
            .then_some(l.position)
    }

    /// Whether the group `me` listens for can link now: every member listens
    /// for exactly this group, and every pair of them is closer than R.
    fn group_ready(&self, me: u16, now: Micros) -> Option<Partners> {
        let group = self.listeners.get(me)?.partner.with(me);
        // Pairs straight from the set: no buffer of `CAPACITY` (256)
        // positions to zero per call (it was 3 % of a run in process), no
        // allocation. Groups are a few vehicles: a position is looked up
        // again per pair.
        for a in group.iter() {
            self.listens_for(a, group, now)?;
        }
        let r = self.scenario.params.wifi_range;
        let position = |a| self.listens_for(a, group, now).expect("checked above");
        let close = group
            .iter()
            .enumerate()
            .all(|(i, a)| group.iter().skip(i + 1).all(|b| position(a).distance(position(b)) < r));
        close.then_some(group)
    }

    /// Links the group, unless the fault plan's drop probability loses one of
    /// its pair links (one draw per pair, lowest pair first). Every member's
    /// CONNECT then completes c_w from now, `me` first.
    fn link(&mut self, me: u16, group: Partners, out: &mut Outbox) -> bool {
        let p = self.scenario.channels.wifi_drop;
        for (i, a) in group.iter().enumerate() {
            for b in group.iter().skip(i + 1) {
                if p > 0.0 {
                    let mut rng = stream(self.scenario.seed, self.episode as u64, 0, Purpose::WifiDrop, self.draws);
                    self.draws += 1;
                    if rng.random::<f64>() < p {
                        self.stats.dropped += 1;
                        let (a, b) = if a == me || b != me { (a, b) } else { (b, a) };
                        out.trace_with("dropped", || {
                            (Facts::naming(Partners::of([a, b])), format!("the link of auv:{a} and auv:{b} is lost"))
                        });
                        return false;
                    }
                }
            }
        }
        let members = group.iter().count();
        let pairs = members * (members - 1) / 2;
        self.stats.links += pairs as u32;
        let complete_us = later(out.now.us, self.scenario.params.cw_us());
        let others = group.without(me);
        out.trace_with("link", || {
            (
                Facts::naming(group),
                format!("auv:{me} and {} linked; CONNECTs complete at {complete_us} µs", others.names()),
            )
        });
        let order = std::iter::once(me).chain(group.iter().filter(|a| *a != me));
        for a in order {
            if let Some(l) = self.listeners.remove(a) {
                out.send(FedId::auv(a), Body::Linked { partner: l.partner, complete_us });
            }
        }
        true
    }

    /// A crashed AUV's radio went down with its mission computer.
    fn crashed(&mut self, me: u16, out: &mut Outbox) {
        if self.listeners.remove(me).is_some() {
            out.trace("expired", || format!("auv:{me} crashed; its listen is dropped"));
        }
    }

    fn listen(&mut self, me: u16, partner: Partners, position: DVec2, until_us: Micros, out: &mut Outbox) {
        self.stats.attempts += 1;
        let now = out.now.us;
        self.listeners.insert(me, Listener { partner, position, until_us });
        let Some(group) = self.group_ready(me, now) else { return };
        if let Some(w) = self.scenario.channels.wifi_blackout(self.episode, now) {
            out.trace("blackout", || format!("no link for auv:{me} and {} until {} µs", partner.names(), w.until_us));
            let at = Instant::new(w.until_us, 0);
            self.recheck = Some(self.recheck.map_or(at, |r| r.min(at)));
            return;
        }
        self.link(me, group, out);
    }

    /// After a blackout: every group still listening and in range links now.
    fn retry_all(&mut self, out: &mut Outbox) {
        let now = out.now.us;
        if let Some(w) = self.scenario.channels.wifi_blackout(self.episode, now) {
            self.recheck = Some(Instant::new(w.until_us, 0));
            return;
        }
        let listening: Vec<u16> = self.listeners.keys().collect();
        for me in listening {
            if let Some(group) = self.group_ready(me, now) {
                self.link(me, group, out);
            }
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
        self.crash = super::Crash::planned(&self.scenario, Role::Wifi, episode);
    }

    /// A fresh gate: its listeners were lost with the process; every AUV
    /// still listening sends its listen again on the hello.
    fn rejoin(&mut self, episode: u32, out: &mut Outbox) {
        self.episode = episode;
        out.trace("rejoined", || "a fresh wifi gate process; listening AUVs listen again".to_string());
        super::hello(super::team(&self.scenario), out);
    }

    fn durable_log(&self) -> Option<serde_json::Value> {
        serde_json::to_value(WifiLog { draws: self.draws, stats: self.stats.clone() }).ok()
    }

    fn restore(&mut self, log: serde_json::Value) -> Result<(), crate::federate::RestoreError> {
        let l: WifiLog = super::read_log(log)?;
        self.draws = l.draws;
        self.stats = l.stats;
        Ok(())
    }

    fn advance(&mut self, inbox: &[Envelope], out: &mut Outbox) {
        if self.crash.down(out) {
            return;
        }
        for m in inbox {
            match (m.body, Role::of(m.from)) {
                (Body::Listen { partner, position, until_us }, Role::Auv(me)) => {
                    self.listen(me, partner, position.into(), until_us, out)
                }
                (Body::Crashed { .. }, Role::Auv(me)) => self.crashed(me, out),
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
            .map(|(k, _)| k)
            .collect();
        for me in expired {
            let l = self.listeners.remove(me).expect("listed");
            out.trace("expired", || format!("auv:{me} heard nothing from {}", l.partner.names()));
            out.send(FedId::auv(me), Body::ListenExpired { partner: l.partner });
        }
    }

    fn next_event(&self) -> Option<Instant> {
        let expiry = self.listeners.values().map(|l| Instant::new(l.until_us, crate::time::LATE_PHASE)).min();
        let own = match (expiry, self.recheck) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        self.crash.next(own)
    }

    fn episode_stats(&self) -> FedStats {
        FedStats::Wifi(self.stats.clone())
    }
}
