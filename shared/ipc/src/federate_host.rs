//! The loop of a federate process: wait for the round's grant, hand each
//! entry to the role's host with the messages due for it, publish what the
//! federates sent, report to the clock. Nothing here decides anything about
//! the simulation.

use super::codec;
use super::inbound::Inbound;
use super::outbound::Outbound;
use super::parts::{FedTraffic, PartsWriter};
use super::services::{config, node, slice_publisher, Sizing, Srv};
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
use iceoryx2::node::Node;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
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
/// shut down: a hello, then one round per grant, then the shutdown.
pub fn run_with(args: &FederateArgs, factory: Factory) -> anyhow::Result<()> {
    let campaign = Arc::new(Campaign::load(&args.run_dir.join(auvsim_core::campaign::FILE))?);
    let sizing = Sizing::new(campaign.max_auvs());
    anyhow::ensure!(
        args.role.id().index() < sizing.n_feds,
        "{}: the campaign's teams have only {} AUVs",
        args.role,
        campaign.max_auvs()
    );
    let node = node(&config(&args.prefix)?, &args.role.to_string())?;
    if args.incarnation > 0 {
        // The process this one replaces was SIGKILLed: free its ports first.
        node.blocking_cleanup_dead_nodes(Duration::from_secs(2));
    }
    // The grant listener stays here: the wait set borrows it for the whole run.
    let grant_listener =
        sizing.grant_event(&node, args.role.id())?.listener_builder().create().ctx("grant listener")?;
    let ws = waitset()?;
    let guard = ws.attach_notification(&grant_listener).ctx("attach grant listener")?;
    let waiter = Waiter { mode: args.wait, waitset: &ws, guard: &guard, listener: &grant_listener };

    let mut process = FederateProcess::open(args, campaign, sizing, node, factory)?;
    process.reporter.send(HELLO_ROUND, CLOCK, &[])?;
    loop {
        let grant = process.next_grant(&waiter)?;
        if grant.header.is_shutdown() {
            return process.shutdown(grant.header);
        }
        if let Ended::InOrder { round } = process.round(&grant, &waiter)? {
            return process.end(round, CLOCK);
        }
    }
}

/// One grant as received and checked: its header, and who sent it in words.
struct Grant {
    header: GrantHeader,
    grantor: String,
}

/// How a round ended the process early, if it did.
enum Ended {
    /// The round went on to its report; wait for the next grant.
    No,
    /// The clock shut the run down (in `round`) while this process was sending.
    InOrder { round: u64 },
}

/// One federate process between its hello and its shutdown: its ports, its
/// role's host, its part files, and the buffers every round reuses.
struct FederateProcess<'a> {
    args: &'a FederateArgs,
    role: Role,
    me: FedId,
    sizing: Sizing,
    node: Node<Srv>,
    grant_service: PubSubFactory<Srv, [WireGrantEntry], GrantHeader>,
    grants: Subscriber<Srv, [WireGrantEntry], GrantHeader>,
    reporter: Reporter,
    tap: Option<TapWriter>,
    inbound: Inbound,
    outbound: Outbound,
    host: RoleHost,
    /// Where the role's durable state goes before a restart (the fault plan).
    durable: PathBuf,
    senders: crate::identity::Senders,
    parts: PartsWriter,
    traffic: FedTraffic,
    /// The launcher's pid: when it changes, the launcher is gone.
    parent: u32,
    busy_wait: crate::wall::BusyWait,
    timeline: crate::timeline::Recorder,
    wait_from: f64,
    /// What this process receives and sends, for `auvsim replay` (only when
    /// the launcher asked: `--record ROLE`).
    recorder: crate::record::Recorder,
    recording: bool,
    entries: Vec<GrantEntry>,
    raw_entries: Vec<WireGrantEntry>,
    reports: Vec<WireReport>,
    /// What this sample's entries hand over, by receiver (`chain.rs`).
    handoffs: Vec<(FedId, WireGrantEntry)>,
    sent: Vec<Envelope>,
    /// The messages due for one entry, reused for every entry.
    due: Vec<Envelope>,
}

impl<'a> FederateProcess<'a> {
    /// Opens every port but the grant listener, builds the role's host, and,
    /// for a restarted process, takes back the durable state its predecessor
    /// left.
    fn open(
        args: &'a FederateArgs,
        campaign: Arc<Campaign>,
        sizing: Sizing,
        node: Node<Srv>,
        factory: Factory,
    ) -> anyhow::Result<Self> {
        let role = args.role;
        let me = role.id();
        let grant_service = sizing.grant(&node, me)?;
        let grants = grant_service.subscriber_builder().create().ctx("grant subscriber")?;
        let reporter = Reporter {
            role,
            done: slice_publisher(&sizing.done(&node)?)?,
            notifier: sizing.done_event(&node)?.notifier_builder().create().ctx("done notifier")?,
            notifies: args.wait.notifies(),
        };
        let tap = match campaign.tracing() {
            true => Some(TapWriter::create(crate::tap::service(&node, sizing.n_feds)?)?),
            false => None,
        };
        let n_auvs = campaign.max_auvs() as u16;
        let inbound = Inbound::open(&sizing, &node, role, n_auvs)?;
        let outbound = Outbound::open(&sizing, &node, role, n_auvs, CLOCK_WORD)?;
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
        let parts = PartsWriter::create(&args.run_dir, role, args.incarnation, campaign.tracing())?;
        let timeline = crate::timeline::Recorder::new(campaign.tracing(), me.0 as u32 + 1);
        let recorder = crate::record::Recorder::from_env(&args.run_dir, role, args.incarnation)?;
        Ok(FederateProcess {
            args,
            role,
            me,
            sizing,
            node,
            grant_service,
            grants,
            reporter,
            tap,
            inbound,
            outbound,
            host,
            durable,
            senders: Default::default(),
            parts,
            traffic: FedTraffic::default(),
            parent: std::os::unix::process::parent_id(),
            busy_wait: Default::default(),
            timeline,
            wait_from: crate::timeline::monotonic_us(),
            recording: recorder.on(),
            recorder,
            entries: Vec::new(),
            raw_entries: Vec::new(),
            reports: Vec::new(),
            handoffs: Vec::new(),
            sent: Vec::new(),
            due: Vec::new(),
        })
    }

    /// Waits for the next grant and checks it: the protocol it speaks, the
    /// process that really sent it, its entries, and what a hand-over may hold.
    fn next_grant(&mut self, waiter: &Waiter) -> anyhow::Result<Grant> {
        let (role, parent, recording) = (self.role, self.parent, self.recording);
        let (grants, entries, raw_entries) = (&self.grants, &mut self.entries, &mut self.raw_entries);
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
        let (header, bad, publisher): (GrantHeader, _, _) = self
            .busy_wait
            .waiting(|| waiter.until(poll, Duration::MAX, &mut launcher_alive(role, parent)))?
            .ok_or_else(|| anyhow::anyhow!("{role}: no grant"))?;
        let grantor = if header.from == CLOCK { "the clock".to_string() } else { FedId(header.from).to_string() };
        anyhow::ensure!(
            header.protocol == PROTOCOL_VERSION,
            "{role}: {grantor} speaks auvsim protocol {}, this federate speaks {PROTOCOL_VERSION}",
            header.protocol
        );
        // A grant comes from the clock, or from a federate handing a slot
        // over: the publisher's process must be the one it names.
        self.senders.check(&self.grant_service, publisher, header.from).map_err(|e| anyhow::anyhow!("{role}: {e}"))?;
        if let Some(e) = bad {
            anyhow::bail!("{role}: a malformed grant from {grantor}: {e}");
        }
        anyhow::ensure!(
            header.from == CLOCK
                || (!header.is_shutdown() && self.entries.iter().all(|e| e.kind == GrantKind::Advance)),
            "{role}: protocol violation by {grantor}: a hand-over may only hold ADVANCE entries (field `kind`)"
        );
        Ok(Grant { header, grantor })
    }

    /// The clock's shutdown: the learned tables, the timing and the timeline
    /// on disk, the part files closed, and a last report.
    fn shutdown(mut self, header: GrantHeader) -> anyhow::Result<()> {
        let role = self.role;
        if let Role::Auv(_) = role {
            self.parts.learned(&self.host.learned_tables())?;
        }
        self.traffic.timing = Some(self.busy_wait.report(&role.to_string()));
        self.timeline.write(
            &crate::parts::timeline_path(&self.args.run_dir, Some(role), self.args.incarnation),
            &role.to_string(),
        )?;
        self.end(header.round, header.from)
    }

    /// The part files closed, and the last report (to `grantor`).
    fn end(self, round: u64, grantor: u16) -> anyhow::Result<()> {
        self.parts.finish(&self.traffic)?;
        self.reporter.send(round, grantor, &[])
    }

    /// One round: every entry of the grant applied to the role's host with
    /// the messages due for it, then the sends, the hand-overs, the tap and
    /// the part files, and the report.
    fn round(&mut self, grant: &Grant, waiter: &Waiter) -> anyhow::Result<Ended> {
        let header = &grant.header;
        self.recorder.begin(header.round, header.from, &self.raw_entries);
        let busy_from = crate::timeline::monotonic_us();
        self.timeline.span("wait", "wait", self.wait_from, busy_from, serde_json::Value::Null);
        self.timeline.flow("grant", crate::timeline::flow_id(header.round, self.me.0, false), false);
        self.inbound.drain(&mut self.senders, &mut self.recorder)?;
        self.reports.clear();
        self.handoffs.clear();
        if let Some(tap) = &mut self.tap {
            tap.begin_round();
        }
        for i in 0..self.entries.len() {
            self.apply_entry(i, grant)?;
        }
        if let Some(to) = self.outbound.messages(&self.sizing, &self.node, &self.sent, &mut self.recorder)? {
            // The clock may have ended the run (a violation elsewhere)
            // and shut the receiver down: then the clock names the
            // cause, and this process ends in order.
            let grants = &self.grants;
            let shutdown = || Ok(grants.receive().ctx("receive grant")?.map(|s| *s.user_header()));
            let mut idle = launcher_alive(self.role, self.parent);
            if let Some(h) = waiter.until(shutdown, CLOCK_WORD, &mut idle)?.filter(GrantHeader::is_shutdown) {
                return Ok(Ended::InOrder { round: h.round });
            }
            anyhow::bail!("{}: messages to {to} were not delivered (inbox full or gone)", self.role);
        }
        self.sent.clear();
        if !self.handoffs.is_empty() {
            let notify = self.args.wait.notifies();
            self.outbound.hand_overs(
                &self.sizing,
                &self.node,
                header.round,
                &mut self.handoffs,
                notify,
                &mut self.recorder,
            )?;
        }
        if let Some(tap) = &mut self.tap {
            tap.publish()?;
        }
        // Before the report: what the clock counts as finished is on disk.
        self.parts.flush_if_dirty()?;
        if header.delay_us > 0 {
            // The fault plan's `slow`: wall time only, never a result.
            std::thread::sleep(Duration::from_micros(header.delay_us));
        }
        if header.from == CLOCK {
            self.timeline.flow("report", crate::timeline::flow_id(header.round, self.me.0, true), true);
        }
        self.recorder.end(&self.reports)?;
        self.reporter.send(header.round, header.from, &self.reports)?;
        self.wait_from = crate::timeline::monotonic_us();
        let args = serde_json::json!({ "entries": self.entries.len(), "reports": self.reports.len() });
        self.timeline.span(format!("round {}", header.round), "busy", busy_from, self.wait_from, args);
        Ok(Ended::No)
    }

    /// Entry `i` of the grant: its due messages checked, then applied; what
    /// it reports, hands over, taps or finishes goes where it belongs.
    fn apply_entry(&mut self, i: usize, grant: &Grant) -> anyhow::Result<()> {
        let (role, header, grantor) = (self.role, &grant.header, &grant.grantor);
        // The slots a few entries ahead: their records now, what the
        // records point at once they are near (auvsim_core::prefetch).
        if let Some(e) = self.entries.get(i + 2 * PREFETCH_AHEAD) {
            self.host.prefetch(e.slot, Stage::Record);
            self.inbound.mailbox.prefetch(e.slot, Stage::Record);
        }
        if let Some(e) = self.entries.get(i + PREFETCH_AHEAD) {
            self.host.prefetch(e.slot, Stage::Contents);
            self.inbound.mailbox.prefetch(e.slot, Stage::Contents);
        }
        let entry = &self.entries[i];
        match entry.kind {
            GrantKind::Advance | GrantKind::Rejoin { .. } => {
                self.inbound.mailbox.take_due_into(entry.slot, entry.at, &mut self.due)
            }
            _ => self.due.clear(),
        }
        self.traffic.inbox_messages += self.due.len() as u64;
        if header.from != CLOCK && !self.due.iter().any(|m| m.from.0 == header.from) {
            anyhow::bail!(
                "{role}: protocol violation by {grantor}: it handed over slot {} at {} without a message for it \
                 (docs/PROTOCOL.md §3)",
                entry.slot,
                entry.at
            );
        }
        if let Some(m) = self.due.iter().find(|m| m.delivery() < entry.at) {
            anyhow::bail!(
                "{role}: a message from {} ({}) was sent at {}, before the instant it could reach {role} \
                 ({}): field `sent_us` is a time in the past",
                m.from,
                m.body.name(),
                m.sent,
                entry.at
            );
        }
        match self.host.apply(entry, &self.due, &mut self.sent) {
            Applied::Reported(r) => {
                if r.restart {
                    // Before the report: the clock replaces this process next.
                    let tmp = self.durable.with_extension("json.tmp");
                    std::fs::write(&tmp, serde_json::to_vec(&self.host.durable_state())?).ctx("write durable log")?;
                    std::fs::rename(&tmp, &self.durable).ctx("write durable log")?;
                }
                self.reports.push(codec::encode_report(&r));
                self.handoffs.extend(auvsim_core::host::handoffs(&r).map(|(to, e)| (to, codec::encode_entry(&e))));
                if let Some(tap) = &mut self.tap {
                    let (trace, tracks) = self.host.untapped(entry.slot);
                    tap.record(trace, tracks, self.me);
                }
            }
            Applied::Failed(why) => anyhow::bail!("{why}"),
            Applied::Finished(f) => {
                if let (Some(tap), Role::Planner) = (&mut self.tap, role) {
                    tap.push(TapEvent::episode_end(&f, entry.at, self.me));
                }
                if let Err(what) = f.stats.check_finite() {
                    anyhow::bail!("{role}: cell {} episode {}: {what}", f.cell, f.episode);
                }
                self.parts.episode(f)?
            }
        }
        Ok(())
    }
}

/// A federate's reports to the clock: the done service and its event.
struct Reporter {
    role: Role,
    done: Publisher<Srv, [WireReport], DoneHeader>,
    notifier: Notifier<Srv>,
    /// Whether the clock waits on the event (not when it spins).
    notifies: bool,
}

impl Reporter {
    /// Tells the clock (or the federate that handed a slot over) that the
    /// round is done, with what it reports.
    fn send(&self, round: u64, grantor: u16, reports: &[WireReport]) -> anyhow::Result<()> {
        let role = self.role;
        let header = DoneHeader { round, from: role.id().0, grantor, protocol: PROTOCOL_VERSION };
        // The clock drains its queue whenever it waits: a full one empties.
        let reached = super::services::send_until_taken(&self.done, header, reports, CLOCK_WORD)?;
        anyhow::ensure!(reached == 1, "{role}: the clock did not receive its report (clock gone or queue full)");
        if self.notifies {
            self.notifier.notify().ctx("notify clock")?;
        }
        Ok(())
    }
}

/// What a federate does while it waits: it ends when the launcher that
/// started it is gone (its parent pid changed).
fn launcher_alive(role: Role, parent: u32) -> impl FnMut() -> anyhow::Result<()> {
    move || {
        anyhow::ensure!(std::os::unix::process::parent_id() == parent, "{role}: the launcher is gone, exiting");
        Ok(())
    }
}
