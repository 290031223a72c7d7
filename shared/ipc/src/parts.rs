//! Per-process result files in `<out>/parts/`, and their merge.
//!
//! Each federate process appends, at the end of every episode, one stats line,
//! its trace events and (an AUV) its track points; the launcher merges them into the run's outputs in a
//! fixed order, so results do not depend on which process wrote first. Parts
//! written before a crash survive it (partial results).
//!
//! Every line of a `.jsonl` part is `JSON<TAB>SUM`: SUM is the first 16 hex
//! digits of SHA-256(previous line's SUM, or for the first line the file's
//! name, `:` and the SHA-256 of the run's `campaign.json`, then the JSON), a
//! chain ([`Chain`]) bound to its file and to the campaign it was run from. `recover` and the merge read
//! only lines whose chain holds, so an edited, inserted, removed or moved
//! line is an error naming file and line, not a silently different number;
//! a torn last line (its writer killed mid-write) is still skipped. The chain
//! has no secret: it catches edits, not a forger who recomputes it.

use auvsim_core::campaign::Campaign;
use auvsim_core::federate::TraceEvent;
use auvsim_core::host::Finished;
use auvsim_core::ids::Role;
use auvsim_core::input;
use auvsim_core::results::EpisodeRecord;
use auvsim_core::run_output::{inbox_service, RunOutput, Traffic};
use auvsim_core::stats::FedStats;
use auvsim_core::tracks::TrackPoint;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

#[derive(Serialize, Deserialize)]
struct StatsLine {
    cell: u32,
    episode: u32,
    stats: FedStats,
}

/// What a federate process counted, written when it shuts down.
#[derive(Serialize, Deserialize, Default)]
pub struct FedTraffic {
    /// Messages it took from its inbox.
    pub inbox_messages: u64,
    /// Its busy and waiting wall time, and CPU time.
    #[serde(default)]
    pub timing: Option<auvsim_core::timing::ProcessTiming>,
}

/// What the clock process counted.
#[derive(Serialize, Deserialize, Default, Clone, Debug)]
pub struct ClockReport {
    /// The clock's counts: instants granted, rounds, messages per service.
    pub traffic: Traffic,
    /// Wall-clock latency of clock rounds, µs: p50, p90, p99, max.
    pub round_latency_us: Option<[f64; 4]>,
    /// Episodes kept in flight.
    pub in_flight: usize,
    /// The clock's busy and waiting wall time, and CPU time.
    #[serde(default)]
    pub timing: Option<auvsim_core::timing::ProcessTiming>,
    /// Wall latency of every clock round.
    #[serde(default)]
    pub round_histogram: auvsim_core::timing::LatencyHistogram,
    /// Pacing, with `--rt-factor` only.
    #[serde(default)]
    pub realtime: Option<auvsim_core::timing::RealTime>,
    /// The (cell, episode) whose failure ended the run: the merge keeps
    /// only the episodes before it, and its trace so far.
    #[serde(default)]
    pub failed_episode: Option<(u32, u32)>,
}

/// The folder of a run folder where every process writes its part files.
pub const PARTS_DIR: &str = "parts";

/// The parts folder of the run folder `run_dir`.
pub fn parts_dir(run_dir: &Path) -> PathBuf {
    run_dir.join(PARTS_DIR)
}

/// Where a process that the fault plan restarts leaves its durable log (its
/// federates' `Federate::durable_log`, by slot) for the fresh process: the
/// part of the process that survives, like a log on disk.
pub fn durable_path(run_dir: &Path, role: Role) -> PathBuf {
    parts_dir(run_dir).join(format!("{}.durable.json", file_stem(role, 0)))
}

/// The files of one process: `auv-2`, and `auv-2.r1`, `auv-2.r2` … for the
/// fresh processes of the fault plan's restarts (each writes its own).
fn file_stem(role: Role, incarnation: u32) -> String {
    let base = role.to_string().replace(':', "-");
    if incarnation == 0 {
        base
    } else {
        format!("{base}.r{incarnation}")
    }
}

/// The checksum chain of one part file (module doc).
#[derive(Clone, Debug)]
pub struct Chain {
    last: String,
}

impl Chain {
    /// The chain of the part file named `file_name` (e.g. `auv-1.stats.jsonl`)
    /// of the run whose `campaign.json` has the SHA-256 `campaign` (hex).
    pub fn new(file_name: &str, campaign: &str) -> Chain {
        Chain { last: format!("{file_name}:{campaign}") }
    }

    /// The SUM of the next line, whose JSON is `json`.
    pub fn next(&mut self, json: &[u8]) -> String {
        let mut bytes = Vec::with_capacity(self.last.len() + json.len());
        bytes.extend_from_slice(self.last.as_bytes());
        bytes.extend_from_slice(json);
        let mut sum = auvsim_core::results::sha256_hex(&bytes);
        sum.truncate(16);
        self.last.clone_from(&sum);
        sum
    }
}

/// The SHA-256 (hex) of the run's `campaign.json`, which seeds every chain.
pub fn campaign_sum(run_dir: &Path) -> std::io::Result<String> {
    let path = run_dir.join(auvsim_core::campaign::FILE);
    let bytes = input::read(&path, input::CAMPAIGN)
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
    Ok(auvsim_core::results::sha256_hex(&bytes))
}

/// The text of a part file named `file_name` holding `jsons`, one a line,
/// each sealed by its chain (what the writers write; tests forge with it).
pub fn sealed(file_name: &str, campaign: &str, jsons: &[&str]) -> String {
    let mut chain = Chain::new(file_name, campaign);
    jsons.iter().map(|j| format!("{j}\t{}\n", chain.next(j.as_bytes()))).collect()
}

/// One part file being appended to, line by line, sealed.
struct PartFile {
    out: BufWriter<File>,
    chain: Chain,
}

impl PartFile {
    fn create(dir: &Path, name: String, campaign: &str) -> std::io::Result<PartFile> {
        Ok(PartFile { out: BufWriter::new(File::create(dir.join(&name))?), chain: Chain::new(&name, campaign) })
    }

    fn record<T: Serialize>(&mut self, value: &T) -> std::io::Result<()> {
        let json = serde_json::to_vec(value)?;
        let sum = self.chain.next(&json);
        self.out.write_all(&json)?;
        self.out.write_all(b"\t")?;
        self.out.write_all(sum.as_bytes())?;
        self.out.write_all(b"\n")
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// A federate process's writer.
pub struct PartsWriter {
    stats: PartFile,
    trace: Option<PartFile>,
    tracks: Option<PartFile>,
    traffic_path: PathBuf,
    learned_path: PathBuf,
    unflushed: usize,
}

impl PartsWriter {
    /// Opens the part files of `role`'s process (`incarnation` 0, or the n-th restart), with trace and track files if `tracing`.
    pub(crate) fn create(run_dir: &Path, role: Role, incarnation: u32, tracing: bool) -> std::io::Result<Self> {
        let dir = parts_dir(run_dir);
        fs::create_dir_all(&dir)?;
        let stem = file_stem(role, incarnation);
        let sum = campaign_sum(run_dir)?;
        let stats = PartFile::create(&dir, format!("{stem}.stats.jsonl"), &sum)?;
        let trace = if tracing { Some(PartFile::create(&dir, format!("{stem}.trace.jsonl"), &sum)?) } else { None };
        // Only vehicles have tracks.
        let tracks = if tracing && matches!(role, Role::Auv(_)) {
            Some(PartFile::create(&dir, format!("{stem}.tracks.jsonl"), &sum)?)
        } else {
            None
        };
        Ok(PartsWriter {
            stats,
            trace,
            tracks,
            traffic_path: dir.join(format!("{stem}.traffic.json")),
            learned_path: dir.join(format!("{stem}.learned.json")),
            unflushed: 0,
        })
    }

    /// Records one finished episode (an abandoned one: its trace only). The
    /// host calls [`PartsWriter::flush`] before it reports the round to the
    /// clock, so every episode the clock counts as finished is on disk even
    /// if the process is SIGKILLed the next moment.
    pub fn episode(&mut self, f: Finished) -> std::io::Result<()> {
        if let Some(w) = &mut self.trace {
            for e in &f.trace {
                w.record(e)?;
            }
        }
        if let Some(w) = &mut self.tracks {
            for p in &f.tracks {
                w.record(p)?;
            }
        }
        if !f.abandoned {
            self.stats.record(&StatsLine { cell: f.cell, episode: f.episode, stats: f.stats })?;
        }
        self.unflushed += 1;
        Ok(())
    }

    /// Flushes whatever was written since the last flush: trace and tracks
    /// before stats, so a stats line never precedes them.
    pub fn flush_if_dirty(&mut self) -> std::io::Result<()> {
        if self.unflushed > 0 {
            self.flush()?;
        }
        Ok(())
    }

    /// Flushes trace and tracks before stats, so a stats line never precedes them.
    pub fn flush(&mut self) -> std::io::Result<()> {
        if let Some(w) = &mut self.trace {
            w.flush()?;
        }
        if let Some(w) = &mut self.tracks {
            w.flush()?;
        }
        self.unflushed = 0;
        self.stats.flush()
    }

    /// An AUV's learned tables by cell, at the end (nothing if it learned nothing).
    pub fn learned(&self, tables: &BTreeMap<u32, auvsim_core::learning::CostTable>) -> std::io::Result<()> {
        if tables.is_empty() {
            return Ok(());
        }
        fs::write(&self.learned_path, serde_json::to_vec(tables)?)
    }

    /// Flushes the parts and writes what the process counted (its `.traffic.json`); at shutdown.
    pub(crate) fn finish(mut self, traffic: &FedTraffic) -> std::io::Result<()> {
        self.flush()?;
        fs::write(&self.traffic_path, serde_json::to_vec(traffic)?)
    }
}

/// Writes the clock's report, `parts/clock.json`.
pub(crate) fn write_clock_report(run_dir: &Path, report: &ClockReport) -> std::io::Result<()> {
    fs::write(parts_dir(run_dir).join("clock.json"), serde_json::to_vec_pretty(report)?)
}

/// Reads `parts/clock.json` (`None` if it is missing or unreadable).
pub fn read_clock_report(run_dir: &Path) -> Option<ClockReport> {
    serde_json::from_slice(&input::read(&parts_dir(run_dir).join("clock.json"), input::SMALL).ok()?).ok()
}

/// Where a process writes its wall-clock timeline (`crate::timeline`).
pub fn timeline_path(run_dir: &Path, role: Option<Role>, incarnation: u32) -> PathBuf {
    let stem = role.map_or_else(|| "clock".to_string(), |r| file_stem(r, incarnation));
    parts_dir(run_dir).join(format!("{stem}.timeline.json"))
}

/// Where a federate process writes why it failed (the launcher names it).
pub fn federate_error_path(run_dir: &Path, role: Role, incarnation: u32) -> PathBuf {
    parts_dir(run_dir).join(format!("{}.error", file_stem(role, incarnation)))
}

/// Where the clock writes why it failed (the launcher names it).
pub fn clock_error_path(run_dir: &Path) -> PathBuf {
    parts_dir(run_dir).join("clock.error")
}

/// Merges all parts into one run output. Only episodes every federate
/// finished are kept, in (cell, episode) order; after a failure, only those
/// before the failed episode, plus the failed episode's trace so far. A torn
/// last line (a process killed mid-write) is ignored with the episode it
/// belonged to; any other line that cannot be read is an error naming it.
pub fn collect(run_dir: &Path, campaign: &Campaign) -> std::io::Result<RunOutput> {
    let dir = parts_dir(run_dir);
    let roles = Role::all(campaign.max_auvs());
    let mut by_episode: BTreeMap<(u32, u32), Vec<FedStats>> = BTreeMap::new();
    let mut trace: BTreeMap<(u32, u32), Vec<TraceEvent>> = BTreeMap::new();
    let mut tracks: BTreeMap<(u32, u32), Vec<TrackPoint>> = BTreeMap::new();
    let mut out = RunOutput::default();
    let sum = campaign_sum(run_dir)?;
    // Every role has its first process; restarted ones have more.
    let mut fed_timings = Vec::new();
    let mut processes = Vec::new();
    for role in &roles {
        processes.push((*role, 0));
        for i in (1..).take_while(|i| dir.join(format!("{}.stats.jsonl", file_stem(*role, *i))).exists()) {
            processes.push((*role, i));
        }
    }
    // A record of an episode the campaign does not have is an error naming it.
    let in_run = |path: &Path, line: usize, cell: u32, episode: u32| -> std::io::Result<()> {
        match campaign.cells.get(cell as usize) {
            Some(c) if episode < c.runs() => Ok(()),
            _ => Err(std::io::Error::other(format!(
                "{} line {line}: cell {cell}, episode {episode} is not in this run ({} cell(s) of {} episode(s))",
                path.display(),
                campaign.cells.len(),
                campaign.cells.first().map_or(0, |c| c.runs())
            ))),
        }
    };
    for (role, incarnation) in processes {
        let stem = file_stem(role, incarnation);
        let path = dir.join(format!("{stem}.stats.jsonl"));
        for (line, l) in read_records::<StatsLine>(&path, &sum)? {
            in_run(&path, line, l.cell, l.episode)?;
            by_episode.entry((l.cell, l.episode)).or_default().push(l.stats);
        }
        let path = dir.join(format!("{stem}.trace.jsonl"));
        for (line, e) in read_records::<TraceEvent>(&path, &sum)? {
            in_run(&path, line, e.cell, e.episode)?;
            trace.entry((e.cell, e.episode)).or_default().push(e);
        }
        let path = dir.join(format!("{stem}.tracks.jsonl"));
        for (line, p) in read_records::<TrackPoint>(&path, &sum)? {
            in_run(&path, line, p.cell, p.episode)?;
            tracks.entry((p.cell, p.episode)).or_default().push(p);
        }
        let learned = match role {
            Role::Auv(a) => input::read_if_exists(&dir.join(format!("{stem}.learned.json")), input::LEARNED)
                .map_err(|e| std::io::Error::other(format!("{stem}.learned.json: {e}")))?
                .map(|b| (a, b)),
            _ => None,
        };
        if let Some((a, bytes)) = learned {
            let tables = serde_json::from_slice(&bytes).map_err(std::io::Error::other)?;
            out.learned.add_auv(a, tables);
        }
        let traffic = input::read_if_exists(&dir.join(format!("{stem}.traffic.json")), input::SMALL)
            .map_err(|e| std::io::Error::other(format!("{stem}.traffic.json: {e}")))?;
        if let Some(bytes) = traffic {
            let t: FedTraffic = serde_json::from_slice(&bytes).map_err(std::io::Error::other)?;
            out.traffic.count(&inbox_service(role.id()), t.inbox_messages);
            if let Some(mut timing) = t.timing {
                if incarnation > 0 {
                    timing.name = format!("{} (restart {incarnation})", timing.name);
                }
                fed_timings.push(timing);
            }
        }
    }
    let clock = read_clock_report(run_dir);
    let failed = clock.as_ref().and_then(|c| c.failed_episode);
    for ((cell, episode), stats) in by_episode {
        if failed.is_some_and(|f| (cell, episode) >= f) {
            continue;
        }
        let s = &campaign.cell(cell).scenario;
        // Every role must have reported, except vehicles the fault plan kills.
        let may_be_missing =
            roles.iter().filter(|r| matches!(r, Role::Auv(a) if s.lost_at(episode, *a).is_some())).count();
        if stats.len() + may_be_missing < roles.len() {
            continue;
        }
        out.episodes.push(EpisodeRecord::from_stats(cell, episode, s.seed, s.n_auvs(), &stats));
        out.trace.extend(trace.remove(&(cell, episode)).unwrap_or_default());
        out.tracks.extend(tracks.remove(&(cell, episode)).unwrap_or_default());
    }
    if let Some(f) = failed {
        out.trace.extend(trace.remove(&f).unwrap_or_default());
        out.tracks.extend(tracks.remove(&f).unwrap_or_default());
    }
    if let Some(clock) = clock {
        out.measured.processes.extend(clock.timing.clone());
        out.measured.round_histogram = clock.round_histogram.clone();
        out.measured.realtime = clock.realtime.clone();
        out.traffic.instants_granted = clock.traffic.instants_granted;
        out.traffic.clock_rounds = clock.traffic.clock_rounds;
        for (k, v) in clock.traffic.messages {
            out.traffic.count(&k, v);
        }
    }
    out.measured.processes.extend(fed_timings);
    Ok(out)
}

/// The records of a part file with their line numbers, one sealed JSON
/// value per line. Only the last line may be unreadable, and only if it is
/// torn (no newline: its writer died mid-write); any other unreadable line,
/// or one whose checksum does not hold, is an error naming the file and line.
fn read_records<T: serde::de::DeserializeOwned>(path: &Path, campaign: &str) -> std::io::Result<Vec<(usize, T)>> {
    let text = match input::read_text(path, input::PART) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))),
    };
    let torn = !text.is_empty() && !text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut chain = Chain::new(&name, campaign);
    let mut out = Vec::with_capacity(lines.len());
    for (k, line) in lines.iter().enumerate() {
        let last_torn = torn && k + 1 == lines.len();
        let bad = |why: String| std::io::Error::other(format!("{} line {}: {why}", path.display(), k + 1));
        let Some((json, sum)) = line.rsplit_once('\t') else {
            if last_torn {
                break;
            }
            return Err(bad("cannot be read: no checksum (every line of a part ends in one)".into()));
        };
        if chain.next(json.as_bytes()) != sum {
            if last_torn {
                break;
            }
            return Err(bad(
                "its checksum does not hold (the line was edited, inserted, moved or removed before it, or campaign.json was edited)".into()
            ));
        }
        match serde_json::from_str(json) {
            Ok(v) => out.push((k + 1, v)),
            Err(e) => return Err(bad(format!("cannot be read: {e}"))),
        }
    }
    Ok(out)
}
