//! The ocean: displaces every surfacing AUV by one current sample (MODEL.md §4).

use crate::federate::{Federate, Outbox};
use crate::ids::Role;
use crate::msg::{Body, Envelope};
use crate::scenario::Scenario;
use crate::stats::{FedStats, OceanStats};
use crate::time::Instant;
use glam::DVec2;
use std::sync::Arc;

/// The ocean federate: displaces surfacing AUVs (module doc).
pub struct Ocean {
    scenario: Arc<Scenario>,
    episode: u32,
    stats: OceanStats,
    crash: super::Crash,
}

impl Ocean {
    /// The ocean for `scenario`, before any episode.
    pub(crate) fn new(scenario: Arc<Scenario>) -> Self {
        Ocean { scenario, episode: 0, stats: OceanStats::default(), crash: Default::default() }
    }
}

impl Federate for Ocean {
    fn begin_episode(&mut self, episode: u32, _out: &mut Outbox) {
        self.episode = episode;
        self.stats = OceanStats::default();
        self.crash = super::Crash::planned(&self.scenario, Role::Ocean, episode);
    }

    /// A fresh ocean: the current is a function of (seed, episode, AUV,
    /// surfacing), so nothing but its statistics (durable) is lost; the AUVs
    /// surfacing now ask again on its hello.
    fn rejoin(&mut self, episode: u32, out: &mut Outbox) {
        self.episode = episode;
        out.trace("rejoined", || "a fresh ocean process; surfacing AUVs ask again".to_string());
        super::hello(super::team(&self.scenario), out);
    }

    fn durable_log(&self) -> Option<serde_json::Value> {
        serde_json::to_value(&self.stats).ok()
    }

    fn restore(&mut self, log: serde_json::Value) -> Result<(), crate::federate::RestoreError> {
        self.stats = super::read_log(log)?;
        Ok(())
    }

    fn advance(&mut self, inbox: &[Envelope], out: &mut Outbox) {
        if self.crash.down(out) {
            return;
        }
        for m in inbox {
            if let Body::Surfacing { target, count, .. } = m.body {
                let Role::Auv(auv) = Role::of(m.from) else {
                    continue;
                };
                let d = self.scenario.current.displacement(self.scenario.seed, self.episode, auv, count);
                let at = DVec2::from(target) + d;
                self.stats.surfacings += 1;
                out.trace("current", || {
                    format!("auv:{auv} surfacing #{count} displaced by ({:.6}, {:.6}) km", d.x, d.y)
                });
                out.send(m.from, Body::Surfaced { position: at.into() });
            }
        }
    }

    fn next_event(&self) -> Option<Instant> {
        self.crash.next(None)
    }

    fn episode_stats(&self) -> FedStats {
        FedStats::Ocean(self.stats.clone())
    }
}
