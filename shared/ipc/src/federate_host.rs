//! The loop of a federate process: wait for the round's grant, hand each
//! entry to the role's host with the messages due for it, publish what the
//! federates sent, report to the clock. Nothing here decides anything about
//! the simulation.

use super::parts::{FedTraffic, PartsWriter};
use super::services::{config, node, send_slice, slice_publisher, Sizing, Srv};
use super::wait::{waitset, WaitMode, Waiter};
use super::wire::{DoneHeader, GrantEntry, GrantHeader, GrantKind, HELLO_ROUND};
use super::Ctx;
use auvsim_core::campaign::Campaign;
use auvsim_core::host::{Applied, Mailbox, RoleHost};
use auvsim_core::ids::{FedId, Role};
use auvsim_core::msg::Envelope;
use iceoryx2::port::publisher::Publisher;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// Command-line arguments every federate process takes.
#[derive(Clone, Debug, clap::Parser)]
pub struct FederateArgs {
    /// The run's out folder (holds `campaign.json`; parts are written below it).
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
    /// 0 for the first process of the role; n for its n-th restart (fault plan).
    #[arg(long, default_value_t = 0)]
    pub incarnation: u32,
}

/// The whole `main` of a federate process: parse arguments, run, exit 1 with
/// the reason on failure.
pub fn process_main() {
    crate::logging::init();
    let args = <FederateArgs as clap::Parser>::parse();
    if let Err(e) = run(&args) {
        eprintln!("error: {} process: {e:#}", args.role);
        std::process::exit(1);
    }
}

/// Runs one federate process until the clock says shut down.
pub fn run(args: &FederateArgs) -> anyhow::Result<()> {
    let campaign = Arc::new(Campaign::load(&args.run_dir.join("campaign.json"))?);
    let role = args.role;
    let me = role.id();
    let sizing = Sizing::new(campaign.max_auvs());
    anyhow::ensure!(me.index() < sizing.n_feds, "{role}: the campaign's teams have only {} AUVs", campaign.max_auvs());
    let cfg = config(&args.prefix)?;
    let node = node(&cfg, &role.to_string())?;
    if args.incarnation > 0 {
        // The process this one replaces was SIGKILLed: free its ports first.
        node.blocking_cleanup_dead_nodes(Duration::from_secs(2));
    }

    let grant_service = sizing.grant(&node, me)?;
    let grants = grant_service.subscriber_builder().create().ctx("grant subscriber")?;
    let grant_event = sizing.grant_event(&node, me)?;
    let grant_listener = grant_event.listener_builder().create().ctx("grant listener")?;
    let inbox_service = sizing.inbox(&node, me)?;
    let inbox = inbox_service.subscriber_builder().create().ctx("inbox subscriber")?;
    let done_service = sizing.done(&node)?;
    let done = slice_publisher(&done_service)?;
    let done_event = sizing.done_event(&node)?;
    let done_notifier = done_event.notifier_builder().create().ctx("done notifier")?;

    let ws = waitset()?;
    let guard = ws.attach_notification(&grant_listener).ctx("attach grant listener")?;
    let waiter = Waiter { mode: args.wait, waitset: &ws, guard: &guard, listener: &grant_listener };

    // Publishers to other inboxes, made on first use.
    let mut outs: BTreeMap<FedId, Publisher<Srv, [Envelope], ()>> = BTreeMap::new();
    let mut host = RoleHost::new(role, campaign.clone());
    let mut mailbox = Mailbox::default();
    let mut parts = PartsWriter::create(&args.run_dir, role, args.incarnation, campaign.tracing())?;
    let mut traffic = FedTraffic::default();
    let parent = std::os::unix::process::parent_id();
    let mut idle = || {
        anyhow::ensure!(std::os::unix::process::parent_id() == parent, "{role}: the launcher is gone, exiting");
        Ok(())
    };
    let report = |round: u64, reports: &[auvsim_core::clock::Report]| -> anyhow::Result<()> {
        let reached = send_slice(&done, DoneHeader { from: me, round }, reports)?;
        anyhow::ensure!(reached == 1, "{role}: the clock did not receive its report (clock gone or queue full)");
        if args.wait.notifies() {
            done_notifier.notify().ctx("notify clock")?;
        }
        Ok(())
    };
    report(HELLO_ROUND, &[])?;

    let busy_wait = crate::wall::BusyWait::default();
    let mut entries: Vec<GrantEntry> = Vec::new();
    let mut reports = Vec::new();
    let mut sent: Vec<Envelope> = Vec::new();
    loop {
        let poll = || {
            Ok(grants.receive().ctx("receive grant")?.map(|s| {
                entries.clear();
                entries.extend_from_slice(s.payload());
                *s.user_header()
            }))
        };
        let header: GrantHeader = busy_wait
            .waiting(|| waiter.until(poll, Duration::MAX, &mut idle))?
            .ok_or_else(|| anyhow::anyhow!("{role}: no grant"))?;
        if header.shutdown {
            if let Role::Auv(_) = role {
                parts.learned(&host.learned_tables())?;
            }
            traffic.timing = Some(busy_wait.report(&role.to_string()));
            parts.finish(&traffic)?;
            report(header.round, &[])?;
            return Ok(());
        }
        while let Some(sample) = inbox.receive().ctx("receive inbox")? {
            for m in sample.payload() {
                mailbox.put(*m);
            }
        }
        reports.clear();
        for entry in &entries {
            let inbound = match entry.kind {
                GrantKind::Advance | GrantKind::Rejoin { .. } => mailbox.take_due(entry.slot, entry.at),
                _ => Vec::new(),
            };
            traffic.inbox_messages += inbound.len() as u64;
            match host.apply(entry, &inbound, &mut sent) {
                Applied::Reported(r) => reports.push(r),
                Applied::Finished(f) => {
                    if let Err(what) = f.stats.check_finite() {
                        anyhow::bail!("{role}: cell {} episode {}: {what}", f.cell, f.episode);
                    }
                    parts.episode(f)?
                }
            }
        }
        // One sample per receiver, with everything sent to it this round.
        sent.sort_by_key(|m| m.to);
        for group in sent.chunk_by(|a, b| a.to == b.to) {
            let to = group[0].to;
            let publisher = match outs.entry(to) {
                std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::btree_map::Entry::Vacant(v) => v.insert(slice_publisher(&sizing.inbox(&node, to)?)?),
            };
            let reached = send_slice(publisher, (), group)?;
            anyhow::ensure!(reached == 1, "{role}: messages to {to} were not delivered (inbox full or gone)");
        }
        sent.clear();
        // Before the report: what the clock counts as finished is on disk.
        parts.flush_if_dirty()?;
        if header.delay_us > 0 {
            // The fault plan's `slow`: wall time only, never a result.
            std::thread::sleep(Duration::from_micros(header.delay_us));
        }
        report(header.round, &reports)?;
    }
}
