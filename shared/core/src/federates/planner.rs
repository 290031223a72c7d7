//! The central planner's satellite repair (MODEL.md §7).
//!
//! For every rendezvous it keeps which members have reported *from P*, the end
//! of each such member's latest session, and until when it ordered each member
//! to hold. The uplink is recorded when the session starts; the reply is decided
//! from what the planner knows when the session ends.
//!
//! Under `[readings] eq5_hold = "satellite"` (docs/DECISIONS.md 61) the hold
//! is a second call (`Order::CallAgain`), and the planner answers that call
//! only once every partner has reported from P (or is lost): until then the
//! call waits in `waiting`, so a zero-length session never repeats.

use crate::federate::{Facts, Federate, Outbox};
use crate::ids::Role;
use crate::msg::{Body, Envelope, MissionLog, Order, Uplink};
use crate::plan::{Partners, RationaleKind};
use crate::scenario::{Eq5Hold, Scenario};
use crate::stats::{FedStats, PlannerStats};
use crate::time::{later, Instant, Micros};
use glam::DVec2;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

#[derive(Default)]
struct RendezvousState {
    /// Member -> end of its latest session made from P.
    reported: BTreeMap<u16, Micros>,
    /// Member -> end of the hold the planner last ordered.
    hold_until: BTreeMap<u16, Micros>,
    /// Members ordered to call again (`eq5_hold = "satellite"`).
    called_again: BTreeSet<u16>,
}

/// The central planner federate (module doc).
pub struct Planner {
    scenario: Arc<Scenario>,
    episode: u32,
    rendezvous: BTreeMap<u32, RendezvousState>,
    /// Uplinks of open sessions, by AUV.
    open: BTreeMap<u16, Uplink>,
    /// Mission logs of crashed AUVs, handed back when they rejoin.
    logs: BTreeMap<u16, MissionLog>,
    /// Calls answered only once every partner has reported (`eq5_hold =
    /// "satellite"`), by AUV; empty under MODEL.md's reading.
    waiting: BTreeMap<u16, Uplink>,
    stats: PlannerStats,
    /// Rendezvous the planner has released a member of, and its t_rel: a
    /// commitment, kept in the durable log (a released vehicle has gone on,
    /// so a restarted planner that lost the reports must release the rest).
    released: BTreeMap<u32, Micros>,
    crash: super::Crash,
}

/// What survives a crash of the planner (its database on disk): the crashed
/// AUVs' mission logs and its statistics. The reports, holds and uplinks of
/// the rendezvous are volatile: they are lost, and rebuilt from new calls.
#[derive(serde::Serialize, serde::Deserialize)]
struct PlannerLog {
    logs: BTreeMap<u16, MissionLog>,
    stats: PlannerStats,
    released: BTreeMap<u32, Micros>,
}

impl Planner {
    /// The planner for `scenario`, before any episode.
    pub(crate) fn new(scenario: Arc<Scenario>) -> Self {
        Planner {
            scenario,
            episode: 0,
            rendezvous: BTreeMap::new(),
            open: BTreeMap::new(),
            logs: BTreeMap::new(),
            waiting: BTreeMap::new(),
            stats: PlannerStats::default(),
            released: BTreeMap::new(),
            crash: Default::default(),
        }
    }

    fn reported_from_p(&self, up: &Uplink) -> bool {
        DVec2::from(up.position).distance(up.failing.target.into()) < self.scenario.params.report_radius()
    }

    fn members(&self, rendezvous: u32) -> Vec<u16> {
        self.scenario.plan.rendezvous[rendezvous as usize].members.clone()
    }

    fn uplinked(&mut self, up: Uplink, session_end_us: Micros) {
        if up.has_failure && up.failing.kind == RationaleKind::CanConnect && self.reported_from_p(&up) {
            let rv = self.rendezvous.entry(up.failing.rendezvous).or_default();
            rv.reported.insert(up.auv, session_end_us);
        }
        self.open.insert(up.auv, up);
    }

    /// Whether the call `up` ending at `t` must wait for its answer: under
    /// `eq5_hold = "satellite"`, the AUV was already ordered to call again at
    /// this rendezvous, it calls from P, some partner has not reported from
    /// P, and no partner is lost.
    fn must_wait(&self, up: &Uplink, t: Micros) -> bool {
        if self.scenario.readings.eq5_hold != Eq5Hold::Satellite
            || up.rejoin
            || !up.has_failure
            || up.failing.kind != RationaleKind::CanConnect
            || !self.reported_from_p(up)
        {
            return false;
        }
        let Some(rv) = self.rendezvous.get(&up.failing.rendezvous) else {
            return false;
        };
        let others =
            || self.scenario.plan.rendezvous[up.failing.rendezvous as usize].members.iter().filter(|m| **m != up.auv);
        // A lost partner does not hold the call (as in `decide`).
        rv.called_again.contains(&up.auv)
            && others().any(|m| !self.scenario.is_lost(self.episode, *m, t) && !rv.reported.contains_key(m))
    }

    /// Answers every waiting call whose partners have now all reported (or
    /// one is lost), at `out.now`.
    fn answer_waiting(&mut self, out: &mut Outbox) {
        let now = out.now.us;
        let ready: Vec<u16> =
            self.waiting.iter().filter(|(_, up)| !self.must_wait(up, now)).map(|(auv, _)| *auv).collect();
        for auv in ready {
            let up = self.waiting.remove(&auv).expect("listed above");
            self.reply(auv, &up, out);
        }
    }

    fn reply(&mut self, auv: u16, up: &Uplink, out: &mut Outbox) {
        let order = self.decide(up, out.now.us);
        out.trace_with("reply", || {
            (
                Facts { vehicles: Partners::one(auv), ..order_facts(&order) },
                format!("to auv:{auv}: {}", describe(&order)),
            )
        });
        out.send(Role::Satellite.id(), Body::Reply { auv, order });
    }

    /// Keeps the release of `rendezvous` at `t_rel` in the durable log (the
    /// latest, when a rendezvous is released more than once).
    fn keep_release(&mut self, rendezvous: u32, t_rel: Micros) {
        let kept = self.released.entry(rendezvous).or_insert(t_rel);
        *kept = (*kept).max(t_rel);
    }

    /// The reply to `up` at time `t`.
    fn decide(&mut self, up: &Uplink, t: Micros) -> Order {
        let p = &self.scenario.params;
        if up.rejoin {
            // The log the AUV left when it crashed; without one (it never
            // crashed), the plan from its start.
            let start = self.scenario.starts[up.auv as usize - 1];
            let log = self.logs.remove(&up.auv).unwrap_or(MissionLog { position: start.into(), ..Default::default() });
            return Order::Resume { log };
        }
        if !up.has_failure {
            return Order::GotoGoOn { target: up.position };
        }
        let f = up.failing;
        if f.kind != RationaleKind::CanConnect {
            self.stats.go_ons += 1;
            return Order::GotoGoOn { target: f.target };
        }
        let members = self.members(f.rendezvous);
        // A partner lost to a fault will never come: release the caller now
        // (MODEL.md §7, extended in docs/FAULTS.md), once every partner that
        // is not lost has reported from P (in a team of more than two, one
        // lost partner does not release the caller while another can still
        // come: explore, tests/regressions/team4-lost-partner-release.toml).
        let lost = |m: &u16| *m != up.auv && self.scenario.is_lost(self.episode, *m, t);
        if members.iter().any(lost) {
            let rv = self.rendezvous.entry(f.rendezvous).or_default();
            let mut survivors = members.iter().filter(|m| **m != up.auv && !lost(m));
            if survivors.clone().all(|m| rv.reported.contains_key(m)) {
                let latest = survivors.try_fold(t, |acc, m| rv.reported.get(m).map(|r| acc.max(*r)));
                self.stats.proceeds += 1;
                let t_rel = latest.unwrap_or(t);
                // A commitment like any release: a restarted planner that
                // lost these reports must release the rest too (explore,
                // tests/regressions/team4-restart-after-lost-release.toml).
                self.keep_release(f.rendezvous, t_rel);
                return Order::ProceedAt { t_rel_us: t_rel };
            }
        }
        let i_from_p = self.reported_from_p(up);
        let rv = self.rendezvous.entry(f.rendezvous).or_default();
        let all_reported = members.iter().all(|m| rv.reported.contains_key(m));
        let hold = Order::Connect { partner: f.partner, limit_us: p.w_us() };
        if !all_reported {
            if let Some(t_rel) = self.released.get(&f.rendezvous) {
                // Released before a restart lost the reports (only then can
                // a released rendezvous lack one): the rest go on too.
                self.stats.proceeds += 1;
                return Order::ProceedAt { t_rel_us: t.max(*t_rel) };
            }
        }
        if all_reported {
            let partner_holding =
                members.iter().filter(|m| **m != up.auv).any(|m| rv.hold_until.get(m).is_some_and(|h| *h >= t));
            if p.wifi_range > 0.0 && partner_holding {
                rv.hold_until.insert(up.auv, later(t, p.w_us()));
                self.stats.holds += 1;
                hold
            } else {
                let latest = rv.reported.values().copied().max().unwrap_or(t);
                self.stats.proceeds += 1;
                let t_rel = t.max(latest);
                self.keep_release(f.rendezvous, t_rel);
                Order::ProceedAt { t_rel_us: t_rel }
            }
        } else if i_from_p && self.scenario.readings.eq5_hold == Eq5Hold::Satellite {
            // The reading of docs/DECISIONS.md 61: the hold is a second call,
            // answered once every partner has reported (`must_wait`).
            rv.called_again.insert(up.auv);
            self.stats.holds += 1;
            Order::CallAgain
        } else if i_from_p {
            rv.hold_until.insert(up.auv, later(t, p.w_us()));
            self.stats.holds += 1;
            hold
        } else {
            self.stats.gos += 1;
            Order::GotoConnect { target: f.target, partner: f.partner, limit_us: p.w_us() }
        }
    }
}

impl Federate for Planner {
    fn begin_episode(&mut self, episode: u32, _out: &mut Outbox) {
        self.episode = episode;
        self.rendezvous.clear();
        self.open.clear();
        self.logs.clear();
        self.waiting.clear();
        self.stats = PlannerStats::default();
        self.released.clear();
        self.crash = super::Crash::planned(&self.scenario, Role::Planner, episode);
    }

    /// A fresh planner: it knows the mission logs (durable) but no report,
    /// hold or open session; its hello asks the satellite gate to send again
    /// the uplinks of the sessions still open or unanswered.
    fn rejoin(&mut self, episode: u32, out: &mut Outbox) {
        self.episode = episode;
        out.trace("rejoined", || "a fresh planner process; reports and holds are rebuilt from new calls".to_string());
        super::hello([Role::Satellite.id()], out);
    }

    fn durable_log(&self) -> Option<serde_json::Value> {
        serde_json::to_value(PlannerLog {
            logs: self.logs.clone(),
            stats: self.stats.clone(),
            released: self.released.clone(),
        })
        .ok()
    }

    fn restore(&mut self, log: serde_json::Value) -> Result<(), crate::federate::RestoreError> {
        let l: PlannerLog = super::read_log(log)?;
        self.logs = l.logs;
        self.stats = l.stats;
        self.released = l.released;
        Ok(())
    }

    fn advance(&mut self, inbox: &[Envelope], out: &mut Outbox) {
        if self.crash.down(out) {
            return;
        }
        for m in inbox {
            match m.body {
                Body::Uplinked { uplink, session_end_us } => self.uplinked(uplink, session_end_us),
                Body::Crashed { log } => {
                    let Role::Auv(auv) = Role::of(m.from) else { continue };
                    out.trace("crash_log", || format!("auv:{auv} crashed at step {}", log.step));
                    self.open.remove(&auv);
                    self.waiting.remove(&auv);
                    self.logs.insert(auv, log);
                }
                Body::SessionEnd { auv } => {
                    let Some(up) = self.open.remove(&auv) else {
                        continue;
                    };
                    if self.must_wait(&up, out.now.us) {
                        out.trace("call_waits", || {
                            format!("auv:{auv}'s call is answered once every partner has reported")
                        });
                        self.waiting.insert(auv, up);
                        continue;
                    }
                    self.reply(auv, &up, out);
                }
                _ => {}
            }
        }
        if !self.waiting.is_empty() {
            self.answer_waiting(out);
        }
    }

    fn next_event(&self) -> Option<Instant> {
        // A waiting call is answered when its last partner reports (a
        // message) or when a partner is lost to a fault (this timer).
        let own = self
            .waiting
            .values()
            .flat_map(|up| {
                self.scenario.plan.rendezvous[up.failing.rendezvous as usize]
                    .members
                    .iter()
                    .filter(move |m| **m != up.auv)
                    .filter_map(|m| self.scenario.lost_at(self.episode, *m))
            })
            .min()
            .map(|t| Instant::new(t, 0));
        self.crash.next(own)
    }

    fn episode_stats(&self) -> FedStats {
        FedStats::Planner(self.stats.clone())
    }
}

/// The values of an order, for the trace ([`Facts`]).
pub fn order_facts(order: &Order) -> Facts {
    Facts { point: order.point(), order: Some(order.kind()), ..Facts::NONE }
}

/// Human text of an order, for the trace.
pub fn describe(order: &Order) -> String {
    match order {
        Order::Connect { partner, limit_us } => {
            format!("hold: CONNECT {partner} for {} s", *limit_us as f64 / 1e6)
        }
        Order::GotoConnect { target, partner, .. } => {
            format!("go: GOTO ({}, {}), then CONNECT {partner}", target.x, target.y)
        }
        Order::ProceedAt { t_rel_us } => format!("proceed at {} s", *t_rel_us as f64 / 1e6),
        Order::GotoGoOn { target } => format!("GOTO ({}, {}), then go on", target.x, target.y),
        Order::Failed => "no reply: the session failed".to_string(),
        Order::Resume { log } => {
            format!("resume at step {} at ({:.6}, {:.6})", log.step, log.position.x, log.position.y)
        }
        Order::CallAgain => "hold: call the satellite again".to_string(),
    }
}
