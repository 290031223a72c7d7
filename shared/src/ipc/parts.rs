//! Per-process result files in `<out>/parts/`, and their merge.
//!
//! Each federate process appends, at the end of every episode, one stats line
//! and its trace events; the launcher merges them into the run's outputs in a
//! fixed order, so results do not depend on which process wrote first. Parts
//! written before a crash survive it (partial results).

use crate::federate::TraceEvent;
use crate::ids::Role;
use crate::inproc::{inbox_service, RunOutput, Traffic};
use crate::results::EpisodeRecord;
use crate::scenario::Scenario;
use crate::stats::FedStats;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

#[derive(Serialize, Deserialize)]
struct StatsLine {
    episode: u32,
    stats: FedStats,
}

/// What a federate process counted, written when it shuts down.
#[derive(Serialize, Deserialize, Default)]
pub struct FedTraffic {
    pub inbox_messages: u64,
}

/// What the clock process counted.
#[derive(Serialize, Deserialize, Default, Clone, Debug)]
pub struct ClockReport {
    pub traffic: Traffic,
    /// Wall-clock latency of Advance rounds, µs: p50, p90, p99, max.
    pub round_latency_us: Option<[f64; 4]>,
    pub advance_rounds: u64,
}

pub fn parts_dir(run_dir: &Path) -> PathBuf {
    run_dir.join("parts")
}

fn file_stem(role: Role) -> String {
    role.to_string().replace(':', "-")
}

/// A federate process's writer.
pub struct PartsWriter {
    stats: BufWriter<File>,
    trace: Option<BufWriter<File>>,
    traffic_path: PathBuf,
}

impl PartsWriter {
    pub fn create(run_dir: &Path, role: Role, tracing: bool) -> std::io::Result<Self> {
        let dir = parts_dir(run_dir);
        fs::create_dir_all(&dir)?;
        let stem = file_stem(role);
        let stats = BufWriter::new(File::create(dir.join(format!("{stem}.stats.jsonl")))?);
        let trace = if tracing {
            Some(BufWriter::new(File::create(
                dir.join(format!("{stem}.trace.jsonl")),
            )?))
        } else {
            None
        };
        Ok(PartsWriter {
            stats,
            trace,
            traffic_path: dir.join(format!("{stem}.traffic.json")),
        })
    }

    /// Records one finished episode and flushes, so it survives a later crash.
    pub fn episode(
        &mut self,
        episode: u32,
        stats: FedStats,
        trace: &mut Vec<TraceEvent>,
    ) -> std::io::Result<()> {
        if let Some(w) = &mut self.trace {
            for e in trace.drain(..) {
                serde_json::to_writer(&mut *w, &e)?;
                w.write_all(b"\n")?;
            }
            w.flush()?;
        }
        trace.clear();
        serde_json::to_writer(&mut self.stats, &StatsLine { episode, stats })?;
        self.stats.write_all(b"\n")?;
        self.stats.flush()
    }

    pub fn finish(mut self, traffic: &FedTraffic) -> std::io::Result<()> {
        self.stats.flush()?;
        if let Some(w) = &mut self.trace {
            w.flush()?;
        }
        fs::write(&self.traffic_path, serde_json::to_vec(traffic)?)
    }
}

pub fn write_clock_report(run_dir: &Path, report: &ClockReport) -> std::io::Result<()> {
    fs::write(
        parts_dir(run_dir).join("clock.json"),
        serde_json::to_vec_pretty(report)?,
    )
}

pub fn read_clock_report(run_dir: &Path) -> Option<ClockReport> {
    serde_json::from_slice(&fs::read(parts_dir(run_dir).join("clock.json")).ok()?).ok()
}

pub fn clock_error_path(run_dir: &Path) -> PathBuf {
    parts_dir(run_dir).join("clock.error")
}

/// Merges all parts into one run output. Only episodes every federate
/// finished are kept, in episode order.
pub fn collect(run_dir: &Path, scenario: &Scenario) -> std::io::Result<RunOutput> {
    let dir = parts_dir(run_dir);
    let roles = Role::all(scenario.n_auvs());
    let mut by_episode: BTreeMap<u32, Vec<FedStats>> = BTreeMap::new();
    let mut out = RunOutput::default();
    for role in &roles {
        let stem = file_stem(*role);
        for line in read_lines(&dir.join(format!("{stem}.stats.jsonl")))? {
            let l: StatsLine = serde_json::from_str(&line).map_err(std::io::Error::other)?;
            by_episode.entry(l.episode).or_default().push(l.stats);
        }
        for line in read_lines(&dir.join(format!("{stem}.trace.jsonl")))? {
            out.trace
                .push(serde_json::from_str(&line).map_err(std::io::Error::other)?);
        }
        if let Ok(bytes) = fs::read(dir.join(format!("{stem}.traffic.json"))) {
            let t: FedTraffic = serde_json::from_slice(&bytes).map_err(std::io::Error::other)?;
            out.traffic
                .count(&inbox_service(role.id()), t.inbox_messages);
        }
    }
    let complete: Vec<u32> = by_episode
        .iter()
        .filter(|(_, s)| s.len() == roles.len())
        .map(|(e, _)| *e)
        .collect();
    out.trace.retain(|e| complete.contains(&e.episode));
    for e in complete {
        out.episodes.push(EpisodeRecord::from_stats(
            e,
            scenario.seed,
            scenario.n_auvs(),
            &by_episode[&e],
        ));
    }
    if let Some(clock) = read_clock_report(run_dir) {
        out.traffic.rounds = clock.traffic.rounds;
        for (k, v) in clock.traffic.messages {
            out.traffic.count(&k, v);
        }
    }
    Ok(out)
}

fn read_lines(path: &Path) -> std::io::Result<Vec<String>> {
    match File::open(path) {
        Ok(f) => BufReader::new(f)
            .lines()
            .filter(|l| !l.as_ref().is_ok_and(|l| l.is_empty()))
            .collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(e),
    }
}
