//! The raw iceoryx2 baseline: a two-process ping-pong with the same services,
//! payload size and wait mode as the co-sim, so a clock round can be compared
//! with the cheapest possible round trip measured in the same run.

use super::services::{config, node, send_slice, slice_publisher, Sizing};
use super::wait::{waitset, WaitMode, Waiter};
use super::wire::{GrantEntry, GrantHeader, GrantKind};
use super::Ctx;
use crate::ids::FedId;
use crate::time::Instant;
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
        let entry = GrantEntry { slot: 0, at: Instant::ZERO, kind: GrantKind::Advance };
        send_slice(&publisher, GrantHeader { round, shutdown, delay_us: 0 }, &[entry])?;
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
            if m.shutdown {
                break;
            }
            send(m.round, false)?;
        },
    }
    Ok(rtts)
}
