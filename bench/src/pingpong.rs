//! The raw iceoryx2 baseline: a two-process ping-pong with the same services,
//! payload size and wait mode as the co-sim, so a clock round can be compared
//! with the cheapest possible round trip measured in the same run.

use auvsim_core::ids::FedId;
use auvsim_ipc::services::{config, node, send_slice, slice_publisher, Sizing};
use auvsim_ipc::wait::{waitset, WaitMode, Waiter};
use auvsim_ipc::wire::{grant_kind, report_flags, GrantHeader, WireGrantEntry, WireReport, PROTOCOL_VERSION};
use auvsim_ipc::Ctx;
use iceoryx2::prelude::*;
use std::time::Duration;

/// Which end of the ping-pong this process is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum End {
    Ping,
    Pong,
}

/// Runs one end; `Ping` returns the round-trip times in µs.
pub fn run(prefix: &str, end: End, mode: WaitMode, iterations: usize) -> anyhow::Result<Vec<f64>> {
    let cfg = config(prefix)?;
    let sizing = Sizing::new(2);
    let node = node(&cfg, if end == End::Ping { "ping" } else { "pong" })?;
    // Two grant-like channels: A→B on fed 0's grant service, B→A on fed 1's.
    let (tx_id, rx_id) = if end == End::Ping { (FedId(0), FedId(1)) } else { (FedId(1), FedId(0)) };
    let tx_ps = sizing.grant(&node, tx_id)?;
    let tx_ev = sizing.grant_event(&node, tx_id)?;
    let rx_ps = sizing.grant(&node, rx_id)?;
    let rx_ev = sizing.grant_event(&node, rx_id)?;
    let publisher = slice_publisher(&tx_ps)?;
    let notifier = tx_ev.notifier_builder().create().ctx("ping notifier")?;
    let subscriber = rx_ps.subscriber_builder().create().ctx("ping subscriber")?;
    let listener = rx_ev.listener_builder().create().ctx("ping listener")?;
    let ws = waitset()?;
    let guard = ws.attach_notification(&listener).ctx("attach")?;
    let waiter = Waiter { mode, waitset: &ws, guard: &guard, listener: &listener };
    let mut idle = || Ok(());
    // Wait until the other end is there (history 0 would lose the first ping).
    let start = std::time::Instant::now();
    while tx_ps.dynamic_config().number_of_subscribers() < 1 || tx_ev.dynamic_config().number_of_listeners() < 1 {
        anyhow::ensure!(start.elapsed() < Duration::from_secs(10), "the other end of the ping-pong never came");
        std::thread::sleep(Duration::from_millis(1));
    }
    // The same sample the clock sends a federate for one episode in flight.
    let send = |round: u64, shutdown: bool| -> anyhow::Result<()> {
        let entry = WireGrantEntry { kind: grant_kind::ADVANCE, ..Default::default() };
        let header = if shutdown { GrantHeader::shutdown(round) } else { GrantHeader::round(round, 0) };
        send_slice(&publisher, header, &[entry])?;
        if mode.notifies() {
            notifier.notify().ctx("notify")?;
        }
        Ok(())
    };
    let recv = |idle: &mut dyn FnMut() -> anyhow::Result<()>| -> anyhow::Result<GrantHeader> {
        let poll = || Ok(subscriber.receive().ctx("receive")?.map(|s| *s.user_header()));
        waiter.until(poll, Duration::from_secs(10), idle)?.ok_or_else(|| anyhow::anyhow!("ping-pong peer timed out"))
    };
    let mut rtts = Vec::new();
    match end {
        End::Ping => {
            let warmup = iterations / 10 + 10;
            for i in 0..(warmup + iterations) as u64 {
                let t0 = std::time::Instant::now();
                send(i, false)?;
                let back = recv(&mut idle)?;
                anyhow::ensure!(back.round == i, "ping-pong out of order");
                if i >= warmup as u64 {
                    rtts.push(t0.elapsed().as_secs_f64() * 1e6);
                }
            }
            send(u64::MAX, true)?;
        }
        End::Pong => loop {
            let m = recv(&mut idle)?;
            if m.is_shutdown() {
                break;
            }
            send(m.round, false)?;
        },
    }
    Ok(rtts)
}

/// The lock-step pattern of the peer benchmark (`bench --peer`): one
/// coordinator grants time to `n` workers; per step each worker gets one
/// grant sample (with an event) and answers with one small done sample (with
/// an event): one time grant and one message each way per worker per step,
/// over the co-sim's own services. Returns per-step wall latencies, µs.
pub fn lockstep_coordinator(prefix: &str, n: usize, steps: usize, mode: WaitMode) -> anyhow::Result<Vec<f64>> {
    use auvsim_ipc::wire::DoneHeader;
    let cfg = config(prefix)?;
    let sizing = Sizing::new(n);
    let node = node(&cfg, "coordinator")?;
    let mut links = Vec::new();
    let mut keep = Vec::new();
    for k in 0..n {
        let ps = sizing.grant(&node, FedId(k as u16))?;
        let ev = sizing.grant_event(&node, FedId(k as u16))?;
        links.push((slice_publisher(&ps)?, ev.notifier_builder().create().ctx("notifier")?));
        keep.push((ps, ev));
    }
    let done_ps = sizing.done(&node)?;
    let done_ev = sizing.done_event(&node)?;
    let dones = done_ps.subscriber_builder().create().ctx("done subscriber")?;
    let listener = done_ev.listener_builder().create().ctx("done listener")?;
    let ws = waitset()?;
    let guard = ws.attach_notification(&listener).ctx("attach")?;
    let waiter = Waiter { mode, waitset: &ws, guard: &guard, listener: &listener };
    let mut idle = || Ok(());
    let start = std::time::Instant::now();
    while keep.iter().any(|(ps, ev)| {
        ps.dynamic_config().number_of_subscribers() < 1 || ev.dynamic_config().number_of_listeners() < 1
    }) || done_ps.dynamic_config().number_of_publishers() < n
    {
        anyhow::ensure!(start.elapsed() < Duration::from_secs(30), "not every lock-step worker came");
        std::thread::sleep(Duration::from_millis(1));
    }
    let entry = WireGrantEntry { kind: grant_kind::ADVANCE, ..Default::default() };
    let grant_all = |round: u64, shutdown: bool| -> anyhow::Result<()> {
        for (p, notifier) in &links {
            let header = if shutdown { GrantHeader::shutdown(round) } else { GrantHeader::round(round, 0) };
            send_slice(p, header, &[entry])?;
            if mode.notifies() {
                notifier.notify().ctx("notify")?;
            }
        }
        Ok(())
    };
    let mut latencies = Vec::with_capacity(steps);
    let warmup = steps / 10 + 5;
    for step in 0..(warmup + steps) as u64 {
        let t0 = std::time::Instant::now();
        grant_all(step, false)?;
        let mut left = n;
        while left > 0 {
            let poll = || Ok(dones.receive().ctx("receive")?.map(|s| *s.user_header()));
            let h: DoneHeader = waiter
                .until(poll, Duration::from_secs(10), &mut idle)?
                .ok_or_else(|| anyhow::anyhow!("a lock-step worker timed out"))?;
            anyhow::ensure!(h.round == step, "lock-step answer out of order");
            left -= 1;
        }
        if step >= warmup as u64 {
            latencies.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    grant_all(u64::MAX, true)?;
    Ok(latencies)
}

/// One lock-step worker: answers each grant with one done sample.
pub fn lockstep_worker(prefix: &str, index: usize, n: usize, mode: WaitMode) -> anyhow::Result<()> {
    use auvsim_ipc::wire::DoneHeader;
    let cfg = config(prefix)?;
    let sizing = Sizing::new(n);
    let me = FedId(index as u16);
    let node = node(&cfg, &format!("worker-{index}"))?;
    let grant_ps = sizing.grant(&node, me)?;
    let grant_ev = sizing.grant_event(&node, me)?;
    let grants = grant_ps.subscriber_builder().create().ctx("grant subscriber")?;
    let listener = grant_ev.listener_builder().create().ctx("grant listener")?;
    let done_ps = sizing.done(&node)?;
    let done = slice_publisher(&done_ps)?;
    let done_ev = sizing.done_event(&node)?;
    let notifier = done_ev.notifier_builder().create().ctx("done notifier")?;
    let ws = waitset()?;
    let guard = ws.attach_notification(&listener).ctx("attach")?;
    let waiter = Waiter { mode, waitset: &ws, guard: &guard, listener: &listener };
    let mut idle = || Ok(());
    // The small message: one report, as a federate sends the clock.
    let reply = WireReport { flags: report_flags::HAS_NEXT, next_us: 1, ..Default::default() };
    loop {
        let poll = || Ok(grants.receive().ctx("receive")?.map(|s| *s.user_header()));
        let h: GrantHeader = waiter
            .until(poll, Duration::from_secs(60), &mut idle)?
            .ok_or_else(|| anyhow::anyhow!("worker {index}: no grant"))?;
        if h.is_shutdown() {
            return Ok(());
        }
        send_slice(
            &done,
            DoneHeader { from: me.0, round: h.round, grantor: auvsim_ipc::wire::CLOCK, protocol: PROTOCOL_VERSION },
            &[reply],
        )?;
        if mode.notifies() {
            notifier.notify().ctx("notify")?;
        }
    }
}
