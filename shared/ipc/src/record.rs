//! What one federate process received and sent, round by round, for
//! `auvsim replay`: the run's `--record ROLE` sets `AUVSIM_RECORD` for that
//! role's process, which then writes `parts/<role>.record.jsonl`.
//!
//! A federate is a sans-IO state machine: its grants and inbox determine
//! everything it sends. So a record lets it run again alone, in one
//! process, under a debugger, and any change in what it sends shows at the
//! first message that differs (docs/PROTOCOL.md §13). The record holds the
//! wire structs field by field (the names of docs/protocol/layout.json), so
//! a program in another language can read it too.

use super::wire::{WireEnvelope, WireGrantEntry, WireReport};
use super::Ctx;
use auvsim_core::ids::Role;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The variable the launcher sets for a process to record.
pub const ENV: &str = "AUVSIM_RECORD";

/// Which host made a record. Each replays its own: the Rust host chains a
/// federate's own timers within an entry (docs/PROTOCOL.md §3) and the
/// Python host takes one instant per entry, so the same messages fall into
/// different rounds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RecordHost {
    /// The Rust federate host (`auvsim_ipc::federate_host`).
    #[default]
    Rust,
    /// The Python SDK's host.
    Python,
}

/// One round of one process, as it happened.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoundRecord {
    /// Absent in records made before it was written: the Rust host.
    #[serde(default)]
    pub host: RecordHost,
    /// The grant's round number.
    pub round: u64,
    /// Who granted: the clock ([`super::wire::CLOCK`]) or the federate
    /// that handed slots over.
    pub grantor: u16,
    /// The grant's entries, as received.
    pub entries: Vec<WireGrantEntry>,
    /// The inbox samples taken this round, each as it arrived.
    pub inbox: Vec<Vec<WireEnvelope>>,
    /// What it sent: one sample per receiver, receivers in id order.
    pub sent: Vec<(u16, Vec<WireEnvelope>)>,
    /// The hand-overs it made: one grant sample per receiver.
    pub handed_over: Vec<(u16, Vec<WireGrantEntry>)>,
    /// Its reports, in the entries' order.
    pub reports: Vec<WireReport>,
}

/// The record file of `role` in a run folder.
pub fn path(run_dir: &Path, role: Role) -> PathBuf {
    super::parts::parts_dir(run_dir).join(format!("{}.record.jsonl", role.to_string().replace(':', "-")))
}

/// Writes a process's rounds, one JSON line each, flushed per round (a run
/// that fails keeps its record up to the failure).
pub struct Recorder {
    out: Option<std::io::BufWriter<std::fs::File>>,
    /// The round being recorded.
    pub round: RoundRecord,
}

impl Recorder {
    /// Records when the launcher asked (`AUVSIM_RECORD`), else does nothing.
    pub fn from_env(run_dir: &Path, role: Role, incarnation: u32) -> anyhow::Result<Recorder> {
        let out = match std::env::var_os(ENV) {
            Some(_) if incarnation == 0 => {
                let p = path(run_dir, role);
                Some(std::io::BufWriter::new(std::fs::File::create(&p).ctx("create the record file")?))
            }
            // A restarted process: its record would interleave with its
            // predecessor's; replay covers runs without restarts of it.
            _ => None,
        };
        Ok(Recorder { out, round: RoundRecord::default() })
    }

    /// Whether this process records.
    pub(crate) fn on(&self) -> bool {
        self.out.is_some()
    }

    /// Starts a round's record.
    pub fn begin(&mut self, round: u64, grantor: u16, entries: &[WireGrantEntry]) {
        if self.on() {
            self.round = RoundRecord { round, grantor, entries: entries.to_vec(), ..Default::default() };
        }
    }

    /// Writes the round's record.
    pub fn end(&mut self, reports: &[WireReport]) -> anyhow::Result<()> {
        let Some(out) = &mut self.out else { return Ok(()) };
        self.round.reports = reports.to_vec();
        serde_json::to_writer(&mut *out, &self.round).ctx("write the record")?;
        out.write_all(b"\n").ctx("write the record")?;
        out.flush().ctx("write the record")
    }
}
