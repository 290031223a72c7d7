//! The clock-master process: runs the [`TimeKeeper`] over iceoryx2, episode by
//! episode, and watches every round with a wall-clock budget.

use super::parts::{clock_error_path, parts_dir, write_clock_report, ClockReport};
use super::services::{config, node, Sizing, Srv};
use super::wait::{waitset, WaitMode, Waiter};
use super::wire::{DoneMsg, GrantKind, GrantMsg, HELLO_ROUND};
use super::Ctx;
use crate::clock::{ids_of, FedMask, TimeKeeper};
use crate::ids::Role;
use crate::inproc::Traffic;
use crate::scenario::Scenario;
use crate::time::Instant;
use iceoryx2::node::NodeView;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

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
    publisher: Publisher<Srv, GrantMsg, ()>,
    notifier: Notifier<Srv>,
}

fn run_inner(args: &ClockArgs) -> anyhow::Result<()> {
    let scenario =
        Scenario::load(&args.run_dir.join("scenario.toml")).map_err(|e| anyhow::anyhow!("{e}"))?;
    let roles = Role::all(scenario.n_auvs());
    let sizing = Sizing::new(scenario.n_auvs());
    let cfg = config(&args.prefix)?;
    let node = node(&cfg, "clock")?;

    let mut links = Vec::new();
    let mut keep_alive = Vec::new();
    for r in &roles {
        let ps = sizing.grant(&node, r.id())?;
        let ev = sizing.grant_event(&node, r.id())?;
        links.push(Link {
            publisher: ps
                .publisher_builder()
                .backpressure_strategy(BackpressureStrategy::DiscardData)
                .create()
                .ctx("grant publisher")?,
            notifier: ev.notifier_builder().create().ctx("grant notifier")?,
        });
        keep_alive.push((ps, ev));
    }
    let done_service = sizing.done(&node)?;
    let dones = done_service
        .subscriber_builder()
        .create()
        .ctx("done subscriber")?;
    let done_event = sizing.done_event(&node)?;
    let done_listener = done_event
        .listener_builder()
        .create()
        .ctx("done listener")?;
    let ws = waitset()?;
    let guard = ws
        .attach_notification(&done_listener)
        .ctx("attach done listener")?;
    let waiter = Waiter {
        mode: args.wait,
        waitset: &ws,
        guard: &guard,
        listener: &done_listener,
    };

    // Tell the launcher the clock's services exist: federates may start.
    println!("READY");
    std::io::stdout().flush()?;

    let all: FedMask = roles.iter().fold(0, |m, r| m | (1u64 << r.id().0));
    let round_budget = Duration::from_millis(args.round_timeout_ms);
    let mut parent_check = {
        let parent = std::os::unix::process::parent_id();
        move || {
            anyhow::ensure!(
                std::os::unix::process::parent_id() == parent,
                "clock: the launcher is gone, exiting"
            );
            Ok(())
        }
    };
    let mut collect = |expect: FedMask,
                       round: u64,
                       at: Instant,
                       budget: Duration|
     -> anyhow::Result<Vec<DoneMsg>> {
        let mut got: Vec<DoneMsg> = Vec::new();
        let mut pending = expect;
        while pending != 0 {
            let poll = || Ok(dones.receive().ctx("receive done")?.map(|s| *s.payload()));
            match waiter.until(poll, budget, &mut parent_check)? {
                Some(d) => {
                    let bit = 1u64 << d.from.0;
                    anyhow::ensure!(
                        d.round == round && pending & bit != 0,
                        "protocol error: {} answered round {} while the clock waited for round {round}",
                        d.from,
                        d.round
                    );
                    pending &= !bit;
                    got.push(d);
                }
                None => {
                    let missing: Vec<String> = ids_of(pending).map(|f| f.to_string()).collect();
                    let dead = dead_nodes(&cfg);
                    let phase = if round == HELLO_ROUND {
                        "start-up".to_string()
                    } else {
                        format!("round {round}")
                    };
                    anyhow::bail!(
                        "{} did not answer within {} ms at simulated time {:.6} s ({phase}){}",
                        missing.join(", "),
                        budget.as_millis(),
                        at.secs(),
                        if dead.is_empty() {
                            String::new()
                        } else {
                            format!("; dead iceoryx2 nodes: {}", dead.join(", "))
                        }
                    );
                }
            }
        }
        got.sort_by_key(|d| d.from);
        Ok(got)
    };
    let grant = |links: &[Link], to: FedMask, msg: GrantMsg| -> anyhow::Result<()> {
        for id in ids_of(to) {
            let l = &links[id.index()];
            let reached = l.publisher.send_copy(msg).ctx("send grant")?;
            anyhow::ensure!(
                reached == 1,
                "{id} is not listening for grants (process gone?)"
            );
            if args.wait.notifies() {
                l.notifier.notify().ctx("notify federate")?;
            }
        }
        Ok(())
    };

    collect(
        all,
        HELLO_ROUND,
        Instant::ZERO,
        Duration::from_millis(args.startup_timeout_ms),
    )?;

    let n = roles.len() as u64;
    let mut tk = TimeKeeper::new(roles.len());
    let mut traffic = Traffic::default();
    let mut latencies: Vec<f64> = Vec::new();
    let mut round: u64 = 0;
    for episode in 0..scenario.episodes {
        tk.reset();
        round += 1;
        grant(
            &links,
            all,
            GrantMsg {
                round,
                at: Instant::ZERO,
                kind: GrantKind::Begin { episode },
            },
        )?;
        for d in collect(all, round, Instant::ZERO, round_budget)? {
            tk.report(
                d.from,
                Instant::ZERO,
                d.has_next.then_some(d.next),
                d.sent_to,
            );
        }
        traffic.count("grant", n);
        traffic.count("done", n);
        while let Some(g) = tk.next_grant() {
            if g.at.us > scenario.max_sim_time_us {
                anyhow::bail!(
                    "episode {episode} passed the simulated time limit of {} s (at {}) without finishing",
                    crate::time::us_to_secs(scenario.max_sim_time_us),
                    g.at
                );
            }
            round += 1;
            let t0 = std::time::Instant::now();
            grant(
                &links,
                g.woken,
                GrantMsg {
                    round,
                    at: g.at,
                    kind: GrantKind::Advance,
                },
            )?;
            for d in collect(g.woken, round, g.at, round_budget)? {
                tk.report(d.from, g.at, d.has_next.then_some(d.next), d.sent_to);
            }
            latencies.push(t0.elapsed().as_secs_f64() * 1e6);
            let k = g.woken.count_ones() as u64;
            traffic.count("grant", k);
            traffic.count("done", k);
        }
        round += 1;
        grant(
            &links,
            all,
            GrantMsg {
                round,
                at: Instant::ZERO,
                kind: GrantKind::End,
            },
        )?;
        collect(all, round, Instant::ZERO, round_budget)?;
        traffic.count("grant", n);
        traffic.count("done", n);
        // Progress for the launcher (not a result).
        println!("EPISODE {}", episode + 1);
        std::io::stdout().flush()?;
    }
    round += 1;
    grant(
        &links,
        all,
        GrantMsg {
            round,
            at: Instant::ZERO,
            kind: GrantKind::Shutdown,
        },
    )?;
    collect(all, round, Instant::ZERO, round_budget)?;
    traffic.rounds = tk.rounds;
    let advance_rounds = latencies.len() as u64;
    let report = ClockReport {
        traffic,
        round_latency_us: percentiles(&mut latencies),
        advance_rounds,
    };
    write_clock_report(&args.run_dir, &report)?;
    Ok(())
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
            let name = view
                .details()
                .as_ref()
                .map(|d| d.name().to_string())
                .unwrap_or_else(|| "unnamed node".into());
            dead.push(name);
        }
        CallbackProgression::Continue
    });
    dead
}
