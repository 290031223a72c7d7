//! One session on the far host: receives the role and campaign.json,
//! recreates the run's services under its own iceoryx2 prefix, starts the
//! real federate (the command given at serve time, never one from the
//! network) and plays the clock and the other federates for it. At the end
//! it ships the federate's part files back. [`crate::serve`] removes what
//! the session leaves, however it ends.

use super::frame::Frame;
use super::link::{Event, Link, Sender, Side};
use super::{files, Failure};
use auvsim_core::campaign::Campaign;
use auvsim_core::ids::Role;
use auvsim_ipc::services::{config, node, send_until_taken, slice_publisher, Sizing, Srv};
use auvsim_ipc::wait::{waitset, WaitMode, Waiter};
use auvsim_ipc::wire::{GrantHeader, WireEnvelope, WireGrantEntry, CLOCK};
use auvsim_ipc::Ctx;
use iceoryx2::port::publisher::Publisher;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

const PATIENCE: Duration = Duration::from_secs(2);
/// How long the federate may take to exit after its last answer, and the
/// near side to say it has everything.
const END: Duration = Duration::from_secs(10);

/// What `serve` gives a session (never anything from the network).
#[derive(Clone, Debug)]
pub struct SessionArgs {
    /// The endpoint to listen on, `tcp/ADDR:PORT` (the one `serve` listens on).
    pub listen: String,
    /// The federate's command line; the role's arguments are appended.
    pub command: String,
    /// The session's own folder (its run folder is `work/run`).
    pub work: PathBuf,
    /// The session's own iceoryx2 prefix.
    pub prefix: String,
}

/// Runs one session: waits for the near side's start frame, runs the
/// federate under the session's own prefix and relays its samples until the
/// run ends or fails (the near side hears why, unless the link is gone).
pub fn run(a: &SessionArgs) -> Result<(), Failure> {
    let link = Link::open(Side::Far, &a.listen).map_err(|e| Failure::Run(format!("{e:#}")))?;
    let tx = link.sender();
    match session(&link, &tx, a) {
        Ok(()) => {
            link.close();
            Ok(())
        }
        Err(why) => {
            eprintln!("auvsim-bridge: session on {}: {why}", a.listen);
            // A lost link can block zenoh's close: `serve` cleans up after
            // this process's exit.
            std::mem::forget(link);
            Err(Failure::Run(why))
        }
    }
}

/// The failure of a link that is gone: nothing more can cross it.
fn lost(ep: &str) -> String {
    format!("link to {ep} lost")
}

fn session(link: &Link, tx: &Sender, a: &SessionArgs) -> Result<(), String> {
    let ep = &a.listen;
    let parent = std::os::unix::process::parent_id();
    let start = loop {
        match link.recv(Duration::from_millis(200)) {
            Ok(Event::Frame(b)) => break Frame::decode(&b).map_err(|w| format!("a bad first frame: {w}"))?,
            Ok(Event::PeerGone) => return Err(format!("link to {ep} lost before the session started")),
            Ok(Event::PeerUp) => {}
            Err(mpsc::RecvTimeoutError::Timeout) if std::os::unix::process::parent_id() == parent => {}
            Err(_) => return Err("serve is gone".into()),
        }
    };
    let fail = |why: String| {
        let _ = tx.send(&Frame::Failed { why: why.clone() });
        wait_bye(link);
        why
    };
    let (role, campaign) = prepare(start, &a.work).map_err(fail)?;
    let run_dir = a.work.join("run");
    let out = relay(link, tx, a, role, &campaign, &run_dir);
    // Unless the link is gone, the near side hears why.
    if let Some(why) = out.as_ref().err().filter(|w| **w != lost(&a.listen)).cloned() {
        // The federate's own words first (its error file is among its parts).
        let _ = ship_parts(tx, &run_dir);
        let _ = tx.send(&Frame::Failed { why });
        wait_bye(link);
    }
    out
}

/// Checks the start frame and lays out the session's run folder.
fn prepare(start: Frame, work: &Path) -> Result<(Role, Campaign), String> {
    let Frame::Start { role, files } = start else { return Err("the first frame was not a start".into()) };
    let role: Role = role.parse().map_err(|e| format!("role {role:?}: {e}"))?;
    let run_dir = work.join("run");
    let parts = auvsim_ipc::parts::parts_dir(&run_dir);
    std::fs::create_dir_all(&parts).map_err(|e| format!("cannot make {}: {e}", parts.display()))?;
    let [(name, bytes)] = files.as_slice() else {
        return Err(format!("{} files sent, not campaign.json alone", files.len()));
    };
    if name != files::CAMPAIGN {
        return Err(format!("a file named {name:?} sent, not {}", files::CAMPAIGN));
    }
    let path =
        files::write_atomic(&run_dir, files::CAMPAIGN, bytes).map_err(|e| format!("{}: {e}", run_dir.display()))?;
    let campaign = Campaign::load(&path).map_err(|e| format!("{e:#}"))?;
    if role.id().index() >= Sizing::new(campaign.max_auvs()).n_feds {
        return Err(format!("{role}: the campaign's teams have only {} AUVs", campaign.max_auvs()));
    }
    Ok((role, campaign))
}

fn relay(
    link: &Link,
    tx: &Sender,
    a: &SessionArgs,
    role: Role,
    campaign: &Campaign,
    run_dir: &Path,
) -> Result<(), String> {
    let ep = &a.listen;
    let me = role.id();
    let sizing = Sizing::new(campaign.max_auvs());
    let e = |e: anyhow::Error| format!("{e:#}");
    let shutdown = Arc::new(super::Shutdown::default());
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready) = mpsc::channel::<Result<(), String>>();
    let (held_tx, held) = mpsc::channel::<Frame>();
    let pump = {
        let (prefix, shutdown, stop, tx) = (a.prefix.clone(), shutdown.clone(), stop.clone(), tx.clone());
        std::thread::Builder::new()
            .name("dones-out".into())
            .spawn(move || {
                let r = pump_dones(role, &prefix, sizing, &tx, &shutdown, &stop, &ready_tx, &held_tx)
                    .map_err(|e| format!("{e:#}"));
                if let Err(why) = &r {
                    let _ = ready_tx.send(Err(why.clone()));
                }
                r
            })
            .map_err(|e| format!("cannot start a thread: {e}"))?
    };
    let stopped = |pump: std::thread::JoinHandle<Result<(), String>>| {
        stop.store(true, Ordering::SeqCst);
        let _ = pump.join();
    };
    match ready.recv() {
        Ok(Ok(())) => {}
        Ok(Err(why)) => return Err(why),
        Err(_) => return Err("the done thread ended before its ports existed".into()),
    }
    let cfg = config(&a.prefix).map_err(e)?;
    let node = node(&cfg, "bridge").map_err(e)?;
    let grant_service = sizing.grant(&node, me).map_err(e)?;
    let inbox_service = sizing.inbox(&node, me).map_err(e)?;
    let grant_notifier =
        sizing.grant_event(&node, me).map_err(e)?.notifier_builder().create().ctx("grant notifier").map_err(e)?;
    // One publisher per sender: the federate binds a publisher of a process
    // without a role to the first `from` it carries (identity.rs).
    let mut grants: BTreeMap<u16, Publisher<Srv, [WireGrantEntry], GrantHeader>> = BTreeMap::new();
    let mut inboxes: BTreeMap<u16, Publisher<Srv, [WireEnvelope], ()>> = BTreeMap::new();

    let mut child = spawn(&a.command, role, run_dir, &a.prefix)?;
    let out = (|| -> Result<(), String> {
        loop {
            if let Ok(done) = held.try_recv() {
                return finish(link, tx, &mut child, run_dir, done);
            }
            if let Some(status) = child.try_wait().map_err(|e| format!("{role}: {e}"))? {
                // A last look: it may have answered the shutdown just now.
                if let Ok(done) = held.recv_timeout(Duration::from_millis(500)) {
                    return finish(link, tx, &mut child, run_dir, done);
                }
                return Err(format!("{role} ({}) exited ({status}) before the run's end", a.command));
            }
            let ev = match link.recv(Duration::from_millis(50)) {
                Ok(ev) => ev,
                Err(mpsc::RecvTimeoutError::Timeout) => continue,
                Err(mpsc::RecvTimeoutError::Disconnected) => return Err(lost(ep)),
            };
            let bytes = match ev {
                Event::Frame(b) => b,
                Event::PeerUp => continue,
                Event::PeerGone => return Err(lost(ep)),
            };
            match Frame::decode(&bytes).map_err(|w| format!("a bad frame from the near side: {w}"))? {
                Frame::Inbox { to, messages } if to == me.0 => {
                    let from = messages.first().map_or(CLOCK, |m| m.from);
                    let p = match inboxes.entry(from) {
                        std::collections::btree_map::Entry::Occupied(o) => o.into_mut(),
                        std::collections::btree_map::Entry::Vacant(v) => {
                            v.insert(slice_publisher(&inbox_service).map_err(e)?)
                        }
                    };
                    if send_until_taken(p, (), &messages, PATIENCE).map_err(e)? != 1 {
                        return Err(format!("{role} did not take its inbox sample (process gone or queue full)"));
                    }
                }
                Frame::Grant { to, header, entries } if to == me.0 => {
                    if header.is_shutdown() && header.from == CLOCK {
                        shutdown.set(header.round);
                    }
                    let p = match grants.entry(header.from) {
                        std::collections::btree_map::Entry::Occupied(o) => o.into_mut(),
                        std::collections::btree_map::Entry::Vacant(v) => {
                            v.insert(slice_publisher(&grant_service).map_err(e)?)
                        }
                    };
                    if send_until_taken(p, header, &entries, PATIENCE).map_err(e)? != 1 {
                        return Err(format!("{role} is not listening for grants (process gone or queue full)"));
                    }
                    grant_notifier.notify().ctx("notify grant").map_err(e)?;
                }
                Frame::Bye => return Err("the near side ended the session".into()),
                f => return Err(format!("the near side sent a frame it may not send here: {}", kind(&f))),
            }
        }
    })();
    let _ = child.kill();
    let _ = child.wait();
    if out.as_ref().err() == Some(&lost(ep)) {
        // The done thread may be blocked on the lost link: the exit ends it.
        stop.store(true, Ordering::SeqCst);
    } else {
        stopped(pump);
    }
    out
}

fn kind(f: &Frame) -> &'static str {
    match f {
        Frame::Start { .. } => "start",
        Frame::Inbox { .. } => "inbox for another federate",
        Frame::Grant { .. } => "grant for another federate",
        Frame::Done { .. } => "done",
        Frame::Part { .. } => "part",
        Frame::Failed { .. } => "failed",
        Frame::Bye => "bye",
        Frame::Beat => "beat",
    }
}

/// Starts the federate as the launcher would (docs/PROTOCOL.md §1), in
/// this session's process group.
fn spawn(command: &str, role: Role, run_dir: &Path, prefix: &str) -> Result<Child, String> {
    let r = role.to_string();
    Command::new("/bin/sh")
        .arg("-c")
        .arg(format!("exec {command} \"$@\""))
        .arg(&r)
        .arg("--run-dir")
        .arg(run_dir)
        .arg("--prefix")
        .arg(prefix)
        .arg("--wait")
        .arg(WaitMode::Block.name())
        .arg("--role")
        .arg(&r)
        .arg("--incarnation")
        .arg("0")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| format!("cannot start {role} ({command}): {e}"))
}

/// The federate answered the shutdown: once it has exited, its part files,
/// then its last done, then the near side's bye.
fn finish(link: &Link, tx: &Sender, child: &mut Child, run_dir: &Path, done: Frame) -> Result<(), String> {
    let deadline = Instant::now() + END;
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
            _ => return Err(format!("the federate did not exit within {END:?} of its last answer")),
        }
    }
    ship_parts(tx, run_dir)?;
    tx.send(&done).map_err(|e| format!("{e:#}"))?;
    wait_bye(link);
    Ok(())
}

fn ship_parts(tx: &Sender, run_dir: &Path) -> Result<(), String> {
    let dir = auvsim_ipc::parts::parts_dir(run_dir);
    let parts = files::read_parts(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for (name, bytes) in parts {
        tx.send(&Frame::Part { name, bytes }).map_err(|e| format!("{e:#}"))?;
    }
    Ok(())
}

/// Waits (bounded) until the near side has everything, or is gone.
fn wait_bye(link: &Link) {
    let deadline = Instant::now() + END;
    while Instant::now() < deadline {
        match link.recv(Duration::from_millis(50)) {
            Ok(Event::Frame(b)) if matches!(Frame::decode(&b), Ok(Frame::Bye)) => return,
            Ok(Event::PeerGone) | Err(mpsc::RecvTimeoutError::Disconnected) => return,
            _ => {}
        }
    }
}

/// Federate → near side: on each done sample, first every hand-over grant
/// and then every inbox sample it published (all queued before the done),
/// then the done. The run's last done is held for [`finish`].
#[allow(clippy::too_many_arguments)]
fn pump_dones(
    role: Role,
    prefix: &str,
    sizing: Sizing,
    tx: &Sender,
    shutdown: &super::Shutdown,
    stop: &AtomicBool,
    ready: &mpsc::Sender<Result<(), String>>,
    held: &mpsc::Sender<Frame>,
) -> anyhow::Result<()> {
    let me = role.id();
    let cfg = config(prefix)?;
    let node = node(&cfg, "bridge-dones")?;
    let dones = sizing.done(&node)?.subscriber_builder().create().ctx("done subscriber")?;
    let done_event = sizing.done_event(&node)?;
    let listener = done_event.listener_builder().create().ctx("done listener")?;
    let mut others = Vec::new();
    for r in Role::all(sizing.n_feds - 4) {
        let id = r.id();
        if id == me {
            continue;
        }
        let inbox = sizing.inbox(&node, id)?.subscriber_builder().create().ctx("inbox subscriber")?;
        let grant = sizing.grant(&node, id)?.subscriber_builder().create().ctx("grant subscriber")?;
        // The event the federate notifies when it hands over (nobody waits on it here).
        let event = sizing.grant_event(&node, id)?;
        others.push((id, inbox, grant, event));
    }
    let ws = waitset()?;
    let guard = ws.attach_notification(&listener).ctx("attach done listener")?;
    let waiter = Waiter { mode: WaitMode::Block, waitset: &ws, guard: &guard, listener: &listener };
    let _ = ready.send(Ok(()));
    let mut idle = || {
        anyhow::ensure!(!stop.load(Ordering::SeqCst), "stopped");
        Ok(())
    };
    loop {
        let poll = || -> anyhow::Result<Option<bool>> {
            let mut ds = Vec::new();
            while let Some(s) = dones.receive().ctx("receive done")? {
                ds.push(Frame::Done { header: *s.user_header(), reports: s.payload().to_vec() });
            }
            if ds.is_empty() {
                return Ok(None);
            }
            // Grants before inboxes: a hand-over's messages were queued
            // before it, so draining the inboxes after catches them.
            let mut gs = Vec::new();
            for (id, _, grant, _) in &others {
                while let Some(s) = grant.receive().ctx("receive hand-over")? {
                    gs.push(Frame::Grant { to: id.0, header: *s.user_header(), entries: s.payload().to_vec() });
                }
            }
            for (id, inbox, _, _) in &others {
                while let Some(s) = inbox.receive().ctx("receive inbox")? {
                    tx.send(&Frame::Inbox { to: id.0, messages: s.payload().to_vec() })?;
                }
            }
            for g in &gs {
                tx.send(g)?;
            }
            for d in ds {
                if let Frame::Done { header, .. } = &d {
                    if shutdown.answered_by(header.round) {
                        let _ = held.send(d);
                        return Ok(Some(true));
                    }
                }
                tx.send(&d)?;
            }
            Ok(Some(false))
        };
        match waiter.until(poll, Duration::MAX, &mut idle) {
            Ok(Some(true)) => return Ok(()),
            Ok(_) => {}
            Err(_) if stop.load(Ordering::SeqCst) => return Ok(()),
            Err(e) => return Err(e),
        }
    }
}
