//! `auvsim-bridge connect ENDPOINT`: on this host it IS the role (the
//! launcher started it with the role's arguments, so identity.rs binds its
//! publishers to `--role`). Grants and inbox samples for the role go to the
//! far side; the remote federate's inbox samples, hand-overs and done
//! samples come back and are published here, in the order they left.

use super::frame::Frame;
use super::link::{Event, Link, Sender, Side};
use super::{files, Failure};
use auvsim_core::campaign::Campaign;
use auvsim_core::ids::{FedId, Role};
use auvsim_ipc::federate_host::FederateArgs;
use auvsim_ipc::services::{config, node, send_until_taken, slice_publisher, Sizing, Srv};
use auvsim_ipc::wait::{waitset, WaitMode, Waiter};
use auvsim_ipc::wire::{GrantHeader, WireEnvelope, WireGrantEntry};
use auvsim_ipc::Ctx;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// How long a sample may wait for its receiver's queue (as a federate's).
const PATIENCE: Duration = Duration::from_secs(2);
/// How long the far side may take to answer the link at the start.
const REACH: Duration = Duration::from_secs(10);

/// Runs the near end until the run's shutdown has been answered.
pub fn run(endpoint: &str, args: &FederateArgs) -> Result<(), Failure> {
    let role = args.role;
    let _ = check_parent(role);
    if args.incarnation > 0 {
        return Err(Failure::Input(format!(
            "{role} runs on another host (auvsim-bridge) and cannot be restarted by the fault plan: remove the \
             restart of {role}, or run it on this host"
        )));
    }
    if std::env::var_os(auvsim_ipc::record::ENV).is_some() {
        return Err(Failure::Input(format!("--record {role}: a role on another host (auvsim-bridge) is not recorded")));
    }
    if args.wait == WaitMode::Spin {
        return Err(Failure::Input(format!(
            "--wait spin: {role} runs on another host (auvsim-bridge), which waits on events: use block or hybrid"
        )));
    }
    super::link::check_endpoint(endpoint).map_err(Failure::Input)?;
    let campaign_path = args.run_dir.join(files::CAMPAIGN);
    let campaign_bytes = std::fs::read(&campaign_path)
        .map_err(|e| Failure::Run(format!("{role}: cannot read {}: {e}", campaign_path.display())))?;
    let campaign = Campaign::load(&campaign_path).map_err(|e| Failure::Run(format!("{role}: {e:#}")))?;
    let sizing = Sizing::new(campaign.max_auvs());
    if role.id().index() >= sizing.n_feds {
        return Err(Failure::Input(format!("{role}: the campaign's teams have only {} AUVs", campaign.max_auvs())));
    }
    // Refused before the run goes anywhere, not at the restart.
    let restarted = campaign.cells.iter().any(|c| {
        c.scenario.restarts.iter().any(|r| Role::Auv(r.auv) == role)
            || c.scenario.process_restarts.iter().any(|r| r.role == role)
    });
    if restarted {
        return Err(Failure::Input(format!(
            "{role} runs on another host (auvsim-bridge) and cannot be restarted by the fault plan: remove the \
             restart of {role}, or run it on this host"
        )));
    }
    let link = Link::open(Side::Near, endpoint).map_err(|e| Failure::Run(format!("{role}: {e:#}")))?;
    match run_linked(&link, &campaign, campaign_bytes, args) {
        Ok(()) => {
            link.close();
            Ok(())
        }
        Err(why) => {
            // A lost link can block zenoh's close and the sending thread
            // (congestion control Block): name the failure now, and let
            // the process's exit end them.
            std::mem::forget(link);
            Err(Failure::Run(why))
        }
    }
}

fn run_linked(link: &Link, campaign: &Campaign, campaign_bytes: Vec<u8>, args: &FederateArgs) -> Result<(), String> {
    let role = args.role;
    let ep = &link.endpoint;
    let lost = || {
        format!(
            "link to {ep} lost (the far side's session ended, or its host was silent for {:?})",
            super::link::SILENCE
        )
    };
    let start = Instant::now();
    loop {
        match link.recv(Duration::from_millis(50)) {
            Ok(Event::PeerUp) => break,
            Ok(Event::PeerGone) => return Err(lost()),
            Ok(Event::Frame(_)) => return Err(format!("link to {ep}: the far side spoke before the start")),
            Err(_) if start.elapsed() > REACH => {
                return Err(format!(
                    "cannot reach the bridge at {ep} within {REACH:?} (is `auvsim-bridge serve` running there?)"
                ))
            }
            Err(_) => check_parent(role)?,
        }
    }
    let tx = link.sender();
    let files = vec![(files::CAMPAIGN.to_string(), campaign_bytes)];
    tx.send(&Frame::Start { role: role.to_string(), files }).map_err(|e| format!("{e:#}"))?;

    let shutdown = Arc::new(super::Shutdown::default());
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready) = mpsc::channel();
    let pump = {
        let (cfg_prefix, shutdown, stop, tx) = (args.prefix.clone(), shutdown.clone(), stop.clone(), tx.clone());
        let sizing = Sizing::new(campaign.max_auvs());
        std::thread::Builder::new()
            .name("grants-out".into())
            .spawn(move || {
                let r = pump_grants(role, &cfg_prefix, sizing, &tx, &shutdown, &stop, &ready_tx);
                if let Err(e) = &r {
                    let _ = ready_tx.send(Err(format!("{e:#}")));
                }
                r.map_err(|e| format!("{e:#}"))
            })
            .map_err(|e| format!("{role}: cannot start a thread: {e}"))?
    };
    let out = match ready.recv() {
        Ok(Ok(())) => relay_back(link, &tx, campaign, args, &shutdown, &stop, &ready),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(format!("{role}: the grant thread ended before its ports existed")),
    };
    stop.store(true, Ordering::SeqCst);
    // The relay's outcome decides. After a failure the grant thread may be
    // blocked on the lost link: the process's exit ends it.
    if out.is_ok() {
        let _ = pump.join();
    }
    out
}

/// The launcher, this process's parent at the start.
static PARENT: std::sync::OnceLock<u32> = std::sync::OnceLock::new();

fn check_parent(role: Role) -> Result<(), String> {
    // Without the launcher nobody ends the run: exit, as a federate does.
    let now = std::os::unix::process::parent_id();
    if *PARENT.get_or_init(|| now) != now {
        return Err(format!("{role}: the launcher is gone, exiting"));
    }
    Ok(())
}

/// This host → far side: every grant sample for the role, after draining
/// the role's inbox (what a grant depends on was published before it).
fn pump_grants(
    role: Role,
    prefix: &str,
    sizing: Sizing,
    tx: &Sender,
    shutdown: &super::Shutdown,
    stop: &AtomicBool,
    ready: &mpsc::Sender<Result<(), String>>,
) -> anyhow::Result<()> {
    let me = role.id();
    let cfg = config(prefix)?;
    let node = node(&cfg, &role.to_string())?;
    let grants = sizing.grant(&node, me)?.subscriber_builder().create().ctx("grant subscriber")?;
    let grant_event = sizing.grant_event(&node, me)?;
    let listener = grant_event.listener_builder().create().ctx("grant listener")?;
    let inbox = sizing.inbox(&node, me)?.subscriber_builder().create().ctx("inbox subscriber")?;
    let ws = waitset()?;
    let guard = ws.attach_notification(&listener).ctx("attach grant listener")?;
    let waiter = Waiter { mode: WaitMode::Block, waitset: &ws, guard: &guard, listener: &listener };
    let _ = ready.send(Ok(()));
    let mut idle = || {
        anyhow::ensure!(!stop.load(Ordering::SeqCst), "stopped");
        check_parent(role).map_err(anyhow::Error::msg)
    };
    let mut batch: Vec<Frame> = Vec::new();
    loop {
        let poll = || -> anyhow::Result<Option<bool>> {
            batch.clear();
            // The grants first, then the inbox: every inbox sample a grant
            // depends on was queued before the grant was.
            let mut gs = Vec::new();
            while let Some(s) = grants.receive().ctx("receive grant")? {
                gs.push(Frame::Grant { to: me.0, header: *s.user_header(), entries: s.payload().to_vec() });
            }
            if gs.is_empty() {
                return Ok(None);
            }
            while let Some(s) = inbox.receive().ctx("receive inbox")? {
                batch.push(Frame::Inbox { to: me.0, messages: s.payload().to_vec() });
            }
            let mut last = false;
            for g in &gs {
                if let Frame::Grant { header, .. } = g {
                    if header.is_shutdown() && header.from == auvsim_ipc::wire::CLOCK {
                        shutdown.set(header.round);
                        last = true;
                    }
                }
            }
            batch.extend(gs);
            for f in &batch {
                tx.send(f)?;
            }
            Ok(Some(last))
        };
        match waiter.until(poll, Duration::MAX, &mut idle) {
            Ok(Some(true)) => return Ok(()),
            Ok(_) => {}
            Err(_) if stop.load(Ordering::SeqCst) => return Ok(()),
            Err(e) => return Err(e),
        }
    }
}

/// The ends of other federates' grant services, for the remote federate's hand-overs.
struct Handoff {
    publisher: Publisher<Srv, [WireGrantEntry], GrantHeader>,
    notifier: Notifier<Srv>,
}

/// Far side → this host: publishes each frame as the role would have.
fn relay_back(
    link: &Link,
    tx: &Sender,
    campaign: &Campaign,
    args: &FederateArgs,
    shutdown: &super::Shutdown,
    stop: &AtomicBool,
    pump: &mpsc::Receiver<Result<(), String>>,
) -> Result<(), String> {
    let role = args.role;
    let me = role.id();
    let ep = &link.endpoint;
    let stem = role.to_string().replace(':', "-");
    let sizing = Sizing::new(campaign.max_auvs());
    let e = |e: anyhow::Error| format!("{role}: {e:#}");
    let cfg = config(&args.prefix).map_err(e)?;
    let node = node(&cfg, &role.to_string()).map_err(e)?;
    let done = slice_publisher(&sizing.done(&node).map_err(e)?).map_err(e)?;
    let done_event = sizing.done_event(&node).map_err(e)?;
    let done_notifier = done_event.notifier_builder().create().ctx("done notifier").map_err(e)?;
    let mut outs: BTreeMap<u16, Publisher<Srv, [WireEnvelope], ()>> = BTreeMap::new();
    for to in auvsim_ipc::codec::receivers(role, campaign.max_auvs() as u16) {
        outs.insert(to.id().0, slice_publisher(&sizing.inbox(&node, to.id()).map_err(e)?).map_err(e)?);
    }
    let mut handoffs: BTreeMap<u16, Handoff> = BTreeMap::new();
    let parts = auvsim_ipc::parts::parts_dir(&args.run_dir);
    let lost = || {
        format!(
            "link to {ep} lost (the far side's session ended, or its host was silent for {:?})",
            super::link::SILENCE
        )
    };
    let valid_to = |to: u16| -> Result<FedId, String> {
        if (to as usize) < sizing.n_feds && to != me.0 {
            Ok(FedId(to))
        } else {
            Err(format!("link to {ep}: the far side sent a sample for federate {to}, not a peer of {role}"))
        }
    };
    loop {
        let ev = match link.recv(Duration::from_millis(50)) {
            Ok(ev) => ev,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if let Ok(Err(why)) = pump.try_recv() {
                    return Err(why);
                }
                check_parent(role)?;
                continue;
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => return Err(lost()),
        };
        let bytes = match ev {
            Event::Frame(b) => b,
            Event::PeerUp => continue,
            Event::PeerGone => return Err(lost()),
        };
        let frame =
            Frame::decode(&bytes).map_err(|why| format!("link to {ep}: a bad frame from the far side: {why}"))?;
        match frame {
            Frame::Inbox { to, messages } => {
                let to = valid_to(to)?;
                let publisher = match outs.entry(to.0) {
                    std::collections::btree_map::Entry::Occupied(o) => o.into_mut(),
                    std::collections::btree_map::Entry::Vacant(v) => {
                        v.insert(slice_publisher(&sizing.inbox(&node, to).map_err(e)?).map_err(e)?)
                    }
                };
                let reached = send_until_taken(publisher, (), &messages, PATIENCE).map_err(e)?;
                if reached != 1 && !shut_down_by_clock(shutdown) {
                    return Err(format!("{role}: messages to {to} were not delivered (inbox full or gone)"));
                }
            }
            Frame::Grant { to, header, entries } => {
                let to = valid_to(to)?;
                let link = match handoffs.entry(to.0) {
                    std::collections::btree_map::Entry::Occupied(o) => o.into_mut(),
                    std::collections::btree_map::Entry::Vacant(v) => {
                        let publisher = slice_publisher(&sizing.grant(&node, to).map_err(e)?).map_err(e)?;
                        let ev = sizing.grant_event(&node, to).map_err(e)?;
                        let notifier = ev.notifier_builder().create().ctx("hand-over notifier").map_err(e)?;
                        v.insert(Handoff { publisher, notifier })
                    }
                };
                let reached = send_until_taken(&link.publisher, header, &entries, PATIENCE).map_err(e)?;
                if reached != 1 {
                    return Err(format!("{role}: {to} is not listening for grants (process gone or queue full)"));
                }
                link.notifier.notify().ctx("notify hand-over").map_err(e)?;
            }
            Frame::Done { header, reports } => {
                let reached = send_until_taken(&done, header, &reports, PATIENCE).map_err(e)?;
                if reached != 1 {
                    return Err(format!("{role}: the clock did not receive its report (clock gone or queue full)"));
                }
                done_notifier.notify().ctx("notify clock").map_err(e)?;
                if shutdown.answered_by(header.round) {
                    // The run's last word from the role: its parts are written.
                    let _ = tx.send(&Frame::Bye);
                    stop.store(true, Ordering::SeqCst);
                    return Ok(());
                }
            }
            Frame::Part { name, bytes } => {
                let name = files::part_name(&name, &stem).map_err(|w| format!("link to {ep}: {w}"))?;
                files::write_atomic(&parts, name, &bytes)
                    .map_err(|err| format!("{role}: cannot write {}: {err}", parts.join(name).display()))?;
            }
            Frame::Failed { why } => {
                let _ = tx.send(&Frame::Bye);
                // The federate's own error file, if it wrote one, came as a part.
                let own = auvsim_ipc::parts::federate_error_path(&args.run_dir, role, 0);
                let theirs = std::fs::read_to_string(&own).ok().filter(|s| !s.trim().is_empty());
                return Err(match theirs {
                    Some(t) => format!("{t} (on the far side of the link to {ep})"),
                    None => format!("{role} on the far side of the link to {ep}: {why}"),
                });
            }
            Frame::Start { .. } | Frame::Bye | Frame::Beat => {
                return Err(format!("link to {ep}: the far side sent a frame only this side sends"))
            }
        }
    }
}

/// Whether the clock has already sent the role its shutdown (then a
/// receiver gone is the end of the run, not a fault of this role).
fn shut_down_by_clock(shutdown: &super::Shutdown) -> bool {
    let deadline = Instant::now() + PATIENCE;
    while Instant::now() < deadline {
        if shutdown.seen() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}
