//! The loop of a federate process: wait for a grant, feed the federate its
//! inbox, publish what it sent, report to the clock. Nothing here decides
//! anything about the simulation.

use super::parts::{FedTraffic, PartsWriter};
use super::services::{config, node, Sizing, Srv};
use super::wait::{waitset, WaitMode, Waiter};
use super::wire::{DoneMsg, GrantKind, GrantMsg, HELLO_ROUND};
use super::Ctx;
use crate::clock::mask_of;
use crate::federate::Outbox;
use crate::federates;
use crate::ids::{FedId, Role};
use crate::msg::Envelope;
use crate::scenario::Scenario;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// Command-line arguments every federate process takes.
#[derive(Clone, Debug, clap::Parser)]
pub struct FederateArgs {
    /// The run's out folder (holds `scenario.toml`; parts are written below it).
    #[arg(long)]
    pub run_dir: PathBuf,
    /// The run's iceoryx2 prefix.
    #[arg(long)]
    pub prefix: String,
    /// Which federate this process plays (e.g. `auv:1`, `wifi`).
    #[arg(long)]
    pub role: Role,
    #[arg(long, value_enum, default_value = "block")]
    pub wait: WaitMode,
}

/// Runs one federate process until the clock says shut down.
pub fn run(args: &FederateArgs) -> anyhow::Result<()> {
    let scenario = Arc::new(
        Scenario::load(&args.run_dir.join("scenario.toml")).map_err(|e| anyhow::anyhow!("{e}"))?,
    );
    let role = args.role;
    let me = role.id();
    if let Role::Auv(i) = role {
        anyhow::ensure!(
            (i as usize) <= scenario.n_auvs(),
            "{role}: the plan has only {} AUVs",
            scenario.n_auvs()
        );
    }
    let sizing = Sizing::new(scenario.n_auvs());
    let cfg = config(&args.prefix)?;
    let node = node(&cfg, &role.to_string())?;

    let grant_service = sizing.grant(&node, me)?;
    let grants = grant_service
        .subscriber_builder()
        .create()
        .ctx("grant subscriber")?;
    let grant_event = sizing.grant_event(&node, me)?;
    let grant_listener = grant_event
        .listener_builder()
        .create()
        .ctx("grant listener")?;
    let inbox_service = sizing.inbox(&node, me)?;
    let inbox = inbox_service
        .subscriber_builder()
        .create()
        .ctx("inbox subscriber")?;
    let done_service = sizing.done(&node)?;
    let done = done_service
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .ctx("done publisher")?;
    let done_event = sizing.done_event(&node)?;
    let done_notifier = done_event
        .notifier_builder()
        .create()
        .ctx("done notifier")?;

    let ws = waitset()?;
    let guard = ws
        .attach_notification(&grant_listener)
        .ctx("attach grant listener")?;
    let waiter = Waiter {
        mode: args.wait,
        waitset: &ws,
        guard: &guard,
        listener: &grant_listener,
    };

    // Publishers to other inboxes, made on first use.
    let mut outs: BTreeMap<FedId, Publisher<Srv, Envelope, ()>> = BTreeMap::new();
    let mut fed = federates::build(role, scenario.clone());
    let mut outbox = Outbox::new(me, scenario.trace);
    let mut parts = PartsWriter::create(&args.run_dir, role, scenario.trace)?;
    let mut traffic = FedTraffic::default();
    let parent = std::os::unix::process::parent_id();
    let mut idle = || {
        anyhow::ensure!(
            std::os::unix::process::parent_id() == parent,
            "{role}: the launcher is gone, exiting"
        );
        Ok(())
    };

    let report =
        |round: u64, next: Option<crate::time::Instant>, sent_to: u64| -> anyhow::Result<()> {
            let msg = DoneMsg {
                from: me,
                round,
                has_next: next.is_some(),
                next: next.unwrap_or_default(),
                sent_to,
            };
            let reached = done.send_copy(msg).ctx("send done")?;
            anyhow::ensure!(
                reached == 1,
                "{role}: the clock did not receive its report (clock gone or queue full)"
            );
            if args.wait.notifies() {
                done_notifier.notify().ctx("notify clock")?;
            }
            Ok(())
        };
    report(HELLO_ROUND, None, 0)?;

    loop {
        let poll = || Ok(grants.receive().ctx("receive grant")?.map(|s| *s.payload()));
        let grant: GrantMsg = waiter
            .until(poll, Duration::MAX, &mut idle)?
            .ok_or_else(|| anyhow::anyhow!("{role}: no grant"))?;
        match grant.kind {
            GrantKind::Begin { episode } => {
                outbox.begin_episode(episode);
                fed.begin_episode(episode, &mut outbox);
            }
            GrantKind::Advance => {
                let mut inbound = Vec::new();
                while let Some(sample) = inbox.receive().ctx("receive inbox")? {
                    inbound.push(*sample.payload());
                }
                inbound.sort_by_key(Envelope::order_key);
                traffic.inbox_messages += inbound.len() as u64;
                outbox.now = grant.at;
                fed.advance(&inbound, &mut outbox);
            }
            GrantKind::End => {
                parts.episode(outbox.episode, fed.episode_stats(), &mut outbox.trace)?;
            }
            GrantKind::Shutdown => {
                parts.finish(&traffic)?;
                report(grant.round, None, 0)?;
                return Ok(());
            }
        }
        let sent_to = mask_of(outbox.messages.iter().map(|m| m.to));
        for m in outbox.messages.drain(..) {
            let publisher = match outs.entry(m.to) {
                std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::btree_map::Entry::Vacant(v) => {
                    let service = sizing.inbox(&node, m.to)?;
                    v.insert(
                        service
                            .publisher_builder()
                            .backpressure_strategy(BackpressureStrategy::DiscardData)
                            .create()
                            .ctx("inbox publisher")?,
                    )
                }
            };
            let reached = publisher.send_copy(m).ctx("send message")?;
            anyhow::ensure!(
                reached == 1,
                "{role}: message to {} was not delivered (inbox full or gone)",
                m.to
            );
        }
        report(grant.round, fed.next_event(), sent_to)?;
    }
}
