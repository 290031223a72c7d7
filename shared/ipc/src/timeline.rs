//! The wall-clock timeline of a co-sim run (`timeline.json`), in the Chrome
//! Trace Event format that Perfetto (ui.perfetto.dev) and chrome://tracing
//! open: per process, its busy and waiting spans round by round, and every
//! grant (clock → federate) and report (federate → clock) as a flow arrow.
//!
//! Each process records its own events against `CLOCK_MONOTONIC`, which is
//! one clock for every process of the machine, and writes them at shutdown
//! to `parts/<stem>.timeline.json`; the launcher merges them ([`merge`]).
//! Wall time only: nothing here reaches a result. Recorded when the run
//! traces, at most [`MAX_EVENTS`] per process (the first ones; the file
//! says when it was cut).

use serde::{Deserialize, Serialize};
use std::path::Path;

/// Events kept per process: the first rounds of a long run.
pub const MAX_EVENTS: usize = 200_000;

/// Microseconds on the machine's monotonic clock (shared by its processes).
pub fn monotonic_us() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as f64 * 1e6 + ts.tv_nsec as f64 / 1e3
}

/// One Chrome trace event (the subset used here).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// The span's or flow's name (`process_name` in metadata).
    pub name: String,
    /// `X` a span, `s`/`f` a flow's start and end, `M` metadata.
    pub ph: String,
    /// The category (a flow's is its name).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub cat: String,
    /// When (a span's start), monotonic µs; from the earliest event once merged.
    #[serde(default)]
    pub ts: f64,
    /// A span's length, µs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dur: Option<f64>,
    /// The process lane: 0 the clock, 1 + id a federate.
    #[serde(default)]
    pub pid: u32,
    /// The thread lane (always 0).
    #[serde(default)]
    pub tid: u32,
    /// A flow's id ([`flow_id`]), the same at its start and end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u64>,
    /// `e`: a flow end binds to the slice that encloses it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bp: Option<String>,
    /// Extra fields the viewer shows with the event.
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub args: serde_json::Value,
}

/// Flow ids stay below 2^53: JavaScript viewers (Perfetto, chrome://tracing)
/// parse them as doubles, which merge larger neighbouring ids.
pub const FLOW_ID_LIMIT: u64 = 1 << 53;

/// The flow id of round `round`'s grant to (or report from) federate `fed`:
/// `(round · 2^16 + fed) · 2 + report`, unique for the first 2^36 rounds and
/// wrapped below [`FLOW_ID_LIMIT`] after that.
pub fn flow_id(round: u64, fed: u16, report: bool) -> u64 {
    (round.wrapping_shl(17) | u64::from(fed) << 1 | u64::from(report)) % FLOW_ID_LIMIT
}

/// One process's recorder.
#[derive(Debug, Default)]
pub struct Recorder {
    /// Whether it records (the run traces).
    pub on: bool,
    /// The events recorded so far, at most [`MAX_EVENTS`].
    pub events: Vec<Event>,
    /// Whether events were dropped past [`MAX_EVENTS`].
    pub cut: bool,
    pid: u32,
}

impl Recorder {
    /// `pid`: the process's lane in the timeline (0 the clock, 1 + id a federate).
    pub fn new(on: bool, pid: u32) -> Self {
        Recorder { on, events: Vec::new(), cut: false, pid }
    }

    fn push(&mut self, e: Event) {
        if self.events.len() < MAX_EVENTS {
            self.events.push(e);
        } else {
            self.cut = true;
        }
    }

    /// A span from `from_us` to `to_us` (monotonic µs).
    pub fn span(&mut self, name: impl Into<String>, cat: &str, from_us: f64, to_us: f64, args: serde_json::Value) {
        if !self.on {
            return;
        }
        let e = Event {
            name: name.into(),
            ph: "X".into(),
            cat: cat.into(),
            ts: from_us,
            dur: Some((to_us - from_us).max(0.0)),
            pid: self.pid,
            tid: 0,
            id: None,
            bp: None,
            args,
        };
        self.push(e);
    }

    /// A flow's start (`start`) or end, now.
    pub fn flow(&mut self, name: &str, id: u64, start: bool) {
        if !self.on {
            return;
        }
        let e = Event {
            name: name.into(),
            ph: if start { "s" } else { "f" }.into(),
            cat: name.into(),
            ts: monotonic_us(),
            dur: None,
            pid: self.pid,
            tid: 0,
            id: Some(id),
            bp: (!start).then(|| "e".into()),
            args: serde_json::Value::Null,
        };
        self.push(e);
    }

    /// Writes the process's events (with its name) to `path`.
    pub fn write(&self, path: &Path, name: &str) -> std::io::Result<()> {
        if !self.on {
            return Ok(());
        }
        let mut events = vec![Event {
            name: "process_name".into(),
            ph: "M".into(),
            cat: String::new(),
            ts: 0.0,
            dur: None,
            pid: self.pid,
            tid: 0,
            id: None,
            bp: None,
            args: serde_json::json!({ "name": name }),
        }];
        if self.cut {
            events[0].args["cut_after_events"] = MAX_EVENTS.into();
        }
        events.extend(self.events.iter().cloned());
        std::fs::write(path, serde_json::to_vec(&events)?)
    }
}

/// Merges the processes' timelines in `parts/` into one Chrome trace, with
/// times from the earliest event and `metadata` (the format's own key for
/// facts about the trace); `None` if no process recorded one.
pub fn merge(parts_dir: &Path, metadata: serde_json::Value) -> std::io::Result<Option<Vec<u8>>> {
    let mut files: Vec<_> = match std::fs::read_dir(parts_dir) {
        Ok(d) => d.flatten().map(|e| e.path()).filter(|p| p.to_string_lossy().ends_with(".timeline.json")).collect(),
        Err(_) => return Ok(None),
    };
    files.sort();
    let mut events = Vec::new();
    for f in &files {
        let mut e: Vec<Event> = serde_json::from_slice(&auvsim_core::input::read(f, auvsim_core::input::PART)?)
            .map_err(|e| std::io::Error::other(format!("{}: {e}", f.display())))?;
        events.append(&mut e);
    }
    if events.is_empty() {
        return Ok(None);
    }
    let t0 = events.iter().filter(|e| e.ph != "M").map(|e| e.ts).fold(f64::INFINITY, f64::min);
    for e in events.iter_mut().filter(|e| e.ph != "M") {
        e.ts -= t0;
    }
    // Metadata first, then by time: the order viewers expect.
    events.sort_by(|a, b| (a.ph != "M").cmp(&(b.ph != "M")).then(a.ts.total_cmp(&b.ts)));
    let doc = serde_json::json!({ "displayTimeUnit": "ms", "metadata": metadata, "traceEvents": events });
    Ok(Some(serde_json::to_vec(&doc)?))
}

#[cfg(test)]
mod flow_id_tests {
    use super::*;

    /// Grants and reports of every federate and round get distinct ids, all
    /// below 2^53, even for huge round numbers.
    #[test]
    fn flow_ids_are_distinct_and_javascript_safe() {
        let mut seen = std::collections::BTreeSet::new();
        for round in [0, 1, 2, 63, 64, 1 << 20, (1 << 36) - 1] {
            for fed in [0, 1, 2, 63, 64, u16::MAX] {
                for report in [false, true] {
                    let id = flow_id(round, fed, report);
                    assert!(id < FLOW_ID_LIMIT, "{round} {fed} {report} -> {id}");
                    assert!(seen.insert(id), "duplicate id {id}");
                }
            }
        }
        assert!(flow_id(u64::MAX, u16::MAX, true) < FLOW_ID_LIMIT);
    }
}
