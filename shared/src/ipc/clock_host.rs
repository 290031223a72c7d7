//! The clock-master process: runs the [`Scheduler`] over iceoryx2 (many
//! episodes in flight, each with its own time), and watches every round with
//! a wall-clock budget.

use super::parts::{clock_error_path, parts_dir, write_clock_report, ClockReport};
use super::services::{config, node, send_slice, slice_publisher, Sizing, Srv};
use super::wait::{waitset, WaitMode, Waiter};
use super::wire::{DoneHeader, GrantEntry, GrantHeader, Report, HELLO_ROUND};
use super::Ctx;
use crate::campaign::Campaign;
use crate::clock::{FedMask, Scheduler};
use crate::ids::{FedId, Role};
use crate::inproc::Traffic;
use crate::scenario::{FaultTarget, WallFaultKind};
use iceoryx2::node::NodeView;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

/// Default number of episodes kept in flight.
pub const DEFAULT_IN_FLIGHT: usize = 4096;

#[derive(Clone, Debug, clap::Parser)]
pub struct ClockArgs {
    #[arg(long)]
    pub run_dir: PathBuf,
    #[arg(long)]
    pub prefix: String,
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
}

/// Runs the clock; on failure writes the reason to `parts/clock.error`.
pub fn run(args: &ClockArgs) -> anyhow::Result<()> {
    let result = run_inner(args);
    if let Err(e) = &result {
        let _ = std::fs::create_dir_all(parts_dir(&args.run_dir));
        let _ = std::fs::write(clock_error_path(&args.run_dir), format!("{e:#}"));
    }
    result
}

struct Link {
    publisher: Publisher<Srv, [GrantEntry], GrantHeader>,
    notifier: Notifier<Srv>,
}

fn run_inner(args: &ClockArgs) -> anyhow::Result<()> {
    let campaign = Campaign::load(&args.run_dir.join("campaign.json"))?;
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
    let ws = waitset()?;
    let guard = ws.attach_notification(&done_listener).ctx("attach done listener")?;
    let waiter = Waiter { mode: args.wait, waitset: &ws, guard: &guard, listener: &done_listener };

    // Tell the launcher the clock's services exist: federates may start.
    println!("READY");
    std::io::stdout().flush()?;

    let all: FedMask = roles.iter().fold(0, |m, r| m | (1u64 << r.id().0));
    let round_budget = Duration::from_millis(args.round_timeout_ms);
    let mut parent_check = {
        let parent = std::os::unix::process::parent_id();
        move || {
            anyhow::ensure!(std::os::unix::process::parent_id() == parent, "clock: the launcher is gone, exiting");
            Ok(())
        }
    };
    // Waits for one done sample from every federate in `expect`; `on_report`
    // sees each report. `at` only names the simulated time in errors.
    // Waiting for reports is the clock's "waiting"; the rest is busy.
    let busy_wait = crate::timing::BusyWait::default();
    let mut collect = |expect: FedMask,
                       round: u64,
                       at: &str,
                       budget: Duration,
                       on_report: &mut dyn FnMut(FedId, &Report)|
     -> anyhow::Result<()> {
        let mut pending = expect;
        while pending != 0 {
            let poll = || {
                Ok(dones.receive().ctx("receive done")?.map(|s| {
                    let h: DoneHeader = *s.user_header();
                    (h, s.payload().to_vec())
                }))
            };
            match busy_wait.waiting(|| waiter.until(poll, budget, &mut parent_check))? {
                Some((h, reports)) => {
                    let bit = 1u64 << h.from.0;
                    anyhow::ensure!(
                        h.round == round && pending & bit != 0,
                        "protocol error: {} answered round {} while the clock waited for round {round}",
                        h.from,
                        h.round
                    );
                    pending &= !bit;
                    for r in &reports {
                        on_report(h.from, r);
                    }
                }
                None => {
                    let missing: Vec<String> = crate::clock::ids_of(pending).map(|f| f.to_string()).collect();
                    let dead = dead_nodes(&cfg);
                    let phase = if round == HELLO_ROUND { "start-up".to_string() } else { format!("round {round}") };
                    anyhow::bail!(
                        "{} did not answer within {} ms at simulated time {at} ({phase}){}",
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
    };
    let grant = |link: &Link, header: GrantHeader, entries: &[GrantEntry], id: FedId| -> anyhow::Result<()> {
        let reached = send_slice(&link.publisher, header, entries)?;
        anyhow::ensure!(reached == 1, "{id} is not listening for grants (process gone?)");
        if args.wait.notifies() {
            link.notifier.notify().ctx("notify federate")?;
        }
        Ok(())
    };

    collect(all, HELLO_ROUND, "0 s", Duration::from_millis(args.startup_timeout_ms), &mut |_, _| {})?;

    let cells = campaign.cells.iter().map(|c| c.scenario.clone()).collect();
    // A killed process takes every episode in flight with it: with a fault
    // plan, episodes run one at a time so the loss happens at its simulated time only.
    let in_flight = if campaign.cells.iter().any(|c| c.scenario.has_process_deaths()) || args.rt_factor.is_some() {
        1
    } else {
        args.in_flight
    };
    let mut pacer = args.rt_factor.map(Pacer::new);
    let mut rounds_hist = crate::timing::LatencyHistogram::default();
    let mut scheduler = Scheduler::new(roles.len(), in_flight, campaign.work(), cells);
    let mut dead: FedMask = 0;
    let mut traffic = Traffic::default();
    let mut latencies: Vec<f64> = Vec::new();
    let mut cell_left: Vec<u32> = campaign.cells.iter().map(|c| c.runs()).collect();
    let mut out = std::io::stdout().lock();
    // Wall-clock faults (pause, slow): fired once, when their episode reaches their time.
    let mut fired: std::collections::BTreeSet<(u32, usize)> = Default::default();
    let mut delays: Vec<u64> = vec![0; roles.len()];
    let mut clock_delay: u64 = 0;
    let has_wall_faults = campaign.cells.iter().any(|c| !c.scenario.wall_faults.is_empty());
    // A scheduler error (time limit, a vehicle lost with `abort`) still shuts
    // the federates down in order, so they flush what they finished.
    let mut failure = None;
    loop {
        let round = match scheduler.next_round() {
            Ok(Some(round)) => round,
            Ok(None) => break,
            Err(e) => {
                failure = Some(e);
                break;
            }
        };
        let number = scheduler.rounds;
        for entries in round.entries.iter().filter(|_| has_wall_faults) {
            for e in entries {
                let Some((cell, episode)) = scheduler.slot_of(e.slot) else { continue };
                for (k, f) in campaign.cell(cell).scenario.wall_faults.iter().enumerate() {
                    if f.episode != episode || f.at_us > e.at.us || !fired.insert((cell, k)) {
                        continue;
                    }
                    match f.kind {
                        WallFaultKind::Pause { seconds } => writeln!(out, "FAULT pause {} {seconds}", f.target)?,
                        WallFaultKind::Slow { millis } => {
                            let us = (millis * 1000.0).round() as u64;
                            match f.target {
                                FaultTarget::Clock => clock_delay = us,
                                FaultTarget::Federate(r) => delays[r.id().index()] = us,
                            }
                        }
                    }
                    out.flush()?;
                }
            }
        }
        if clock_delay > 0 {
            std::thread::sleep(Duration::from_micros(clock_delay));
        }
        for (k, entries) in round.entries.iter().enumerate() {
            if let Some(e) = entries.iter().find(|e| matches!(e.kind, crate::clock::GrantKind::Rejoin { .. })) {
                // The fault plan's restart: the launcher kills the process and
                // starts a fresh one; simulated time waits for its hello.
                let fed = FedId(k as u16);
                writeln!(out, "FAULT restart {fed}")?;
                out.flush()?;
                let at = format!("{:.6} s", e.at.secs());
                collect(1u64 << k, HELLO_ROUND, &at, Duration::from_millis(args.startup_timeout_ms), &mut |_, _| {})?;
            }
        }
        if let Some(p) = &mut pacer {
            // Pacing is waiting too.
            busy_wait.add_wait(p.before(&round));
        }
        let t0 = std::time::Instant::now();
        let mut woken: FedMask = 0;
        let mut latest = crate::time::Instant::ZERO;
        for (k, entries) in round.entries.iter().enumerate() {
            if entries.is_empty() {
                continue;
            }
            woken |= 1u64 << k;
            latest = entries.iter().map(|e| e.at).fold(latest, |a, b| a.max(b));
            traffic.count("grant", entries.len() as u64);
            let header = GrantHeader { round: number, shutdown: false, delay_us: delays[k] };
            grant(&links[k], header, entries, FedId(k as u16))?;
        }
        for fed in &round.lost {
            // The launcher kills the process; it is never granted again.
            dead |= 1u64 << fed.0;
            writeln!(out, "FAULT kill {fed}")?;
            out.flush()?;
        }
        let at = format!("{:.6} s", latest.secs());
        let mut reports = 0u64;
        collect(woken, number, &at, round_budget, &mut |from, r| {
            reports += 1;
            scheduler.report(from, r);
        })?;
        traffic.count("done", reports);
        latencies.push(t0.elapsed().as_secs_f64() * 1e6);
        rounds_hist.add(t0.elapsed().as_secs_f64() * 1e6);

        // Progress for the launcher (not a result).
        for (cell, _) in &round.finished {
            writeln!(out, "EPISODE")?;
            let left = &mut cell_left[*cell as usize];
            *left -= 1;
            if *left == 0 {
                writeln!(out, "CELL {cell}")?;
            }
        }
        if !round.finished.is_empty() {
            out.flush()?;
        }
    }
    let shutdown = GrantHeader { round: scheduler.rounds + 1, shutdown: true, delay_us: 0 };
    for (k, link) in links.iter().enumerate() {
        if dead & (1u64 << k) == 0 {
            grant(link, shutdown, &[], FedId(k as u16))?;
        }
    }
    collect(all & !dead, shutdown.round, "the end", round_budget, &mut |_, _| {})?;
    traffic.rounds = scheduler.episode_rounds;
    traffic.clock_rounds = scheduler.rounds;
    let timing = busy_wait.report("clock");
    let report = ClockReport {
        traffic,
        round_latency_us: percentiles(&mut latencies),
        in_flight,
        timing: Some(timing),
        rounds: rounds_hist,
        realtime: pacer.map(|p| p.report),
    };
    write_clock_report(&args.run_dir, &report)?;
    match failure {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}

/// `--rt-factor F`: holds each grant until wall time has caught up with
/// simulated time / F (from the episode's begin), and records how late the
/// grants came when the co-sim cannot keep up. One episode is in flight.
struct Pacer {
    report: crate::timing::RealTime,
    episode_start: std::time::Instant,
    warned: bool,
}

impl Pacer {
    fn new(factor: f64) -> Pacer {
        Pacer {
            report: crate::timing::RealTime { factor, ..Default::default() },
            episode_start: std::time::Instant::now(),
            warned: false,
        }
    }

    /// Returns how long it held the round back.
    fn before(&mut self, round: &crate::clock::Round) -> Duration {
        use crate::clock::GrantKind;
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
        let target = self.episode_start + Duration::from_secs_f64(at.secs() / self.report.factor);
        let now = std::time::Instant::now();
        self.report.rounds += 1;
        if target > now {
            std::thread::sleep(target - now);
            target - now
        } else {
            let lag = (now - target).as_secs_f64();
            self.report.max_lag_s = self.report.max_lag_s.max(lag);
            if lag > 1e-3 {
                self.report.late_rounds += 1;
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

/// p50, p90, p99 and max of wall-clock samples.
pub fn percentiles(xs: &mut [f64]) -> Option<[f64; 4]> {
    if xs.is_empty() {
        return None;
    }
    xs.sort_by(f64::total_cmp);
    let at = |p: f64| xs[((xs.len() - 1) as f64 * p).round() as usize];
    Some([at(0.5), at(0.9), at(0.99), xs[xs.len() - 1]])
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
