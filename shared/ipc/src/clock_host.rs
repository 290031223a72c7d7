//! The clock-master process: runs the [`Scheduler`] over iceoryx2 (many
//! episodes in flight, each with its own time), and watches every round with
//! a wall-clock budget.

use super::codec;
use super::control::{ClockLine, ControlOut};
use super::parts::{clock_error_path, parts_dir, write_clock_report, ClockReport};
use super::services::{config, node, send_slice, slice_publisher, Sizing, Srv};
use super::wait::{waitset, WaitMode, Waiter};
use super::wall_faults::WallFaults;
use super::wire::{DoneHeader, GrantHeader, WireGrantEntry, WireReport, CLOCK, HELLO_ROUND, PROTOCOL_VERSION};
use super::Ctx;
use auvsim_core::campaign::Campaign;
use auvsim_core::clock::{FedSet, Scheduler};
use auvsim_core::ids::{FedId, Role};
use auvsim_core::prefetch::{Stage, AHEAD as PREFETCH_AHEAD};
use auvsim_core::run_output::Traffic;
use iceoryx2::node::NodeView;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Default number of episodes kept in flight.
pub const DEFAULT_IN_FLIGHT: usize = 4096;

/// Command-line arguments of the clock process.
#[derive(Clone, Debug, clap::Parser)]
pub struct ClockArgs {
    /// The run's out folder (holds `campaign.json`; parts are written below it).
    #[arg(long)]
    pub run_dir: PathBuf,
    /// The run's iceoryx2 prefix.
    #[arg(long)]
    pub prefix: String,
    /// How the clock waits for the federates' answers.
    #[arg(long, value_enum, default_value = "block")]
    pub wait: WaitMode,
    /// Wall-clock budget for one round; a federate that has not answered by then is reported hung.
    #[arg(long, default_value_t = 2000)]
    pub round_timeout_ms: u64,
    /// Wall-clock budget for every process to start and say hello.
    #[arg(long, default_value_t = 20000)]
    pub startup_timeout_ms: u64,
    /// Episodes in flight at once.
    #[arg(long, default_value_t = DEFAULT_IN_FLIGHT)]
    pub in_flight: usize,
    /// Keep simulated time at most F × wall time (one episode in flight).
    #[arg(long)]
    pub rt_factor: Option<f64>,
    /// One group of slots instead of two rounds in flight (for measuring
    /// the pipeline; results are the same either way).
    #[arg(long, hide = true)]
    pub no_pipeline: bool,
    /// One instant per grant, never a chain (docs/PROTOCOL.md §3; results
    /// are the same either way). Also what `--rt-factor` does, which paces
    /// every granted instant.
    #[arg(long, hide = true)]
    pub no_chains: bool,
}

/// The launcher asked the clock to end the run in order (SIGTERM).
#[derive(Debug, thiserror::Error)]
#[error("stopped on the launcher's request")]
pub struct StopRequested;

/// Runs the clock; on failure writes the reason to `parts/clock.error`. A
/// stop the launcher asked for (SIGTERM) ends the run in order and is not a
/// failure. If the launcher is gone, nobody else can remove the run's
/// shared-memory files: the clock does, once its peers have exited.
pub fn run(args: &ClockArgs) -> anyhow::Result<()> {
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGTERM, stop.clone())?;
    let launcher = std::os::unix::process::parent_id();
    let written = std::cell::Cell::new(false);
    let result = run_inner(args, &stop, &written);
    let result = match result {
        Err(e) if e.downcast_ref::<StopRequested>().is_some() => Ok(()),
        other => other,
    };
    if let Err(e) = &result {
        // The first failure is the one named: one written before the
        // shutdown stays.
        if !written.get() {
            write_error(&args.run_dir, e);
        }
    }
    if std::os::unix::process::parent_id() != launcher {
        clean_up_orphaned_run(&args.prefix);
    }
    result
}

/// `parts/clock.error`, which the launcher quotes (best effort: the folder may be gone).
fn write_error(run_dir: &std::path::Path, e: &anyhow::Error) {
    let _ = std::fs::create_dir_all(parts_dir(run_dir));
    let _ = std::fs::write(clock_error_path(run_dir), cause(run_dir, e));
}

/// A federate the clock's grant did not reach: its process is gone or no
/// longer listens.
#[derive(Debug, thiserror::Error)]
#[error("{0} is not listening for grants (process gone?)")]
struct Unreachable(FedId);

/// How long the clock waits for a federate it could not reach to say why
/// it stopped: the federate drops its ports as its host returns, a moment
/// before its process writes `parts/<role>.error`.
const ITS_OWN_WORD: Duration = Duration::from_secs(1);

/// The run's failure as the launcher will name it. A federate that failed
/// by itself (a violation it detected, say) was its own cause: its error,
/// not "not listening", is what the clock reports.
fn cause(run_dir: &std::path::Path, e: &anyhow::Error) -> String {
    let Some(Unreachable(id)) = e.downcast_ref::<Unreachable>() else { return format!("{e:#}") };
    let stem = Role::of(*id).to_string().replace(':', "-");
    let deadline = std::time::Instant::now() + ITS_OWN_WORD;
    loop {
        // Its latest incarnation's error (`<stem>.error`, `<stem>.rN.error`).
        let own = std::fs::read_dir(parts_dir(run_dir)).ok().and_then(|dir| {
            dir.flatten()
                .filter(|f| {
                    let name = f.file_name().to_string_lossy().into_owned();
                    name.strip_prefix(&stem)
                        .is_some_and(|rest| rest == ".error" || rest.starts_with(".r") && rest.ends_with(".error"))
                })
                .filter_map(|f| Some((f.metadata().ok()?.modified().ok()?, f.path())))
                .max()
                // Capped: a federate's error file is its word, not a way to grow the clock.
                .and_then(|(_, path)| auvsim_core::input::read_text(&path, auvsim_core::input::SMALL).ok())
                .filter(|text| !text.trim().is_empty())
        });
        if let Some(text) = own {
            return text.trim().to_string();
        }
        if std::time::Instant::now() >= deadline {
            return format!("{e:#}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The launcher died without tearing the run down: wait (a few seconds at
/// most) until no other process of the run lives, then remove its files.
fn clean_up_orphaned_run(prefix: &str) {
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while others_with_prefix(prefix) && std::time::Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    super::cleanup::remove_prefix_files(prefix);
}

/// Whether a process other than this one has the run's prefix on its command line.
fn others_with_prefix(prefix: &str) -> bool {
    let me = std::process::id();
    let Ok(entries) = std::fs::read_dir("/proc") else { return false };
    entries.flatten().any(|e| {
        let pid: Option<u32> = e.file_name().to_str().and_then(|s| s.parse().ok());
        pid.is_some_and(|p| p != me)
            && std::fs::read(e.path().join("cmdline"))
                .is_ok_and(|c| c.split(|b| *b == 0).any(|arg| arg == prefix.as_bytes()))
    })
}

struct Link {
    publisher: Publisher<Srv, [WireGrantEntry], GrantHeader>,
    notifier: Notifier<Srv>,
}

/// The clock's iceoryx2 ends: grants out, reports in.
struct Ports<'a, 'g, 'ws, 'att> {
    links: &'a [Link],
    dones: &'a iceoryx2::port::subscriber::Subscriber<Srv, [WireReport], DoneHeader>,
    done_service: &'a iceoryx2::service::port_factory::publish_subscribe::PortFactory<Srv, [WireReport], DoneHeader>,
    /// Each done publisher bound to the process that owns it: a federate
    /// cannot report, or say hello, in another's name.
    senders: &'a std::cell::RefCell<crate::identity::Senders>,
    /// Every federate of the team.
    team: FedSet,
    waiter: &'a Waiter<'g, 'ws, 'att>,
    cfg: &'a iceoryx2::config::Config,
    wait: WaitMode,
    /// Waiting for reports is the clock's "waiting"; the rest is busy.
    busy_wait: &'a crate::wall::BusyWait,
    /// Protocol 1's done service: a hello there names both versions.
    legacy: &'a iceoryx2::port::subscriber::Subscriber<Srv, [super::services::V1Report], DoneHeader>,
}

/// The done samples a round still waits for: answers to the clock's
/// grants, and per federate the hand-overs announced to it (a count,
/// since a hand-over's answer may come before the report announcing it).
struct Pending {
    grants: FedSet,
    handoffs: Vec<i64>,
    /// How many entries of `handoffs` are not zero.
    open: usize,
}

impl Pending {
    fn add(&mut self, fed: FedId, n: i64) {
        if self.handoffs.len() <= fed.index() {
            self.handoffs.resize(fed.index() + 1, 0);
        }
        let count = &mut self.handoffs[fed.index()];
        let was_open = *count != 0;
        *count += n;
        match (was_open, *count != 0) {
            (false, true) => self.open += 1,
            (true, false) => self.open -= 1,
            _ => {}
        }
    }

    fn is_empty(&self) -> bool {
        self.grants.is_empty() && self.open == 0
    }

    /// Who the clock still waits for, for the timeout's message, and how
    /// many hand-over answers of theirs it still expects.
    fn missing(&self) -> (Vec<String>, String) {
        let mut missing: Vec<String> = self.grants.iter().map(|f| f.to_string()).collect();
        let mut owed = Vec::new();
        for (k, n) in self.handoffs.iter().enumerate() {
            if *n > 0 {
                let who = FedId(k as u16).to_string();
                owed.push(format!("{n} from {who}"));
                if !missing.contains(&who) {
                    missing.push(who);
                }
            }
        }
        let note =
            if owed.is_empty() { String::new() } else { format!("; hand-over answers owed: {}", owed.join(", ")) };
        (missing, note)
    }
}

/// What the clock does with one done sample's reports: (from, grantor,
/// reports) → the federates they hand slots over to.
type OnReport<'a> = dyn FnMut(FedId, u16, &[WireReport]) -> anyhow::Result<FedSet> + 'a;

/// A round granted and not yet collected.
struct InFlight {
    number: u64,
    woken: FedSet,
    /// The latest instant granted (for messages).
    latest: auvsim_core::time::Instant,
    t0: std::time::Instant,
    t0_mono: f64,
}

/// Done samples of the pipeline's other round that came while the clock
/// waited for this one, and buffers for the next samples.
#[derive(Default)]
struct Early {
    /// The other group's round in flight, whose reports may come first.
    round: Option<u64>,
    samples: Vec<(DoneHeader, Vec<WireReport>)>,
    spare: Vec<Vec<WireReport>>,
}

/// What the clock does while it waits: say it is alive, notice that the
/// launcher is gone, and between rounds (outside the shutdown) honour a
/// stop request.
struct Watch<'a> {
    control: &'a mut ControlOut,
    stop: &'a AtomicBool,
    launcher: u32,
    honour_stop: bool,
}

impl Watch<'_> {
    fn idle(&mut self) -> anyhow::Result<()> {
        self.control.alive();
        anyhow::ensure!(std::os::unix::process::parent_id() == self.launcher, "clock: the launcher is gone, exiting");
        Ok(())
    }

    /// Between rounds only: a round cut short would leave federates sending
    /// to peers that have already shut down.
    fn between_rounds(&mut self) -> anyhow::Result<()> {
        self.idle()?;
        if self.honour_stop && self.stop.load(Ordering::SeqCst) {
            return Err(StopRequested.into());
        }
        Ok(())
    }

    /// Sleeps `d` in heartbeat-sized naps (pacing, the fault plan's `slow`).
    fn nap(&mut self, d: Duration) -> anyhow::Result<()> {
        let until = std::time::Instant::now().checked_add(d);
        loop {
            self.between_rounds()?;
            let now = std::time::Instant::now();
            let left = until.map_or(Duration::MAX, |u| u.saturating_duration_since(now));
            if left.is_zero() {
                return Ok(());
            }
            std::thread::sleep(left.min(self.control.heartbeat()));
        }
    }
}

impl Ports<'_, '_, '_, '_> {
    /// Waits for one done sample from every federate in `expect` (the
    /// answers to the clock's grants) and one for every hand-over a report
    /// announces (docs/PROTOCOL.md §3: federates hand a slot over to each
    /// other within the round); `on_report` sees each sample's reports with
    /// who granted them ([`CLOCK`] or the federate that handed over) and
    /// returns the federates they hand over to. `at` only names the
    /// simulated time in errors. In the shutdown (`stale_ok`), reports of
    /// an earlier round (a round cut short by a stop) are skipped. With the
    /// pipeline, the other group's round may answer first: its samples
    /// wait in `early`.
    #[allow(clippy::too_many_arguments)]
    fn collect(
        &self,
        expect: FedSet,
        round: u64,
        at: &str,
        budget: Duration,
        watch: &mut Watch,
        stale_ok: bool,
        early: &mut Early,
        on_report: &mut OnReport<'_>,
    ) -> anyhow::Result<()> {
        let mut pending = Pending { grants: expect, handoffs: Vec::new(), open: 0 };
        let mut handle = |h: DoneHeader, reports: &[WireReport], pending: &mut Pending| -> anyhow::Result<()> {
            // Checked before use: a federate written elsewhere may send anything.
            anyhow::ensure!(
                self.team.contains(FedId(h.from)),
                "protocol error: a done sample names federate {} (field `from`), which is not in this team",
                h.from
            );
            let from = FedId(h.from);
            anyhow::ensure!(
                h.protocol == PROTOCOL_VERSION,
                "{from} speaks auvsim protocol {} but this clock speaks protocol {PROTOCOL_VERSION} \
                 (field `protocol` of its done header)",
                h.protocol
            );
            anyhow::ensure!(
                h.round == round,
                "protocol error: {from} answered round {} while the clock waited for round {round}",
                h.round
            );
            if h.grantor == CLOCK || round == HELLO_ROUND {
                anyhow::ensure!(
                    pending.grants.contains(from),
                    "protocol error: {from} answered round {round} twice (or was not granted in it)"
                );
                pending.grants.remove(from);
            } else {
                anyhow::ensure!(
                    self.team.contains(FedId(h.grantor)) && h.grantor != h.from,
                    "protocol error: {from} answers a hand-over by federate {} (field `grantor`), which is not \
                     another federate of this team",
                    h.grantor
                );
                pending.add(from, -1);
            }
            let handed = on_report(from, h.grantor, reports)?;
            for to in handed.iter() {
                pending.add(to, 1);
            }
            Ok(())
        };
        // What answered this round while the clock waited for the other one.
        if !early.samples.is_empty() {
            let mut k = 0;
            while k < early.samples.len() {
                if early.samples[k].0.round == round {
                    // In arrival order: with hand-overs a federate sends
                    // several samples in a round, and its later report for
                    // a slot must win (a `swap_remove` here lost timers).
                    let (h, reports) = early.samples.remove(k);
                    handle(h, &reports, &mut pending)?;
                    early.spare.push(reports);
                } else {
                    k += 1;
                }
            }
        }
        while !pending.is_empty() {
            let spare = &mut early.spare;
            let poll = || {
                Ok(self.dones.receive().ctx("receive done")?.map(|s| {
                    let h: DoneHeader = *s.user_header();
                    let mut reports = spare.pop().unwrap_or_default();
                    reports.clear();
                    reports.extend_from_slice(s.payload());
                    (h, reports, s.header().publisher_id())
                }))
            };
            let mut idle = || {
                watch.idle()?;
                if round == HELLO_ROUND {
                    if let Some(why) = super::services::legacy_hello(self.legacy)? {
                        anyhow::bail!("protocol error: {why}");
                    }
                }
                Ok(())
            };
            let got = self.busy_wait.waiting(|| self.waiter.until(poll, budget, &mut idle))?;
            if let Some((h, _, publisher)) = &got {
                // Before anything the sample says is believed.
                self.senders
                    .borrow_mut()
                    .check(self.done_service, *publisher, h.from)
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
            }
            match got.map(|(h, reports, _)| (h, reports)) {
                Some((h, reports)) if early.round == Some(h.round) && h.round != round => {
                    early.samples.push((h, reports));
                }
                Some((h, reports)) if stale_ok && h.round != round => early.spare.push(reports),
                Some((h, reports)) => {
                    handle(h, &reports, &mut pending)?;
                    early.spare.push(reports);
                }
                None => {
                    let (missing, owed) = pending.missing();
                    let dead = dead_nodes(self.cfg);
                    let phase = if round == HELLO_ROUND { "start-up".to_string() } else { format!("round {round}") };
                    anyhow::bail!(
                        "{} did not answer within {} ms at simulated time {at} ({phase}){owed}{}",
                        missing.join(", "),
                        budget.as_millis(),
                        if dead.is_empty() {
                            String::new()
                        } else {
                            format!("; dead iceoryx2 nodes: {}", dead.join(", "))
                        }
                    );
                }
            }
        }
        Ok(())
    }

    fn grant(&self, header: GrantHeader, entries: &[WireGrantEntry], id: FedId) -> anyhow::Result<()> {
        let link = &self.links[id.index()];
        let reached = send_slice(&link.publisher, header, entries)?;
        if reached != 1 {
            return Err(Unreachable(id).into());
        }
        if self.wait.notifies() {
            link.notifier.notify().ctx("notify federate")?;
        }
        Ok(())
    }
}

fn run_inner(args: &ClockArgs, stop: &AtomicBool, written: &std::cell::Cell<bool>) -> anyhow::Result<()> {
    let round_budget = Duration::from_millis(args.round_timeout_ms);
    let startup_budget = Duration::from_millis(args.startup_timeout_ms);
    let campaign = Campaign::load(&args.run_dir.join(auvsim_core::campaign::FILE))?;
    let roles = Role::all(campaign.max_auvs());
    let sizing = Sizing::new(campaign.max_auvs());
    let cfg = config(&args.prefix)?;
    let node = node(&cfg, "clock")?;

    let mut links = Vec::new();
    let mut keep_alive = Vec::new();
    for r in &roles {
        let ps = sizing.grant(&node, r.id())?;
        let ev = sizing.grant_event(&node, r.id())?;
        links.push(Link {
            publisher: slice_publisher(&ps)?,
            notifier: ev.notifier_builder().create().ctx("grant notifier")?,
        });
        keep_alive.push((ps, ev));
    }
    let done_service = sizing.done(&node)?;
    let dones = done_service.subscriber_builder().create().ctx("done subscriber")?;
    let done_event = sizing.done_event(&node)?;
    let done_listener = done_event.listener_builder().create().ctx("done listener")?;
    let (v1_done, _v1_done_event) = sizing.v1_done(&node)?;
    let legacy = v1_done.subscriber_builder().create().ctx("protocol-1 hello subscriber")?;
    let ws = waitset()?;
    let guard = ws.attach_notification(&done_listener).ctx("attach done listener")?;
    let waiter = Waiter { mode: args.wait, waitset: &ws, guard: &guard, listener: &done_listener };
    let busy_wait = crate::wall::BusyWait::default();
    let all = FedSet::of(roles.iter().map(|r| r.id()));
    let senders = std::cell::RefCell::new(crate::identity::Senders::default());
    let ports = Ports {
        links: &links,
        dones: &dones,
        done_service: &done_service,
        senders: &senders,
        team: all,
        waiter: &waiter,
        cfg: &cfg,
        wait: args.wait,
        busy_wait: &busy_wait,
        legacy: &legacy,
    };

    // Tell the launcher the clock's services exist: federates may start.
    let mut control = ControlOut::new(round_budget);
    control.send(ClockLine::Ready);
    let launcher = std::os::unix::process::parent_id();
    let mut watch = Watch { control: &mut control, stop, launcher, honour_stop: true };

    ports.collect(
        all,
        HELLO_ROUND,
        "0 s",
        startup_budget,
        &mut watch,
        false,
        &mut Early::default(),
        &mut |_, _, _| Ok(FedSet::EMPTY),
    )?;
    // Connect to every federate's grant subscriber now, saying ALIVE
    // between: made by the first grant instead, the connections of a team
    // of 250 took longer than a round's budget without a word.
    for link in &links {
        use iceoryx2::port::update_connections::UpdateConnections;
        link.publisher.update_connections().map_err(|e| anyhow::anyhow!("grant publisher: {e:?}"))?;
        link.notifier.update_connections().map_err(|e| anyhow::anyhow!("grant notifier: {e:?}"))?;
        watch.idle()?;
    }

    let mut clock = Clock::new(&campaign, roles.len(), args);
    let outcome = clock.run(&ports, &mut watch, round_budget, startup_budget);
    if let Err(e) = &outcome {
        // Written before the shutdown: a federate that fails because of
        // it (a peer already gone) must not be taken for the cause.
        if e.downcast_ref::<StopRequested>().is_none() {
            write_error(&args.run_dir, e);
            written.set(true);
        }
    }

    // Whatever ended the rounds, every living federate is told to shut
    // down, so it writes what it has and exits by itself. After a failure
    // this is best effort, briefly.
    watch.honour_stop = false;
    watch.control.send(ClockLine::Ending);
    let shutdown = GrantHeader::shutdown(clock.scheduler.clock_rounds + 1);
    let living = all.minus(clock.dead);
    let budget = if outcome.is_ok() { round_budget } else { round_budget.min(Duration::from_millis(500)) };
    let mut ended = living.iter().try_for_each(|id| ports.grant(shutdown, &[], id));
    if ended.is_ok() {
        let mut early = Early::default();
        ended =
            ports.collect(living, shutdown.round, "the end", budget, &mut watch, true, &mut early, &mut |_, _, _| {
                Ok(FedSet::EMPTY)
            });
    }
    clock.traffic.instants_granted = clock.scheduler.instants_granted;
    clock.traffic.clock_rounds = clock.scheduler.clock_rounds;
    clock.traffic.count("handover", clock.scheduler.handoffs);
    let report = ClockReport {
        traffic: clock.traffic,
        round_latency_us: clock.rounds_hist.percentiles(),
        in_flight: clock.in_flight,
        timing: Some(busy_wait.report("clock")),
        round_histogram: clock.rounds_hist,
        realtime: clock.pacer.map(|p| p.report),
        failed_episode: clock.failed_episode,
    };
    write_clock_report(&args.run_dir, &report)?;
    clock.timeline.write(&crate::parts::timeline_path(&args.run_dir, None, 0), "clock")?;
    outcome.and(ended)
}

/// The clock's state over the rounds of a campaign.
struct Clock<'c> {
    campaign: &'c Campaign,
    scheduler: Scheduler,
    in_flight: usize,
    /// Federates lost for good (never granted again).
    dead: FedSet,
    traffic: Traffic,
    rounds_hist: auvsim_core::timing::LatencyHistogram,
    pacer: Option<Pacer>,
    cell_left: Vec<u32>,
    /// The fault plan's pause and slow.
    wall: WallFaults,
    /// `--no-pipeline`.
    no_pipeline: bool,
    /// The episode whose failure ended the run.
    failed_episode: Option<(u32, u32)>,
    /// Reused buffer of a round's grant entries in wire form.
    wire: Vec<WireGrantEntry>,
    timeline: crate::timeline::Recorder,
}

impl<'c> Clock<'c> {
    fn new(campaign: &'c Campaign, n_feds: usize, args: &ClockArgs) -> Self {
        let cells = campaign.cells.iter().map(|c| c.scenario.clone()).collect();
        // A killed process takes every episode in flight with it: with a fault
        // plan, episodes run one at a time so the loss happens at its simulated time only.
        let in_flight = if campaign.cells.iter().any(|c| c.scenario.has_process_deaths()) || args.rt_factor.is_some() {
            1
        } else {
            args.in_flight
        };
        Clock {
            campaign,
            scheduler: {
                let s = Scheduler::new(n_feds, in_flight, campaign.work(), cells);
                let s = if args.no_chains || args.rt_factor.is_some() { s.without_chains() } else { s };
                match auvsim_core::chain::hand_overs(campaign, args.in_flight, args.rt_factor.is_some()) {
                    true => s,
                    false => s.without_handovers(),
                }
            },
            in_flight,
            dead: FedSet::EMPTY,
            traffic: Traffic::default(),
            rounds_hist: Default::default(),
            pacer: args.rt_factor.map(Pacer::new),
            cell_left: campaign.cells.iter().map(|c| c.runs()).collect(),
            wall: WallFaults::new(campaign, n_feds),
            no_pipeline: args.no_pipeline,
            failed_episode: None,
            wire: Vec::new(),
            timeline: crate::timeline::Recorder::new(campaign.tracing(), 0),
        }
    }

    /// Runs rounds until the campaign is done, fails, or a stop is asked for.
    ///
    /// With the pipeline ([`Clock::pipelined`]) the slots are split in two
    /// groups, each with its own round in flight: while the federates work
    /// on one group's round, the clock collects the other's reports and
    /// computes its next round, so neither side waits for the other's serial
    /// part. Each group's rounds still follow the protocol one after the
    /// other (a round is granted only after every report of the group's
    /// previous round), and the sequence of rounds is fixed by the campaign
    /// alone, so results are what one group would give.
    fn run(
        &mut self,
        ports: &Ports<'_, '_, '_, '_>,
        watch: &mut Watch,
        round_budget: Duration,
        startup_budget: Duration,
    ) -> anyhow::Result<()> {
        let k = self.scheduler.in_flight();
        let groups: Vec<std::ops::Range<usize>> =
            if self.pipelined() { vec![0..k / 2, k / 2..k] } else { std::iter::once(0..k).collect() };
        let mut rounds: Vec<auvsim_core::clock::Round> = groups.iter().map(|_| Default::default()).collect();
        let mut flying: Vec<Option<InFlight>> = groups.iter().map(|_| None).collect();
        let mut early = Early::default();
        loop {
            for g in 0..groups.len() {
                if let Some(f) = flying[g].take() {
                    early.round = flying.iter().flatten().map(|o| o.number).next();
                    // A process's first round maps every peer's shared memory
                    // (a gate of a big team: hundreds of segments): it gets
                    // the start-up budget.
                    let first = f.number <= groups.len() as u64;
                    // The start-up rounds are over a few rounds on (the
                    // launcher's watchdog waits for this, ClockLine::Running).
                    let settled = f.number == 4 * groups.len() as u64;
                    let budget = if first { startup_budget } else { round_budget };
                    self.finish(f, &rounds[g], ports, watch, budget, &mut early)?;
                    if settled {
                        watch.control.send(ClockLine::Running);
                    }
                }
                // A stop, or a failure, waits for the other group's round:
                // federates must not send to peers that already shut down.
                if let Err(e) = watch.between_rounds() {
                    self.land(&mut flying, &rounds, ports, watch, round_budget, &mut early)?;
                    return Err(e);
                }
                let number = self.scheduler.clock_rounds + 1;
                match self.scheduler.next_round_of(groups[g].clone(), &mut rounds[g]) {
                    Ok(true) => {}
                    Ok(false) => continue,
                    Err(e) => {
                        self.land(&mut flying, &rounds, ports, watch, round_budget, &mut early)?;
                        // Federates still hand over the failed episode's trace.
                        self.failed_episode = e.episode();
                        if let Some(round) = self.scheduler.abandon() {
                            let number = self.scheduler.clock_rounds;
                            let _ = self.exchange(&round, number, ports, watch, round_budget);
                        }
                        return Err(e.into());
                    }
                }
                debug_assert_eq!(number, self.scheduler.clock_rounds);
                let round = &rounds[g];
                self.wall.fire(self.campaign, &self.scheduler, round, watch.control);
                if !self.wall.clock_delay().is_zero() {
                    watch.nap(self.wall.clock_delay())?;
                }
                self.restarts(round, ports, watch, startup_budget)?;
                if let Some(p) = &mut self.pacer {
                    // Pacing is waiting too.
                    let hold = p.before(round);
                    ports.busy_wait.add_wait(hold);
                    watch.nap(hold)?;
                }
                flying[g] = Some(self.grant(round, number, ports)?);
            }
            if flying.iter().all(Option::is_none) {
                return Ok(());
            }
        }
    }

    /// Collects every round still in flight.
    fn land(
        &mut self,
        flying: &mut [Option<InFlight>],
        rounds: &[auvsim_core::clock::Round],
        ports: &Ports<'_, '_, '_, '_>,
        watch: &mut Watch,
        budget: Duration,
        early: &mut Early,
    ) -> anyhow::Result<()> {
        for g in 0..flying.len() {
            if let Some(f) = flying[g].take() {
                early.round = flying.iter().flatten().map(|o| o.number).next();
                self.finish(f, &rounds[g], ports, watch, budget, early)?;
            }
        }
        Ok(())
    }

    /// Whether the slots run as two groups with a round in flight each: with
    /// many episodes in flight and no fault or pacing that acts on the
    /// wall clock between rounds. The hidden flag `--no-pipeline` turns it
    /// off (for measurements; results are the same either way).
    fn pipelined(&self) -> bool {
        self.scheduler.in_flight() >= 2 && !self.wall.any() && self.pacer.is_none() && !self.no_pipeline
    }

    /// Grants a round to every federate with entries and collects their reports.
    fn exchange(
        &mut self,
        round: &auvsim_core::clock::Round,
        number: u64,
        ports: &Ports<'_, '_, '_, '_>,
        watch: &mut Watch,
        budget: Duration,
    ) -> anyhow::Result<()> {
        let f = self.grant(round, number, ports)?;
        self.finish(f, round, ports, watch, budget, &mut Early::default())
    }

    /// Sends a round's grants (one sample per federate with entries).
    fn grant(
        &mut self,
        round: &auvsim_core::clock::Round,
        number: u64,
        ports: &Ports<'_, '_, '_, '_>,
    ) -> anyhow::Result<InFlight> {
        let t0 = std::time::Instant::now();
        let t0_mono = crate::timeline::monotonic_us();
        let mut woken = FedSet::EMPTY;
        let mut latest = auvsim_core::time::Instant::ZERO;
        for (k, entries) in round.entries.iter().enumerate() {
            if entries.is_empty() {
                continue;
            }
            woken.insert(FedId(k as u16));
            latest = entries.iter().map(|e| e.at).fold(latest, |a, b| a.max(b));
            self.traffic.count("grant", entries.len() as u64);
            self.wire.clear();
            self.wire.extend(entries.iter().map(codec::encode_entry));
            self.timeline.flow("grant", crate::timeline::flow_id(number, k as u16, false), true);
            ports.grant(GrantHeader::round(number, self.wall.delay_us(k)), &self.wire, FedId(k as u16))?;
        }
        Ok(InFlight { number, woken, latest, t0, t0_mono })
    }

    /// Collects a granted round's reports, then what follows a round.
    fn finish(
        &mut self,
        f: InFlight,
        round: &auvsim_core::clock::Round,
        ports: &Ports<'_, '_, '_, '_>,
        watch: &mut Watch,
        budget: Duration,
        early: &mut Early,
    ) -> anyhow::Result<()> {
        let number = f.number;
        let at = format!("{:.6} s", f.latest.secs());
        let mut reports = 0u64;
        let scheduler = &mut self.scheduler;
        let timeline = &mut self.timeline;
        let team = ports.team;
        ports.collect(f.woken, number, &at, budget, watch, false, early, &mut |from, grantor, answers| {
            let mut handed = FedSet::EMPTY;
            let mut take = |i: usize| -> anyhow::Result<()> {
                // The slots a few reports ahead: their records, then their
                // keepers (auvsim_core::prefetch, as the federate hosts do).
                if let Some(w) = answers.get(i + 2 * PREFETCH_AHEAD) {
                    scheduler.prefetch(w.slot, Stage::Record);
                }
                if let Some(w) = answers.get(i + PREFETCH_AHEAD) {
                    scheduler.prefetch(w.slot, Stage::Contents);
                }
                let w = &answers[i];
                let window = scheduler.window(w.slot).ok_or_else(|| {
                    anyhow::anyhow!("{from}: a report for slot {}, which runs no episode (field `slot`)", w.slot)
                })?;
                let r = codec::decode_report(w, window, team).map_err(|e| anyhow::anyhow!("{from}: a report: {e}"))?;
                if r.handed_off {
                    handed = handed.union(r.sent_to);
                }
                reports += 1;
                scheduler.report(from, &r);
                Ok(())
            };
            if grantor != CLOCK {
                // A hand-over's answer: the receiver checked who handed
                // over and why (its messages); the window bounds the rest.
                (0..answers.len()).try_for_each(&mut take)?;
                return Ok(handed);
            }
            timeline.flow("report", crate::timeline::flow_id(number, from.0, true), false);
            // One report per entry that asks for one, in the entries' order.
            let mut asked = round.entries[from.index()].iter().filter(|e| e.kind.reports());
            let n_asked = asked.clone().count();
            anyhow::ensure!(
                answers.len() == n_asked,
                "{from} sent {} reports for {n_asked} grant entries that ask for one (round {number})",
                answers.len()
            );
            for (i, w) in answers.iter().enumerate() {
                let entry = asked.next().expect("counted");
                anyhow::ensure!(
                    w.slot == entry.slot,
                    "{from}: a report for slot {} answers the entry of slot {} (field `slot`)",
                    w.slot,
                    entry.slot
                );
                take(i)?;
            }
            Ok(handed)
        })?;
        self.traffic.count("done", reports);
        let args = serde_json::json!({ "woken": f.woken.len(), "reports": reports, "at": at });
        self.timeline.span(format!("round {number}"), "round", f.t0_mono, crate::timeline::monotonic_us(), args);
        self.rounds_hist.add(f.t0.elapsed().as_secs_f64() * 1e6);
        for fed in &round.lost {
            // Killed only now, after the round: its process has flushed
            // every episode it finished (an `End` may be in this round).
            self.dead.insert(*fed);
            watch.control.send(ClockLine::Kill(Role::of(*fed)));
        }
        // Progress for the launcher (not a result).
        if !round.finished.is_empty() {
            watch.control.send(ClockLine::Episodes(round.finished.len() as u32));
        }
        for (cell, _) in &round.finished {
            let left = &mut self.cell_left[*cell as usize];
            *left -= 1;
            if *left == 0 {
                watch.control.send(ClockLine::Cell(*cell));
            }
        }
        Ok(())
    }

    /// The fault plan's restart: the launcher kills the process and starts a
    /// fresh one; simulated time waits for its hello.
    fn restarts(
        &mut self,
        round: &auvsim_core::clock::Round,
        ports: &Ports<'_, '_, '_, '_>,
        watch: &mut Watch,
        budget: Duration,
    ) -> anyhow::Result<()> {
        for (k, entries) in round.entries.iter().enumerate() {
            if let Some(e) = entries.iter().find(|e| matches!(e.kind, auvsim_core::clock::GrantKind::Rejoin { .. })) {
                let fed = FedId(k as u16);
                watch.control.send(ClockLine::Restart(Role::of(fed)));
                let at = format!("{:.6} s", e.at.secs());
                let mut early = Early::default();
                ports.collect(
                    FedSet::one(fed),
                    HELLO_ROUND,
                    &at,
                    budget,
                    watch,
                    false,
                    &mut early,
                    &mut |_, _, _| Ok(FedSet::EMPTY),
                )?;
            }
        }
        Ok(())
    }
}

/// `--rt-factor F`: holds each grant until wall time has caught up with
/// simulated time / F (from the episode's begin), and records how late the
/// grants came when the co-sim cannot keep up. One episode is in flight.
struct Pacer {
    report: auvsim_core::timing::RealTime,
    episode_start: std::time::Instant,
    warned: bool,
}

impl Pacer {
    fn new(factor: f64) -> Pacer {
        Pacer {
            report: auvsim_core::timing::RealTime { factor, ..Default::default() },
            episode_start: std::time::Instant::now(),
            warned: false,
        }
    }

    /// Returns how long to hold the round back (the caller sleeps).
    fn before(&mut self, round: &auvsim_core::clock::Round) -> Duration {
        use auvsim_core::clock::GrantKind;
        let entries = || round.entries.iter().flatten();
        if let Some(end) = entries().find(|e| e.kind == GrantKind::End) {
            self.report.paced_wall_s += self.episode_start.elapsed().as_secs_f64();
            self.report.target_wall_s += end.at.secs() / self.report.factor;
        }
        if entries().any(|e| matches!(e.kind, GrantKind::Begin { .. })) {
            self.episode_start = std::time::Instant::now();
        }
        let Some(at) = entries().filter(|e| e.kind == GrantKind::Advance).map(|e| e.at).max() else {
            return Duration::ZERO;
        };
        // Checked: an extreme factor must not overflow the wall clock.
        let ahead = Duration::try_from_secs_f64(at.secs() / self.report.factor).unwrap_or(Duration::MAX);
        let now = std::time::Instant::now();
        self.report.paced_grants += 1;
        let Some(target) = self.episode_start.checked_add(ahead) else { return ahead };
        if target > now {
            target - now
        } else {
            let lag = (now - target).as_secs_f64();
            self.report.max_lag_s = self.report.max_lag_s.max(lag);
            if lag > 1e-3 {
                self.report.late_grants += 1;
            }
            if lag > 1.0 && !self.warned {
                self.warned = true;
                eprintln!(
                    "warning: --rt-factor {}: the co-sim is {lag:.1} s behind at simulated {:.1} s",
                    self.report.factor,
                    at.secs()
                );
            }
            Duration::ZERO
        }
    }
}

/// p50, p90, p99 and max of wall-clock samples, read off the same HDR
/// record as every other percentile the project prints.
pub fn percentiles(xs: &mut [f64]) -> Option<[f64; 4]> {
    auvsim_core::timing::LatencyHistogram::of(xs).percentiles()
}

/// Names of this run's iceoryx2 nodes whose process has died.
pub fn dead_nodes(cfg: &iceoryx2::config::Config) -> Vec<String> {
    let mut dead = Vec::new();
    let _ = Node::<Srv>::list(cfg, |state| {
        if let NodeState::Dead(view) = state {
            let name = view.details().as_ref().map(|d| d.name().to_string()).unwrap_or_else(|| "unnamed node".into());
            dead.push(name);
        }
        CallbackProgression::Continue
    });
    dead
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A federate the clock could not reach that said why it stopped is
    /// named by its own error (a violation it detected), not as "not
    /// listening": under load the clock's grant once found the victim of a
    /// forged hand-over gone before the launcher saw its error.
    #[test]
    fn an_unreachable_federate_is_named_by_its_own_error() {
        let run = std::env::temp_dir().join(format!("auvsim-cause-{}", std::process::id()));
        std::fs::create_dir_all(parts_dir(&run)).unwrap();
        let gone: anyhow::Error = Unreachable(FedId::auv(2)).into();
        let gone = gone.context("round 7");
        assert!(cause(&run, &gone).contains("auv:2 is not listening for grants"), "no word from it: the clock's");
        let said = "auv:2: protocol violation by ocean: a hand-over may only hold ADVANCE entries";
        std::fs::write(parts_dir(&run).join("auv-2.r1.error"), format!("{said}\n")).unwrap();
        std::fs::write(parts_dir(&run).join("auv-20.error"), "auv:20: another federate").unwrap();
        assert_eq!(cause(&run, &gone), said);
        let other = anyhow::anyhow!("ocean did not answer");
        assert_eq!(cause(&run, &other), "ocean did not answer");
        std::fs::remove_dir_all(&run).unwrap();
    }
}
