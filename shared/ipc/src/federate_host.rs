//! The loop of a federate process: wait for the round's grant, hand each
//! entry to the role's host with the messages due for it, publish what the
//! federates sent, report to the clock. Nothing here decides anything about
//! the simulation.

use super::codec;
use super::inbound::Inbound;
use super::outbound::Outbound;
use super::parts::{FedTraffic, PartsWriter};
use super::services::{config, node, slice_publisher, Sizing};
use super::tap::{TapEvent, TapWriter};
use super::wait::{waitset, WaitMode, Waiter};
use super::wire::{DoneHeader, GrantHeader, WireGrantEntry, WireReport, CLOCK, HELLO_ROUND, PROTOCOL_VERSION};
use super::Ctx;
use auvsim_core::campaign::Campaign;
use auvsim_core::clock::{GrantEntry, GrantKind};
use auvsim_core::federate::Federate;
use auvsim_core::host::{Applied, Factory, RoleHost};
use auvsim_core::ids::{FedId, Role};
use auvsim_core::msg::Envelope;
use auvsim_core::prefetch::{Stage, AHEAD as PREFETCH_AHEAD};
use auvsim_core::scenario::Scenario;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// How long a federate whose messages could not be delivered waits for
/// the clock's shutdown before it fails by itself.
const CLOCK_WORD: Duration = Duration::from_secs(2);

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
    /// How the process waits for its next message.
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
        // For the launcher's message, which quotes it: printed here only
        // when it cannot be written (so the error is printed once).
        let path = crate::parts::federate_error_path(&args.run_dir, args.role, args.incarnation);
        if std::fs::write(path, format!("{e:#}")).is_err() {
            eprintln!("error: {} process: {e:#}", args.role);
        }
        std::process::exit(1);
    }
}

/// The whole `main` of a process that plays a federate written outside this
/// workspace: `factory` builds it (examples/rust-federate). Parses the
/// launcher's arguments; exits 1 with the reason on failure.
///
/// ```no_run
/// # struct MyOcean;
/// # impl MyOcean { fn new(_: std::sync::Arc<auvsim_core::scenario::Scenario>) -> Self { MyOcean } }
/// # impl auvsim_core::federate::Federate for MyOcean {
/// #     fn begin_episode(&mut self, _: u32, _: &mut auvsim_core::federate::Outbox) {}
/// #     fn advance(&mut self, _: &[auvsim_core::msg::Envelope], _: &mut auvsim_core::federate::Outbox) {}
/// #     fn next_event(&self) -> Option<auvsim_core::time::Instant> { None }
/// #     fn episode_stats(&self) -> auvsim_core::stats::FedStats { auvsim_core::stats::FedStats::Idle }
/// # }
/// fn main() {
///     auvsim_ipc::federate_host::process_main_with(|_role, scenario| Box::new(MyOcean::new(scenario)));
/// }
/// ```
pub fn process_main_with(factory: impl Fn(Role, Arc<Scenario>) -> Box<dyn Federate> + 'static) {
    let args = <FederateArgs as clap::Parser>::parse();
    main_with(&args, factory)
}

/// [`process_main_with`] for a program that parsed the arguments itself
/// (with flags of its own: `#[command(flatten)] FederateArgs`).
pub fn main_with(args: &FederateArgs, factory: impl Fn(Role, Arc<Scenario>) -> Box<dyn Federate> + 'static) {
    crate::logging::init();
    if let Err(e) = run_with(args, Box::new(factory)) {
        eprintln!("error: {} process: {e:#}", args.role);
        std::process::exit(1);
    }
}

/// Runs one built-in federate process until the clock says shut down.
pub fn run(args: &FederateArgs) -> anyhow::Result<()> {
    run_with(args, Box::new(auvsim_core::federates::build))
}

/// Runs one process of the federates `factory` builds until the clock says
/// shut down.
pub fn run_with(args: &FederateArgs, factory: Factory) -> anyhow::Result<()> {
    let campaign = Arc::new(Campaign::load(&args.run_dir.join(auvsim_core::campaign::FILE))?);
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
    let done_service = sizing.done(&node)?;
    let done = slice_publisher(&done_service)?;
    let done_event = sizing.done_event(&node)?;
    let done_notifier = done_event.notifier_builder().create().ctx("done notifier")?;
    let mut tap = match campaign.tracing() {
        true => Some(TapWriter::create(crate::tap::service(&node, sizing.n_feds)?)?),
        false => None,
    };
    let n_auvs = campaign.max_auvs() as u16;

    let ws = waitset()?;
    let guard = ws.attach_notification(&grant_listener).ctx("attach grant listener")?;
    let waiter = Waiter { mode: args.wait, waitset: &ws, guard: &guard, listener: &grant_listener };

    let mut inbound = Inbound::open(&sizing, &node, role, n_auvs)?;
    let mut outbound = Outbound::open(&sizing, &node, role, n_auvs, CLOCK_WORD)?;
    let mut host = RoleHost::with_factory(role, campaign.clone(), factory);
    let durable = crate::parts::durable_path(&args.run_dir, role);
    if args.incarnation > 0 {
        // What the process this one replaces left on disk when it crashed.
        // None is there if its federates had nothing durable; any other
        // failure to read it is an error, not a fresh start.
        match auvsim_core::input::read(&durable, auvsim_core::input::PART) {
            Ok(bytes) => host.set_durable_state(serde_json::from_slice(&bytes).ctx("durable log")?),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => anyhow::bail!("{role}: cannot read its durable log {}: {e}", durable.display()),
        }
    }
    let mut senders = crate::identity::Senders::default();
    let mut parts = PartsWriter::create(&args.run_dir, role, args.incarnation, campaign.tracing())?;
    let mut traffic = FedTraffic::default();
    let parent = std::os::unix::process::parent_id();
    let mut idle = || {
        anyhow::ensure!(std::os::unix::process::parent_id() == parent, "{role}: the launcher is gone, exiting");
        Ok(())
    };
    let report = |round: u64, grantor: u16, reports: &[WireReport]| -> anyhow::Result<()> {
        let header = DoneHeader { round, from: me.0, grantor, protocol: PROTOCOL_VERSION };
        // The clock drains its queue whenever it waits: a full one empties.
        let reached = super::services::send_until_taken(&done, header, reports, CLOCK_WORD)?;
        anyhow::ensure!(reached == 1, "{role}: the clock did not receive its report (clock gone or queue full)");
        if args.wait.notifies() {
            done_notifier.notify().ctx("notify clock")?;
        }
        Ok(())
    };
    report(HELLO_ROUND, CLOCK, &[])?;

    let busy_wait = crate::wall::BusyWait::default();
    let mut timeline = crate::timeline::Recorder::new(campaign.tracing(), me.0 as u32 + 1);
    let mut wait_from = crate::timeline::monotonic_us();
    let mut entries: Vec<GrantEntry> = Vec::new();
    // What this process receives and sends, for `auvsim replay` (only when
    // the launcher asked: `--record ROLE`).
    let mut recorder = crate::record::Recorder::from_env(&args.run_dir, role, args.incarnation)?;
    let mut raw_entries: Vec<WireGrantEntry> = Vec::new();
    let recording = recorder.on();
    let mut reports = Vec::new();
    // What this sample's entries hand over, by receiver (`chain.rs`).
    let mut handoffs: Vec<(FedId, WireGrantEntry)> = Vec::new();
    let mut sent: Vec<Envelope> = Vec::new();
    // The messages due for one entry, reused for every entry.
    let mut due: Vec<Envelope> = Vec::new();
    loop {
        let poll = || {
            Ok(grants.receive().ctx("receive grant")?.map(|s| {
                entries.clear();
                if recording {
                    raw_entries.clear();
                    raw_entries.extend_from_slice(s.payload());
                }
                let decoded = s.payload().iter().map(|w: &WireGrantEntry| codec::decode_entry(w));
                let bad = decoded.fold(None, |bad, e| match e {
                    Ok(e) => {
                        entries.push(e);
                        bad
                    }
                    Err(e) => bad.or(Some(e)),
                });
                (*s.user_header(), bad, s.header().publisher_id())
            }))
        };
        let (header, bad, publisher): (GrantHeader, _, _) = busy_wait
            .waiting(|| waiter.until(poll, Duration::MAX, &mut idle))?
            .ok_or_else(|| anyhow::anyhow!("{role}: no grant"))?;
        let grantor = if header.from == CLOCK { "the clock".to_string() } else { FedId(header.from).to_string() };
        anyhow::ensure!(
            header.protocol == PROTOCOL_VERSION,
            "{role}: {grantor} speaks auvsim protocol {}, this federate speaks {PROTOCOL_VERSION}",
            header.protocol
        );
        // A grant comes from the clock, or from a federate handing a slot
        // over: the publisher's process must be the one it names.
        senders.check(&grant_service, publisher, header.from).map_err(|e| anyhow::anyhow!("{role}: {e}"))?;
        if let Some(e) = bad {
            anyhow::bail!("{role}: a malformed grant from {grantor}: {e}");
        }
        anyhow::ensure!(
            header.from == CLOCK || (!header.is_shutdown() && entries.iter().all(|e| e.kind == GrantKind::Advance)),
            "{role}: protocol violation by {grantor}: a hand-over may only hold ADVANCE entries (field `kind`)"
        );
        if header.is_shutdown() {
            if let Role::Auv(_) = role {
                parts.learned(&host.learned_tables())?;
            }
            traffic.timing = Some(busy_wait.report(&role.to_string()));
            timeline
                .write(&crate::parts::timeline_path(&args.run_dir, Some(role), args.incarnation), &role.to_string())?;
            parts.finish(&traffic)?;
            report(header.round, header.from, &[])?;
            return Ok(());
        }
        recorder.begin(header.round, header.from, &raw_entries);
        let busy_from = crate::timeline::monotonic_us();
        timeline.span("wait", "wait", wait_from, busy_from, serde_json::Value::Null);
        timeline.flow("grant", crate::timeline::flow_id(header.round, me.0, false), false);
        inbound.drain(&mut senders, &mut recorder)?;
        reports.clear();
        handoffs.clear();
        if let Some(tap) = &mut tap {
            tap.begin_round();
        }
        for (i, entry) in entries.iter().enumerate() {
            // The slots a few entries ahead: their records now, what the
            // records point at once they are near (auvsim_core::prefetch).
            if let Some(e) = entries.get(i + 2 * PREFETCH_AHEAD) {
                host.prefetch(e.slot, Stage::Record);
                inbound.mailbox.prefetch(e.slot, Stage::Record);
            }
            if let Some(e) = entries.get(i + PREFETCH_AHEAD) {
                host.prefetch(e.slot, Stage::Contents);
                inbound.mailbox.prefetch(e.slot, Stage::Contents);
            }
            match entry.kind {
                GrantKind::Advance | GrantKind::Rejoin { .. } => {
                    inbound.mailbox.take_due_into(entry.slot, entry.at, &mut due)
                }
                _ => due.clear(),
            }
            traffic.inbox_messages += due.len() as u64;
            if header.from != CLOCK && !due.iter().any(|m| m.from.0 == header.from) {
                anyhow::bail!(
                    "{role}: protocol violation by {grantor}: it handed over slot {} at {} without a message for it \
                     (docs/PROTOCOL.md §3)",
                    entry.slot,
                    entry.at
                );
            }
            if let Some(m) = due.iter().find(|m| m.delivery() < entry.at) {
                anyhow::bail!(
                    "{role}: a message from {} ({}) was sent at {}, before the instant it could reach {role} \
                     ({}): field `sent_us` is a time in the past",
                    m.from,
                    m.body.name(),
                    m.sent,
                    entry.at
                );
            }
            match host.apply(entry, &due, &mut sent) {
                Applied::Reported(r) => {
                    if r.restart {
                        // Before the report: the clock replaces this process next.
                        let tmp = durable.with_extension("json.tmp");
                        std::fs::write(&tmp, serde_json::to_vec(&host.durable_state())?).ctx("write durable log")?;
                        std::fs::rename(&tmp, &durable).ctx("write durable log")?;
                    }
                    reports.push(codec::encode_report(&r));
                    handoffs.extend(auvsim_core::host::handoffs(&r).map(|(to, e)| (to, codec::encode_entry(&e))));
                    if let Some(tap) = &mut tap {
                        let (trace, tracks) = host.untapped(entry.slot);
                        tap.record(trace, tracks, me);
                    }
                }
                Applied::Failed(why) => anyhow::bail!("{why}"),
                Applied::Finished(f) => {
                    if let (Some(tap), Role::Planner) = (&mut tap, role) {
                        tap.push(TapEvent::episode_end(&f, entry.at, me));
                    }
                    if let Err(what) = f.stats.check_finite() {
                        anyhow::bail!("{role}: cell {} episode {}: {what}", f.cell, f.episode);
                    }
                    parts.episode(f)?
                }
            }
        }
        if let Some(to) = outbound.messages(&sizing, &node, &sent, &mut recorder)? {
            // The clock may have ended the run (a violation elsewhere)
            // and shut the receiver down: then the clock names the
            // cause, and this process ends in order.
            let shutdown = || Ok(grants.receive().ctx("receive grant")?.map(|s| *s.user_header()));
            if let Some(h) = waiter.until(shutdown, CLOCK_WORD, &mut idle)?.filter(GrantHeader::is_shutdown) {
                parts.finish(&traffic)?;
                report(h.round, CLOCK, &[])?;
                return Ok(());
            }
            anyhow::bail!("{role}: messages to {to} were not delivered (inbox full or gone)");
        }
        sent.clear();
        if !handoffs.is_empty() {
            outbound.hand_overs(&sizing, &node, header.round, &mut handoffs, args.wait.notifies(), &mut recorder)?;
        }
        if let Some(tap) = &mut tap {
            tap.publish()?;
        }
        // Before the report: what the clock counts as finished is on disk.
        parts.flush_if_dirty()?;
        if header.delay_us > 0 {
            // The fault plan's `slow`: wall time only, never a result.
            std::thread::sleep(Duration::from_micros(header.delay_us));
        }
        if header.from == CLOCK {
            timeline.flow("report", crate::timeline::flow_id(header.round, me.0, true), true);
        }
        recorder.end(&reports)?;
        report(header.round, header.from, &reports)?;
        wait_from = crate::timeline::monotonic_us();
        let args = serde_json::json!({ "entries": entries.len(), "reports": reports.len() });
        timeline.span(format!("round {}", header.round), "busy", busy_from, wait_from, args);
    }
}
