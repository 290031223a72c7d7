//! `auvsim replay DIR --role ROLE`: one federate run again alone, in this
//! process, from what its process received in a co-sim run made with
//! `--record ROLE` (`auvsim_ipc::record`).
//!
//! A federate is a sans-IO state machine, so its grants and inbox decide
//! everything it sends: fed the recorded rounds, the same code sends the
//! same messages, reports and hand-overs, and a federate changed since the
//! run is caught at the first one that differs, with both sides shown.
//! Nothing else runs, so a debugger sees only this federate:
//! `gdb --args target/release/auvsim replay DIR --role wifi`.

use crate::failed;
use crate::{bad_input, Failure};
use auvsim_core::campaign::Campaign;
use auvsim_core::clock::{FedSet, GrantKind};
use auvsim_core::host::{Applied, Mailbox, RoleHost};
use auvsim_core::ids::{FedId, Role};
use auvsim_ipc::codec;
use auvsim_ipc::record::RoundRecord;
use auvsim_ipc::wire::{WireEnvelope, WireGrantEntry, WireReport};
use std::path::PathBuf;
use std::sync::Arc;

/// The arguments of `auvsim replay`.
#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// The out folder of a co-sim run made with `--record ROLE`.
    pub dir: PathBuf,
    /// The federate to run again (`ocean`, `planner`, `wifi`, `satellite`, `auv:N`).
    #[arg(long)]
    pub role: Role,
}

/// What one replayed round sent, in the form the record keeps.
#[derive(Default)]
struct Replayed {
    sent: Vec<(u16, Vec<WireEnvelope>)>,
    handed_over: Vec<(u16, Vec<WireGrantEntry>)>,
    reports: Vec<WireReport>,
}

/// `auvsim replay`: runs the recorded role's federate again on what it
/// received, comparing each round's sends with the record; returns the
/// line to print.
pub fn replay(args: &ReplayArgs) -> Result<String, Failure> {
    let role = args.role;
    let campaign = Arc::new(
        Campaign::load(&args.dir.join(auvsim_core::campaign::FILE))
            .map_err(|e| bad_input(format!("{}: not a run folder: {e:#}", args.dir.display())))?,
    );
    let n_auvs = campaign.max_auvs() as u16;
    if role.id().index() >= 4 + n_auvs as usize {
        return Err(bad_input(format!("--role {role}: the run's team has only {n_auvs} AUVs")));
    }
    let path = auvsim_ipc::record::path(&args.dir, role);
    let text = auvsim_core::input::read_text(&path, auvsim_core::input::PART).map_err(|e| {
        bad_input(format!("{}: {e} (make the run with --record {role} to replay {role})", path.display()))
    })?;
    let me = role.id();
    let mut host = RoleHost::new(role, campaign);
    let mut mailbox = Mailbox::default();
    let (mut inbound, mut sent) = (Vec::new(), Vec::new());
    let (mut rounds, mut messages) = (0u64, 0u64);
    for (i, line) in text.lines().enumerate() {
        let at_line = || format!("{}:{}", path.display(), i + 1);
        let rec: RoundRecord =
            serde_json::from_str(line).map_err(|e| bad_input(format!("{}: not a round record: {e}", at_line())))?;
        if rec.host != auvsim_ipc::record::RecordHost::Rust {
            return Err(bad_input(format!(
                "{}: a Python host made this record; replay it with the federate's own script: \
                 python FEDERATE.py --replay {} --role {role}",
                at_line(),
                args.dir.display()
            )));
        }
        for w in rec.inbox.iter().flatten() {
            let m = codec::decode(w, me, n_auvs).map_err(|e| bad_input(format!("{}: inbox: {e}", at_line())))?;
            mailbox.put(m);
        }
        let mut out = Replayed::default();
        let mut handed: Vec<(FedId, WireGrantEntry)> = Vec::new();
        for w in &rec.entries {
            let entry = codec::decode_entry(w).map_err(|e| bad_input(format!("{}: entry: {e}", at_line())))?;
            match entry.kind {
                GrantKind::Advance | GrantKind::Rejoin { .. } => {
                    mailbox.take_due_into(entry.slot, entry.at, &mut inbound)
                }
                _ => inbound.clear(),
            }
            match host.apply(&entry, &inbound, &mut sent) {
                Applied::Reported(r) => {
                    out.reports.push(codec::encode_report(&r));
                    handed.extend(auvsim_core::host::handoffs(&r).map(|(to, e)| (to, codec::encode_entry(&e))));
                }
                Applied::Finished(_) => {}
                Applied::Failed(why) => return Err(failed(format!("round {}: {why}", rec.round))),
            }
        }
        // Grouped as the federate host sends: receivers in id order, each
        // sample in the order sent.
        for to in FedSet::of(sent.iter().map(|m| m.to)).iter() {
            out.sent.push((to.0, sent.iter().filter(|m| m.to == to).map(codec::encode).collect()));
        }
        messages += sent.len() as u64;
        sent.clear();
        handed.sort_by_key(|(to, _)| *to);
        for group in handed.chunk_by(|a, b| a.0 == b.0) {
            out.handed_over.push((group[0].0 .0, group.iter().map(|(_, e)| *e).collect()));
        }
        compare(&rec, &out, n_auvs)?;
        rounds += 1;
    }
    Ok(format!("replayed {role}: {rounds} rounds, {messages} messages sent, every one as recorded\n"))
}

/// The first difference between what was recorded and what was replayed.
fn compare(rec: &RoundRecord, out: &Replayed, n_auvs: u16) -> Result<(), Failure> {
    let round = format!("round {} (granted by {})", rec.round, grantor(rec.grantor));
    let show = |to: u16, w: &WireEnvelope| match codec::decode(w, FedId(to), n_auvs) {
        Ok(m) => format!("{m:?}"),
        Err(_) => format!("{w:?}"),
    };
    let receivers = |s: &[(u16, Vec<WireEnvelope>)]| s.iter().map(|(to, _)| FedId(*to).to_string()).collect::<Vec<_>>();
    if receivers(&rec.sent) != receivers(&out.sent) {
        return Err(failed(format!(
            "{round}: sent to {:?}, recorded {:?}",
            receivers(&out.sent),
            receivers(&rec.sent)
        )));
    }
    for ((to, recorded), (_, replayed)) in rec.sent.iter().zip(&out.sent) {
        let n = recorded.len().max(replayed.len());
        for k in 0..n {
            let (a, b) = (recorded.get(k), replayed.get(k));
            if a != b {
                let side = |w: Option<&WireEnvelope>| w.map_or("(none)".to_string(), |w| show(*to, w));
                return Err(failed(format!(
                    "{round}: message {} to {} differs\n  recorded: {}\n  replayed: {}",
                    k + 1,
                    FedId(*to),
                    side(a),
                    side(b)
                )));
            }
        }
    }
    if rec.reports != out.reports {
        let k = rec
            .reports
            .iter()
            .zip(&out.reports)
            .position(|(a, b)| a != b)
            .unwrap_or(rec.reports.len().min(out.reports.len()));
        return Err(failed(format!(
            "{round}: report {} differs\n  recorded: {:?}\n  replayed: {:?}",
            k + 1,
            rec.reports.get(k),
            out.reports.get(k)
        )));
    }
    if rec.handed_over != out.handed_over {
        return Err(failed(format!(
            "{round}: the hand-overs differ\n  recorded: {:?}\n  replayed: {:?}",
            rec.handed_over, out.handed_over
        )));
    }
    Ok(())
}

fn grantor(id: u16) -> String {
    match id {
        auvsim_ipc::wire::CLOCK => "the clock".to_string(),
        k => FedId(k).to_string(),
    }
}
