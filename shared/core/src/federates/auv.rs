//! An AUV: executes its part of the team plan, checks rationales, and repairs
//! failures locally with Algorithm 1 before calling the planner (MODEL.md §3–§6).
//!
//! Plan steps and policy programs are both run as primitive tasks. `start`
//! begins the current task (emitting messages, arming the timer); `finish`
//! takes a task's outcome and moves the cursor (next step, next op, next
//! policy, or the planner's orders). Zero-length tasks finish inline.

use crate::federate::{Facts, Federate, Outbox};
use crate::federates::planner::{describe, order_facts};
use crate::ids::Role;
use crate::learning::{Context, CostTable, Experience};
use crate::msg::{Body, Envelope, Failing, MissionLog, Order, Uplink};
use crate::plan::{Action, Partners, Rationale, RationaleKind, Step};
use crate::policy::{self, Op, PolicyInput, PolicyKind};
use crate::rng::{stream, Purpose};
use crate::scenario::Scenario;
use crate::stats::{AuvStats, FedStats};
use crate::time::{later, Instant, Micros};
use crate::tracks::{Mode, Track, TrackActivity, TrackEvent};
use glam::DVec2;
use rand::Rng;
use std::collections::VecDeque;
use std::sync::Arc;

/// A failing rationale and where the plan resumes once it holds.
#[derive(Clone, Copy, Debug)]
struct RationaleFailure {
    kind: RationaleKind,
    /// P for CANCONNECT, the location for AT/NEAR.
    target: DVec2,
    /// NEAR's thresholds (unused otherwise).
    tol: DVec2,
    partner: Partners,
    rendezvous: u32,
    /// Plan step to continue with after recovery.
    resume: usize,
    /// CANCONNECT: 1 when the GPS check failed, 2 when the listen timed out;
    /// 0 for AT and NEAR (what a learned cost is conditioned on).
    stage: u8,
}

/// Who wrote the program being run.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Source {
    Policy(PolicyKind),
    /// The planner's orders; `completes` when running them out restores the
    /// rationale (proceed, go on) rather than being a new failure (a CONNECT).
    Planner {
        completes: bool,
    },
}

/// Algorithm 1 in progress for one failing rationale.
#[derive(Debug)]
struct Recovery {
    failure: RationaleFailure,
    /// Applicable policies not yet tried, in cost order.
    queue: VecDeque<PolicyKind>,
    program: Vec<Op>,
    /// Index of the op in progress.
    op: usize,
    source: Source,
    /// Policies run for this failure so far: context and start, for learning.
    runs: Vec<(Context, PolicyKind, Micros)>,
}

/// What the AUV is physically doing.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Activity {
    Idle,
    Moving {
        to: DVec2,
        submerged: bool,
    },
    Surfacing,
    Listening,
    Linked {
        partner: Partners,
    },
    Satellite,
    Holding,
    Done,
    /// The mission computer went down (the fault plan's `restart`): it does
    /// nothing more; a fresh process takes over.
    Crashed,
    /// A fresh process asking the planner for its plan and position.
    Rejoining,
}

/// How a task ended.
#[derive(Clone, Copy, Debug)]
enum Outcome {
    /// INITIAL, a GOTO's arrival, a surfacing, a hold's end.
    Completed,
    Linked(Partners),
    Expired,
    Reply(Order),
}

/// The task the cursor points at.
#[derive(Clone, Copy, Debug)]
enum Task {
    Initial,
    End,
    Move { to: DVec2, submerged: bool },
    Connect { partner: Partners, limit_us: Micros },
    Satellite,
    HoldUntil(Micros),
}

/// Whether starting a task left the AUV waiting or finished it at once.
enum Started {
    Waiting,
    Inline(Outcome),
}

/// One AUV of the team (module doc).
pub struct Auv {
    id: u16,
    scenario: Arc<Scenario>,
    episode: u32,
    pos: DVec2,
    pc: usize,
    activity: Activity,
    timer: Option<Instant>,
    recovery: Option<Recovery>,
    /// The paper's C / C_ID: the partner of the link formed by the last CONNECT.
    link: Partners,
    surfacings: u32,
    /// Where the current YOYO leg was headed (for the track's displacement).
    leg_target: DVec2,
    star_draws: u64,
    /// When the fault plan restarts this AUV's process in this episode, until it has.
    crash_at: Option<Micros>,
    /// The last request sent to the ocean, the wifi gate and the satellite
    /// gate: sent again when that process restarts while the AUV waits on it.
    last_request: [Option<Body>; 3],
    /// The learned costs this episode uses (`learned` only).
    costs: Option<Arc<CostTable>>,
    /// Policy outcomes of this episode, for the learner.
    experience: Vec<Experience>,
    stats: AuvStats,
}

impl Auv {
    /// AUV `id` (1-based) of `scenario`'s team, at its start, before any episode.
    pub(crate) fn new(id: u16, scenario: Arc<Scenario>) -> Self {
        Auv {
            id,
            pos: scenario.starts[id as usize - 1],
            scenario,
            episode: 0,
            pc: 0,
            activity: Activity::Idle,
            timer: None,
            recovery: None,
            link: Partners::NONE,
            surfacings: 0,
            leg_target: DVec2::ZERO,
            star_draws: 0,
            crash_at: None,
            last_request: [None; 3],
            costs: None,
            experience: Vec::new(),
            stats: AuvStats::default(),
        }
    }

    /// This AUV's part of the team plan.
    fn steps(&self) -> &[Step] {
        self.scenario.plan.steps(self.id)
    }

    /// Who commands the vehicle now (for its track).
    fn mode(&self) -> Mode {
        match &self.recovery {
            None => Mode::Plan,
            Some(r) => match r.source {
                Source::Policy(k) => Mode::Policy(k),
                Source::Planner { .. } => Mode::Planner,
            },
        }
    }

    /// Records a track point with the vehicle's position, `activity` and
    /// mode; `edit` fills in the event's own fields. Only when tracing.
    fn mark(&self, out: &mut Outbox, event: TrackEvent, activity: TrackActivity, edit: impl FnOnce(&mut Track)) {
        out.track(|| {
            let mut t = Track::at(self.id, event, activity, self.mode(), self.pos);
            edit(&mut t);
            t
        });
    }

    fn current_task(&self) -> Task {
        let w = self.scenario.params.w_us();
        if let Some(r) = &self.recovery {
            return match r.program[r.op] {
                Op::Goto(p) => Task::Move { to: p, submerged: false },
                Op::Connect { partner, limit_us } => Task::Connect { partner, limit_us },
                Op::Satellite => Task::Satellite,
                Op::HoldUntil(t) => Task::HoldUntil(t),
            };
        }
        match self.steps()[self.pc].action {
            Action::Initial => Task::Initial,
            Action::End => Task::End,
            Action::Goto(p) => Task::Move { to: p, submerged: false },
            Action::Yoyo(p) => Task::Move { to: p, submerged: true },
            Action::Connect(j) => Task::Connect { partner: j, limit_us: w },
            Action::Satellite => Task::Satellite,
        }
    }

    /// Starts tasks until one has to wait for time or a message.
    fn run(&mut self, out: &mut Outbox) {
        loop {
            if self.activity == Activity::Done {
                return;
            }
            let task = self.current_task();
            match self.start(task, out) {
                Started::Waiting => return,
                Started::Inline(outcome) => self.finish(outcome, out),
            }
        }
    }

    fn start(&mut self, task: Task, out: &mut Outbox) -> Started {
        let params = self.scenario.params;
        match task {
            Task::Initial => Started::Inline(Outcome::Completed),
            Task::End => {
                self.activity = Activity::Done;
                self.stats.completion_us = Some(out.now.us);
                out.trace_with("end", || {
                    (Facts::at(self.pos), format!("END at ({:.6}, {:.6})", self.pos.x, self.pos.y))
                });
                self.mark(out, TrackEvent::End, TrackActivity::Done, |_| {});
                Started::Waiting
            }
            Task::Move { to, submerged } => {
                self.link = Partners::NONE;
                let km = self.pos.distance(to);
                if submerged {
                    self.stats.submerged_km += km;
                } else {
                    self.stats.surfaced_km += km;
                }
                let dt = params.travel_us(km);
                let verb = if submerged { "yoyo" } else { "goto" };
                out.trace_with(verb, || {
                    (Facts::at(to), format!("to ({}, {}), {km:.6} km, {:.6} s", to.x, to.y, dt as f64 / 1e6))
                });
                self.activity = Activity::Moving { to, submerged };
                let (event, activity) = if submerged {
                    (TrackEvent::Dive, TrackActivity::Diving)
                } else {
                    (TrackEvent::Transit, TrackActivity::Transit)
                };
                self.mark(out, event, activity, |t| t.to = Some([to.x, to.y]));
                if dt == 0 && !submerged {
                    self.pos = to;
                    self.activity = Activity::Idle;
                    self.mark(out, TrackEvent::Arrived, TrackActivity::Surfaced, |_| {});
                    return Started::Inline(Outcome::Completed);
                }
                self.timer = Some(out.now.schedule(later(out.now.us, dt)));
                Started::Waiting
            }
            Task::Connect { partner, limit_us } => {
                self.link = Partners::NONE;
                self.activity = Activity::Listening;
                let until_us = later(out.now.us, limit_us);
                out.trace_with("connect", || {
                    let words = format!("listening for {} until {:.6} s", partner.names(), until_us as f64 / 1e6);
                    (Facts { point: Some(self.pos.into()), ..Facts::naming(partner) }, words)
                });
                self.mark(out, TrackEvent::Listen, TrackActivity::Listening, |t| {
                    t.partner = partner;
                    t.until_us = Some(until_us);
                });
                self.request(Role::Wifi, Body::Listen { partner, position: self.pos.into(), until_us }, out);
                Started::Waiting
            }
            Task::Satellite => {
                self.activity = Activity::Satellite;
                let uplink = self.uplink();
                out.trace("satellite", || "session opened".to_string());
                self.mark(out, TrackEvent::Satellite, TrackActivity::Satellite, |_| {});
                self.request(Role::Satellite, Body::SatRequest { uplink }, out);
                Started::Waiting
            }
            Task::HoldUntil(t) => {
                if t <= out.now.us {
                    return Started::Inline(Outcome::Completed);
                }
                self.activity = Activity::Holding;
                self.timer = Some(out.now.schedule(t));
                self.mark(out, TrackEvent::Hold, TrackActivity::Holding, |p| p.until_us = Some(t));
                Started::Waiting
            }
        }
    }

    fn uplink(&self) -> Uplink {
        let failing = self.recovery.as_ref().map(|r| r.failure);
        let f = failing.unwrap_or(RationaleFailure {
            kind: RationaleKind::At,
            target: self.pos,
            tol: DVec2::ZERO,
            partner: Partners::NONE,
            rendezvous: u32::MAX,
            resume: 0,
            stage: 0,
        });
        Uplink {
            auv: self.id,
            rejoin: false,
            position: self.pos.into(),
            has_failure: failing.is_some(),
            failing: Failing { kind: f.kind, target: f.target.into(), partner: f.partner, rendezvous: f.rendezvous },
        }
    }

    /// Applies a task's outcome and moves the cursor.
    fn finish(&mut self, outcome: Outcome, out: &mut Outbox) {
        self.activity = Activity::Idle;
        if self.recovery.is_some() {
            self.finish_recovery_op(outcome, out);
        } else {
            self.finish_step(outcome, out);
        }
    }

    fn finish_step(&mut self, outcome: Outcome, out: &mut Outbox) {
        let step = self.pc;
        match (self.steps()[step].action, outcome) {
            // A plan SATELLITE step whose session failed is simply made again.
            (Action::Satellite, Outcome::Reply(Order::Failed)) => {}
            (Action::Connect(j), Outcome::Expired) => {
                let target = self.rendezvous_location(step).unwrap_or(self.pos);
                let failure = RationaleFailure {
                    kind: RationaleKind::CanConnect,
                    target,
                    tol: DVec2::ZERO,
                    partner: j,
                    rendezvous: self.rendezvous_id(step),
                    resume: step + 1,
                    stage: 2,
                };
                out.trace("rationale_failed", || format!("CANCONNECT({j}): no link within W (stage 2)"));
                self.mark_failure(&failure, out);
                self.algorithm1(failure, out);
            }
            _ => self.check_rationales(step, out),
        }
    }

    fn rendezvous_id(&self, step: usize) -> u32 {
        self.scenario.plan.connect_index[&(self.id, step)]
    }

    fn rendezvous_location(&self, step: usize) -> Option<DVec2> {
        let rv = self.scenario.plan.rendezvous_of(self.id, step)?;
        let me = if rv.members[0] == self.id { 0 } else { 1 };
        rv.location[me]
    }

    /// Checks the rationales of the completed step; the first failing one goes
    /// to Algorithm 1, otherwise the plan goes on.
    fn check_rationales(&mut self, step: usize, out: &mut Outbox) {
        let params = self.scenario.params;
        // The plan lives in the shared scenario: no copy per episode or check.
        let scenario = self.scenario.clone();
        let action = scenario.plan.steps(self.id)[step].action;
        for &r in &scenario.plan.steps(self.id)[step].rationales {
            let failure = match r {
                Rationale::At(l) => (!at(self.pos, l, params.gps_tolerance)).then_some(RationaleFailure {
                    kind: RationaleKind::At,
                    target: l,
                    tol: DVec2::ZERO,
                    partner: Partners::NONE,
                    rendezvous: u32::MAX,
                    resume: step + 1,
                    stage: 0,
                }),
                Rationale::Near { at: l, tol } => (!near(self.pos, l, tol)).then_some(RationaleFailure {
                    kind: RationaleKind::Near,
                    target: l,
                    tol,
                    partner: Partners::NONE,
                    rendezvous: u32::MAX,
                    resume: step + 1,
                    stage: 0,
                }),
                Rationale::CanConnect(j) => match action {
                    // Carried by the CONNECT itself: it holds iff the link formed.
                    Action::Connect(_) => (!self.link.covers(j)).then(|| RationaleFailure {
                        kind: RationaleKind::CanConnect,
                        target: self.rendezvous_location(step).unwrap_or(self.pos),
                        tol: DVec2::ZERO,
                        partner: j,
                        rendezvous: self.rendezvous_id(step),
                        resume: step + 1,
                        stage: 2,
                    }),
                    // Carried by a move ending at P: stage 1, by GPS.
                    Action::Goto(p) | Action::Yoyo(p) => {
                        (self.pos.distance(p) >= params.wifi_range).then(|| RationaleFailure {
                            kind: RationaleKind::CanConnect,
                            target: p,
                            tol: DVec2::ZERO,
                            partner: j,
                            rendezvous: self.rendezvous_id(step + 1),
                            resume: step + 2,
                            stage: 1,
                        })
                    }
                    _ => None,
                },
            };
            if let Some(f) = failure {
                out.trace_with("rationale_failed", || {
                    let words = format!(
                        "{r} at ({:.6}, {:.6}), {:.6} km from its target",
                        self.pos.x,
                        self.pos.y,
                        self.pos.distance(f.target)
                    );
                    (Facts::at(self.pos), words)
                });
                self.mark_failure(&f, out);
                self.algorithm1(f, out);
                return;
            }
        }
        self.pc = step + 1;
    }

    /// Algorithm 1: the applicable policies, sorted by the cost function, run
    /// in order until the rationale holds or a satellite policy hands over.
    fn algorithm1(&mut self, failure: RationaleFailure, out: &mut Outbox) {
        self.stats.replans += 1;
        let applicable = crate::selector::applicable(&self.scenario, failure.kind);
        let queue: VecDeque<PolicyKind> = self.sorted(&applicable, &failure).into();
        // A failure that comes back (a failed session, a planner's CONNECT that
        // timed out) is the same failure to the learner: its runs carry on.
        let runs = self.recovery.take().map(|r| r.runs).unwrap_or_default();
        out.trace("algorithm1", || {
            format!(
                "{} failing; policies {}",
                failure.kind.name(),
                queue.iter().map(|p| p.name()).collect::<Vec<_>>().join(", ")
            )
        });
        self.recovery = Some(Recovery {
            failure,
            queue,
            program: Vec::new(),
            op: 0,
            source: Source::Planner { completes: false },
            runs,
        });
        self.next_policy(out);
    }

    /// What the cost functions see for `failure` from here.
    fn situation(&self, failure: &RationaleFailure) -> crate::selector::Situation<'_> {
        crate::selector::Situation {
            context: Context::new(failure.kind, failure.stage, self.pos.distance(failure.target)),
            input: PolicyInput {
                target: failure.target,
                partner: failure.partner,
                position: self.pos,
                star_phase: 0.0,
                star_first: 0,
                star_radius_km: self.scenario.star_radius_km(),
            },
            table: self.costs.as_deref(),
            episode: self.episode,
        }
    }

    fn sorted(&self, candidates: &[PolicyKind], failure: &RationaleFailure) -> Vec<PolicyKind> {
        crate::selector::sorted(&self.scenario, candidates, &self.situation(failure))
    }

    fn next_policy(&mut self, out: &mut Outbox) {
        let params = self.scenario.params;
        // The cheapest remaining policy from where the AUV is now (the order
        // can change as it moves; with `fixed` it is the configured order).
        let r = self.recovery.as_ref().expect("recovering");
        let remaining: Vec<PolicyKind> = r.queue.iter().copied().collect();
        let choice = self.sorted(&remaining, &r.failure).first().copied();
        let context = self.situation(&r.failure).context;
        let now = out.now.us;
        let r = self.recovery.as_mut().expect("recovering");
        r.queue.retain(|p| Some(*p) != choice);
        // Validation guarantees a satellite policy that always hands over; should
        // the queue still run dry, the satellite is the fallback of last resort.
        let kind = choice.unwrap_or(PolicyKind::Satellite);
        r.runs.push((context, kind, now));
        let (star_phase, star_first) = if kind == PolicyKind::StarGoto {
            let mut rng =
                stream(self.scenario.seed, self.episode as u64, self.id as u64, Purpose::Star, self.star_draws);
            self.star_draws += 1;
            (rng.random::<f64>(), rng.random_range(0..policy::STAR_POINTS))
        } else {
            (0.0, 0)
        };
        let input = PolicyInput {
            target: r.failure.target,
            partner: r.failure.partner,
            position: self.pos,
            star_phase,
            star_first,
            star_radius_km: self.scenario.star_radius_km(),
        };
        r.program = policy::program(kind, &input, &params);
        r.op = 0;
        r.source = Source::Policy(kind);
        self.stats.count_policy(kind);
        out.trace("policy", || format!("running {}", kind.name()));
        self.mark(out, TrackEvent::Policy, TrackActivity::Surfaced, |t| {
            t.to = Some([input.target.x, input.target.y]);
            t.partner = input.partner;
        });
    }

    fn finish_recovery_op(&mut self, outcome: Outcome, out: &mut Outbox) {
        let r = self.recovery.as_mut().expect("recovering");
        let f = r.failure;
        match outcome {
            Outcome::Linked(j) if f.kind == RationaleKind::CanConnect && j.covers(f.partner) => {
                return self.recovered(out)
            }
            Outcome::Reply(Order::Failed) => {
                // No reply reached the AUV: the rationale still fails; start again.
                out.trace("rationale_failed", || format!("{}: the satellite session failed", f.kind.name()));
                self.mark_failure(&f, out);
                return self.algorithm1(f, out);
            }
            Outcome::Reply(order) => {
                let (program, completes) = match order {
                    Order::Connect { partner, limit_us } => (vec![Op::Connect { partner, limit_us }], false),
                    Order::GotoConnect { target, partner, limit_us } => {
                        (vec![Op::Goto(target.into()), Op::Connect { partner, limit_us }], false)
                    }
                    Order::ProceedAt { t_rel_us } => (vec![Op::HoldUntil(t_rel_us)], true),
                    Order::GotoGoOn { target } => (vec![Op::Goto(target.into())], true),
                    // Hold by satellite (docs/DECISIONS.md 61): the reply to
                    // this second call replaces the program.
                    Order::CallAgain => (vec![Op::Satellite], false),
                    Order::Failed => unreachable!("handled above"),
                    Order::Resume { .. } => unreachable!("the planner resumes only a rejoining AUV"),
                };
                out.trace_with("orders", || (order_facts(&order), describe(&order)));
                r.program = program;
                r.op = 0;
                r.source = Source::Planner { completes };
                self.mark(out, TrackEvent::Orders, TrackActivity::Surfaced, |_| {});
                return;
            }
            _ => {}
        }
        // AT and NEAR may hold again after any move.
        let holds = match f.kind {
            RationaleKind::At => at(self.pos, f.target, self.scenario.params.gps_tolerance),
            RationaleKind::Near => near(self.pos, f.target, f.tol),
            RationaleKind::CanConnect => false,
        };
        if holds {
            return self.recovered(out);
        }
        r.op += 1;
        if r.op < r.program.len() {
            return;
        }
        match r.source {
            Source::Planner { completes: true } => self.recovered(out),
            Source::Planner { completes: false } => {
                out.trace("rationale_failed", || format!("{}: planner-ordered CONNECT timed out", f.kind.name()));
                self.mark_failure(&f, out);
                self.algorithm1(f, out);
            }
            Source::Policy(kind) => {
                out.trace("policy_failed", || format!("{} did not restore {}", kind.name(), f.kind.name()));
                self.next_policy(out);
            }
        }
    }

    fn recovered(&mut self, out: &mut Outbox) {
        let r = self.recovery.take().expect("recovering");
        if self.scenario.cost == crate::scenario::CostFunction::Learned {
            for (context, policy, start) in &r.runs {
                let cost_s = (out.now.us - start) as f64 / 1e6;
                self.experience.push(Experience { context: *context, policy: *policy, cost_s });
            }
        }
        out.trace("recovered", || {
            format!("{} holds; plan resumes at step {}", r.failure.kind.name(), r.failure.resume)
        });
        self.pc = r.failure.resume;
        self.mark(out, TrackEvent::Recovered, TrackActivity::Surfaced, |_| {});
    }

    /// The track point of a failing rationale: its target P and partner.
    fn mark_failure(&self, f: &RationaleFailure, out: &mut Outbox) {
        self.mark(out, TrackEvent::RationaleFailed, TrackActivity::Surfaced, |t| {
            t.to = Some([f.target.x, f.target.y]);
            t.partner = f.partner;
        });
    }

    /// Where the hull is now: on a move, the point reached along its leg.
    fn hull_position(&self, now: Instant) -> DVec2 {
        match (self.activity, self.timer) {
            (Activity::Moving { to, .. }, Some(arrival)) => {
                let total = self.scenario.params.travel_us(self.pos.distance(to));
                let left = (arrival.us - now.us).clamp(0, total);
                if total == 0 {
                    to
                } else {
                    to + (self.pos - to) * (left as f64 / total as f64)
                }
            }
            _ => self.pos,
        }
    }

    /// Sends a request to the ocean or a gate, and keeps it in case that
    /// process restarts before it answers.
    fn request(&mut self, to: Role, body: Body, out: &mut Outbox) {
        if let Some(k) = gate_index(to) {
            self.last_request[k] = Some(body);
        }
        out.send(to.id(), body);
    }

    /// The ocean or a gate restarted (its fresh process's hello): if this
    /// AUV still waits on it, it sends its request again.
    fn peer_restarted(&mut self, from: Role, out: &mut Outbox) {
        let waits = matches!(
            (from, self.activity),
            (Role::Ocean, Activity::Surfacing)
                | (Role::Wifi, Activity::Listening)
                | (Role::Satellite, Activity::Satellite | Activity::Rejoining)
        );
        if let (true, Some(k)) = (waits, gate_index(from)) {
            if let Some(body) = self.last_request[k] {
                out.trace("resend", || format!("{} to the restarted {from}", body.name()));
                out.send(from.id(), body);
            }
        }
    }

    /// The fault plan's `restart`: the mission computer goes down. The hull
    /// stops where it is; its log goes to the planner, and the gates forget
    /// its listen and session.
    fn crash(&mut self, out: &mut Outbox) {
        let position = self.hull_position(out.now);
        // The rest of an interrupted leg is never flown.
        if let Activity::Moving { to, submerged } = self.activity {
            let unflown = position.distance(to);
            if submerged {
                self.stats.submerged_km -= unflown;
            } else {
                self.stats.surfaced_km -= unflown;
            }
        }
        // A CONNECT whose link has formed is complete for the partners (they
        // finish it c_w later without this AUV), so it is complete in the log
        // too: the fresh process goes on after it instead of waiting at P for
        // partners that have left (explore: tests/regressions/restart-while-linked.toml).
        let step = match (self.activity, &self.recovery) {
            (Activity::Linked { partner }, Some(r))
                if r.failure.kind == RationaleKind::CanConnect && partner.covers(r.failure.partner) =>
            {
                r.failure.resume
            }
            (Activity::Linked { .. }, None) => (self.pc + 1).min(self.steps().len().saturating_sub(1)),
            _ => self.pc,
        };
        let log = MissionLog {
            step: step as u32,
            position: position.into(),
            surfacings: self.surfacings,
            star_draws: self.star_draws as u32,
            replans: self.stats.replans,
            policy_runs: self.stats.policy_runs,
            surfaced_km: self.stats.surfaced_km,
            submerged_km: self.stats.submerged_km,
        };
        out.trace_with("crash", || {
            let words = format!("mission computer down at step {} at ({:.6}, {:.6})", self.pc, position.x, position.y);
            (Facts::at(position), words)
        });
        for to in [Role::Planner, Role::Wifi, Role::Satellite] {
            out.send(to.id(), Body::Crashed { log });
        }
        self.activity = Activity::Crashed;
        // The fresh process takes over two microsteps later, once the log
        // has reached the planner and the gates (their processes read it
        // before the dead process's ports are cleaned up).
        self.timer = Some(out.now.next_micro().next_micro());
        self.recovery = None;
        self.crash_at = None;
        out.restart = true;
    }

    /// A fresh process's first act: ask the planner, over the satellite, for
    /// its plan and position (one session of cost S).
    fn call_for_rejoin(&mut self, out: &mut Outbox) {
        self.activity = Activity::Rejoining;
        let mut uplink = self.uplink();
        uplink.rejoin = true;
        out.trace("rejoin", || "asking the planner for plan and position".to_string());
        self.request(Role::Satellite, Body::SatRequest { uplink }, out);
    }

    /// The planner's answer to a rejoin call.
    fn rejoined(&mut self, order: Order, out: &mut Outbox) {
        let log = match order {
            Order::Resume { log } => log,
            Order::Failed => {
                // The session failed (outage, drop): call again.
                out.trace_with("rejoin_failed", || (order_facts(&order), describe(&order)));
                return self.call_for_rejoin(out);
            }
            // The answer to a call the crashed process made: not for this one.
            _ => return out.trace("unexpected", || format!("stale reply while rejoining: {order:?}")),
        };
        self.pc = log.step as usize;
        self.pos = log.position.into();
        self.surfacings = log.surfacings;
        self.star_draws = log.star_draws as u64;
        self.stats.replans = log.replans;
        self.stats.policy_runs = log.policy_runs;
        self.stats.surfaced_km = log.surfaced_km;
        self.stats.submerged_km = log.submerged_km;
        self.activity = Activity::Idle;
        out.trace_with("rejoined", || {
            (Facts::at(self.pos), format!("resuming step {} at ({:.6}, {:.6})", self.pc, self.pos.x, self.pos.y))
        });
        self.mark(out, TrackEvent::Rejoined, TrackActivity::Surfaced, |_| {});
        self.run(out);
    }

    fn on_message(&mut self, m: &Envelope, out: &mut Outbox) {
        if let Body::Crashed { .. } = m.body {
            return self.peer_restarted(Role::of(m.from), out);
        }
        let outcome = match (m.body, self.activity) {
            (Body::Surfaced { position }, Activity::Surfacing) => {
                self.pos = position.into();
                out.trace_with("surfaced", || {
                    (Facts::at(self.pos), format!("at ({:.6}, {:.6})", self.pos.x, self.pos.y))
                });
                let d = self.pos - self.leg_target;
                self.mark(out, TrackEvent::Surfaced, TrackActivity::Surfaced, |t| t.displaced = Some([d.x, d.y]));
                Outcome::Completed
            }
            (Body::Linked { partner, complete_us }, Activity::Listening) => {
                self.link = partner;
                self.activity = Activity::Linked { partner };
                self.timer = Some(out.now.schedule(complete_us));
                self.mark(out, TrackEvent::Linked, TrackActivity::Linked, |t| t.partner = partner);
                return;
            }
            (Body::ListenExpired { .. }, Activity::Listening) => {
                self.mark(out, TrackEvent::ListenExpired, TrackActivity::Surfaced, |_| {});
                Outcome::Expired
            }
            (Body::Reply { order, .. }, Activity::Satellite) => {
                self.mark(out, TrackEvent::SessionEnd, TrackActivity::Surfaced, |_| {});
                Outcome::Reply(order)
            }
            (Body::Reply { order, .. }, Activity::Rejoining) => return self.rejoined(order, out),
            (body, activity) => {
                out.trace("unexpected", || format!("{} while {activity:?}", body.name()));
                // Not a state the protocol allows: the sender broke it.
                let (from, sent, me) = (Role::of(m.from), m.sent, self.id);
                out.violation(|| {
                    format!(
                        "protocol violation by {from}: a {} message sent at {sent} reached auv:{me} while it \
                         expects none ({activity:?})",
                        body.name()
                    )
                });
                return;
            }
        };
        self.finish(outcome, out);
        self.run(out);
    }

    fn on_timer(&mut self, out: &mut Outbox) {
        self.timer = None;
        let outcome = match self.activity {
            Activity::Moving { to, submerged: true } => {
                self.surfacings += 1;
                self.activity = Activity::Surfacing;
                self.leg_target = to;
                out.track(|| {
                    let mut t = Track::at(self.id, TrackEvent::Surfacing, TrackActivity::Surfacing, self.mode(), to);
                    t.to = Some([to.x, to.y]);
                    t
                });
                let dive_us = self.scenario.params.travel_us(self.pos.distance(to));
                self.request(
                    Role::Ocean,
                    Body::Surfacing { target: to.into(), count: self.surfacings, from: self.pos.into(), dive_us },
                    out,
                );
                return;
            }
            Activity::Moving { to, submerged: false } => {
                self.pos = to;
                self.mark(out, TrackEvent::Arrived, TrackActivity::Surfaced, |_| {});
                Outcome::Completed
            }
            Activity::Linked { partner } => {
                out.trace_with("connected", || {
                    (Facts::naming(partner), format!("CONNECT with {} complete", partner.names()))
                });
                self.mark(out, TrackEvent::Connected, TrackActivity::Surfaced, |t| t.partner = partner);
                Outcome::Linked(partner)
            }
            Activity::Holding => {
                self.mark(out, TrackEvent::Released, TrackActivity::Surfaced, |_| {});
                Outcome::Completed
            }
            other => {
                out.trace("unexpected", || format!("timer while {other:?}"));
                return;
            }
        };
        self.finish(outcome, out);
        self.run(out);
    }
}

/// Where [`Auv::request`] keeps the last request to a process.
fn gate_index(role: Role) -> Option<usize> {
    match role {
        Role::Ocean => Some(0),
        Role::Wifi => Some(1),
        Role::Satellite => Some(2),
        _ => None,
    }
}

/// AT (eq. 2 with the GPS tolerance).
fn at(pos: DVec2, l: DVec2, g: f64) -> bool {
    (pos.x - l.x).abs() <= g && (pos.y - l.y).abs() <= g
}

/// NEAR (eq. 3).
fn near(pos: DVec2, l: DVec2, tol: DVec2) -> bool {
    (pos.x - l.x).abs() < tol.x && (pos.y - l.y).abs() < tol.y
}

impl Federate for Auv {
    fn begin_episode(&mut self, episode: u32, out: &mut Outbox) {
        let id = self.id;
        let costs = self.costs.take();
        *self = Auv::new(id, self.scenario.clone());
        self.costs = costs;
        self.episode = episode;
        self.crash_at = self.scenario.restart_at(episode, id);
        self.mark(out, TrackEvent::Start, TrackActivity::Surfaced, |_| {});
        self.run(out);
    }

    /// A fresh process: nothing of the crashed one but what was durable (the
    /// episode's policy outcomes, `restore`d just before) and the learned
    /// table its host gives it (`set_costs`, also just before).
    fn rejoin(&mut self, episode: u32, out: &mut Outbox) {
        let id = self.id;
        let (experience, costs) = (std::mem::take(&mut self.experience), self.costs.take());
        *self = Auv::new(id, self.scenario.clone());
        (self.experience, self.costs) = (experience, costs);
        self.episode = episode;
        self.call_for_rejoin(out);
    }

    fn advance(&mut self, inbox: &[Envelope], out: &mut Outbox) {
        if self.crash_at.is_some_and(|t| out.now.us >= t) && self.activity != Activity::Done {
            // Nothing is due to it at this instant (the hosts hold it back).
            return self.crash(out);
        }
        for m in inbox {
            self.on_message(m, out);
        }
        if self.timer.is_some_and(|t| t <= out.now) {
            self.on_timer(out);
        }
    }

    fn set_costs(&mut self, table: Arc<CostTable>) {
        self.costs = Some(table);
    }

    /// With `learned` costs, the policy outcomes of this episode so far are
    /// kept in non-volatile memory: a restarted AUV still learns from them
    /// (the learned table itself lives in the host, docs/FAULTS.md).
    fn durable_log(&self) -> Option<serde_json::Value> {
        self.costs.as_ref().and_then(|_| serde_json::to_value(&self.experience).ok())
    }

    fn restore(&mut self, log: serde_json::Value) -> Result<(), crate::federate::RestoreError> {
        self.experience = super::read_log(log)?;
        Ok(())
    }

    fn take_experience(&mut self) -> Vec<Experience> {
        std::mem::take(&mut self.experience)
    }

    fn finished(&self) -> bool {
        self.activity == Activity::Done
    }

    fn next_event(&self) -> Option<Instant> {
        match self.crash_at {
            Some(t) if self.activity != Activity::Done => {
                Some(self.timer.map_or(Instant::new(t, 0), |timer| timer.min(Instant::new(t, 0))))
            }
            _ => self.timer,
        }
    }

    fn episode_stats(&self) -> FedStats {
        FedStats::Auv { id: self.id, stats: self.stats.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::Context;

    /// A restarted AUV's fresh process keeps what was durable: the
    /// episode's policy outcomes so far (restored from the crashed
    /// process's log) and the learned table its host gives it, so it goes
    /// on sorting by the table and the learner still gets those outcomes
    /// (docs/FAULTS.md). It once threw both away in `rejoin`.
    #[test]
    fn a_fresh_process_keeps_the_restored_outcomes_and_the_table() {
        let text = "[replan]\npolicies = [\"R-GOTO\", \"R-SATELLITE\"]\ncost = \"learned\"\n";
        let scenario = Arc::new(Scenario::from_toml(text, std::path::Path::new(".")).unwrap());
        let outcome = Experience {
            context: Context::new(RationaleKind::CanConnect, 2, 0.3),
            policy: PolicyKind::Goto,
            cost_s: 420.0,
        };
        let mut crashed = Auv::new(1, scenario.clone());
        crashed.set_costs(Arc::new(CostTable::default()));
        crashed.experience.push(outcome);
        let log = crashed.durable_log().expect("learned costs keep a durable log");

        let mut fresh = Auv::new(1, scenario);
        fresh.set_costs(Arc::new(CostTable::default()));
        fresh.restore(log).unwrap();
        let mut out = Outbox::new(Role::Auv(1).id(), 0, false);
        fresh.rejoin(0, &mut out);
        assert!(fresh.costs.is_some(), "the fresh process sorts by the learned table");
        assert_eq!(fresh.take_experience(), vec![outcome]);
    }
}
