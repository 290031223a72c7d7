//! The files of a run's out folder, written the same way for every transport:
//! `episodes.csv`, `trace.jsonl`, `summary.json`, plus the resolved `scenario.toml`.
//!
//! Every result file is written atomically (`files::write_atomic`,
//! `files::AtomicWriter`); an out folder has one writer at a time
//! (`files::lock_folder`).

use crate::failed;
use crate::files::{lock_out_dir, stop_point, write_atomic, AtomicWriter, FolderLock};
use auvsim_core::results::{episodes_csv, merge_trace, sha256_hex, write_trace, EpisodeRecord};
use auvsim_core::run_output::RunOutput;
use auvsim_core::scenario::Scenario;
use serde::Serialize;
use std::fs;
use std::path::{Path, PathBuf};

/// How a run was made (the parts of the summary that are not results).
#[derive(Clone, Debug, Serialize)]
pub struct RunMeta {
    /// `--transport` (`iceoryx2` or `inproc`).
    pub transport: String,
    /// `--wait` of a co-sim run (none in process).
    pub wait_mode: Option<String>,
    /// Episodes the clock kept in flight (co-sim only; a fault plan with a
    /// kill forces 1).
    pub in_flight: Option<usize>,
    /// Threads of an in-process run.
    pub threads: Option<usize>,
    /// The co-sim's processes: `clock`, then each role (an outside one with
    /// its command); empty in process.
    pub processes: Vec<String>,
    /// Wall time of the whole execution, s (never a result).
    pub wall_time_s: f64,
    /// Whether every episode ran.
    pub complete: bool,
    /// Why the run stopped early, if it did.
    pub reason: Option<String>,
}

/// Mean, sample standard deviation and range of a list of values.
#[derive(Clone, Debug, Serialize)]
pub struct Moments {
    /// The arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1; 0 for one value).
    pub sd: f64,
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
}

impl Moments {
    /// The moments of `xs`; `None` when it is empty.
    pub fn of(xs: &[f64]) -> Option<Moments> {
        if xs.is_empty() {
            return None;
        }
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = if xs.len() > 1 { xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
        Some(Moments {
            mean,
            sd: var.sqrt(),
            min: xs.iter().copied().fold(f64::INFINITY, f64::min),
            max: xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }
}

/// Encoded size of the team plan, bytes (the paper's IV-D cost of
/// carrying rationales).
#[derive(Clone, Debug, Serialize)]
pub struct PlanBytes {
    /// With every rationale.
    pub with_rationales: usize,
    /// With none.
    pub without_rationales: usize,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Whether every episode ran.
    pub complete: bool,
    /// Why the run stopped early, if it did.
    pub reason: Option<String>,
    /// The scenario's `name`.
    pub scenario_name: String,
    /// As in [`RunMeta::transport`].
    pub transport: String,
    /// As in [`RunMeta::wait_mode`].
    pub wait_mode: Option<String>,
    /// As in [`RunMeta::in_flight`].
    pub in_flight: Option<usize>,
    /// As in [`RunMeta::threads`].
    pub threads: Option<usize>,
    /// As in [`RunMeta::processes`].
    pub processes: Vec<String>,
    /// The run seed.
    pub seed: u64,
    /// Episodes recorded in `episodes.csv`.
    pub episodes: usize,
    /// SHA-256 of `trace.jsonl` (the trace only).
    pub trace_hash: Option<String>,
    /// SHA-256 of `tracks.csv`, checked on its own (not part of the trace hash).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracks_hash: Option<String>,
    /// What the run shows of its missions, beside its other outputs.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mission_files: Vec<String>,
    /// SHA-256 of `episodes.csv`.
    pub episodes_csv_hash: String,
    /// As in [`RunMeta::wall_time_s`].
    pub wall_time_s: f64,
    /// Grants of a simulated instant, summed over episodes.
    pub instants_granted: u64,
    /// Clock rounds made (each serves every episode in flight).
    pub clock_rounds: u64,
    /// Messages per service: `inbox/<federate>`, `grant` (entries) and
    /// `done` (reports).
    pub messages_per_service: std::collections::BTreeMap<String, u64>,
    /// The plan's encoded size.
    pub plan_bytes: PlanBytes,
    /// Team completion time over episodes, simulated s (none without episodes).
    pub team_completion_s: Option<Moments>,
    /// Satellite calls per episode, mean.
    pub sat_calls_mean: f64,
    /// Wifi links formed per episode, mean.
    pub wifi_links_mean: f64,
    /// Replans per episode, mean.
    pub replans_mean: f64,
    /// Every vehicle lost (fault plan) in a recorded episode, in campaign
    /// order, with why (docs/FAULTS.md). Absent when none was lost.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub lost_vehicles: Vec<auvsim_core::loss::Loss>,
    /// Mean runs per episode of each policy that ran at all.
    pub policy_runs_mean: std::collections::BTreeMap<String, f64>,
    /// The gist of timing.json (wall time: never a result).
    pub timing: TimingBrief,
    /// The resolved scenario, as `scenario.toml` holds it.
    pub scenario: auvsim_core::scenario::ScenarioFile,
}

/// What the printed summary says of `timing.json`.
#[derive(Clone, Debug, Serialize)]
pub struct TimingBrief {
    /// Median clock-round wall latency, µs.
    pub round_p50_us: f64,
    /// 99th-percentile clock-round wall latency, µs.
    pub round_p99_us: f64,
    /// Simulated time over wall time (0 unless positive and finite).
    pub sim_to_wall: f64,
    /// The process with the most busy wall time, and that time.
    pub busiest: Option<(String, f64)>,
    /// How well a `--rt-factor` run kept pace (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime: Option<auvsim_core::timing::RealTime>,
}

/// A ratio to print: never NaN, infinite or negative.
fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() && v > 0.0 {
        v
    } else {
        0.0
    }
}

/// Builds `timing.json` from what the transport measured and what the run sent.
pub fn timing_report(out: &RunOutput, meta: &RunMeta) -> auvsim_core::timing::TimingReport {
    use auvsim_core::timing::ServiceTraffic;
    let element = |service: &str| -> usize {
        if service.starts_with("inbox/") {
            std::mem::size_of::<auvsim_core::msg::Envelope>()
        } else if service == "grant" || service == "handover" {
            std::mem::size_of::<auvsim_core::clock::GrantEntry>()
        } else {
            std::mem::size_of::<auvsim_core::clock::Report>()
        }
    };
    // A fold from +0.0: `Sum` of no floats is -0.0, which a failed run with
    // no episode printed as `simulated/wall -0×`.
    let simulated_time_s: f64 = out.episodes.iter().map(EpisodeRecord::team_completion_s).fold(0.0, |a, b| a + b);
    auvsim_core::timing::TimingReport {
        transport: meta.transport.clone(),
        wait_mode: meta.wait_mode.clone(),
        wall_time_s: meta.wall_time_s,
        simulated_time_s,
        sim_to_wall: finite_or_zero(simulated_time_s / meta.wall_time_s.max(1e-9)),
        clock_rounds: out.traffic.clock_rounds,
        round_latency_us: out.measured.round_histogram.stats(),
        processes: out.measured.processes.clone(),
        services: out
            .traffic
            .messages
            .iter()
            .map(|(name, n)| ServiceTraffic { name: name.clone(), messages: *n, bytes: *n * element(name) as u64 })
            .collect(),
        realtime: out.measured.realtime.clone(),
    }
}

/// Picks the out folder: the one given (refused if it already holds a run), or
/// a fresh one under `runs/` named after `name`, and locks it for as long as
/// the returned lock lives.
pub fn prepare_out_dir(given: Option<&Path>, name: &str) -> Result<(PathBuf, FolderLock), String> {
    let dir = match given {
        Some(d) => d.to_path_buf(),
        None => {
            let stamp =
                std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
            let base = format!("runs/{}-{}-{}", sanitize(name), stamp, std::process::id());
            PathBuf::from(base)
        }
    };
    fs::create_dir_all(&dir).map_err(|e| format!("--out {}: cannot create the folder: {e}", dir.display()))?;
    // The lock first, then the check: two runs started at once cannot both pass it.
    let lock = lock_out_dir(&dir, "--out")?;
    if dir.join("summary.json").exists() || dir.join("episodes.csv").exists() || dir.join("parts").exists() {
        return Err(format!("--out {}: the folder already holds a run; choose another folder", dir.display()));
    }
    Ok((dir, lock))
}

fn sanitize(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// Writes every output file and returns the summary.
pub fn write_run(dir: &Path, scenario: &Scenario, mut out: RunOutput, meta: RunMeta) -> std::io::Result<Summary> {
    let n = scenario.n_auvs();
    let csv = episodes_csv(&out.episodes, n, None);
    write_atomic(&dir.join("episodes.csv"), &csv)?;
    if !out.learned.is_empty() {
        // Load it back with `replan.table = "…/learned.json"`.
        write_atomic(&dir.join("learned.json"), &serde_json::to_vec_pretty(&out.learned)?)?;
    }
    // Lost vehicles, for the summary (their trace and track records were
    // added where the output was made: `RunOutput::record_losses`).
    let shared = std::sync::Arc::new(scenario.clone());
    let lost = auvsim_core::loss::losses(&|_| Some(shared.clone()), &out.episodes);
    let trace_hash = if scenario.trace {
        merge_trace(&mut out.trace);
        let mut file = AtomicWriter::create(&dir.join("trace.jsonl"))?;
        let hash = write_trace(&out.trace, &mut file)?;
        file.commit()?;
        Some(hash)
    } else {
        None
    };
    let (tracks_hash, mission_files) =
        if scenario.trace { write_mission(dir, scenario, &mut out)? } else { (None, Vec::new()) };
    let timing = timing_report(&out, &meta);
    write_atomic(&dir.join("timing.json"), &crate::stamp::json(&timing))?;
    stop_point()?;
    if let Err(e) = auvsim_plots::timing_plot::render(&timing, &dir.join("timing.png"), &dir.join("timing.svg")) {
        // A figure is not worth losing a run's results over.
        eprintln!("warning: cannot draw timing.png: {e:#}");
    }
    let (with, without) = scenario.plan.encoded_bytes();
    let completions: Vec<f64> = out.episodes.iter().map(EpisodeRecord::team_completion_s).collect();
    let mean = |f: &dyn Fn(&EpisodeRecord) -> f64| {
        if out.episodes.is_empty() {
            0.0
        } else {
            out.episodes.iter().map(f).sum::<f64>() / out.episodes.len() as f64
        }
    };
    let summary = Summary {
        complete: meta.complete,
        reason: meta.reason,
        scenario_name: scenario.name.clone(),
        transport: meta.transport,
        wait_mode: meta.wait_mode,
        in_flight: meta.in_flight,
        threads: meta.threads,
        processes: meta.processes,
        seed: scenario.seed,
        episodes: out.episodes.len(),
        trace_hash,
        tracks_hash,
        mission_files,
        episodes_csv_hash: sha256_hex(&csv),
        wall_time_s: meta.wall_time_s,
        instants_granted: out.traffic.instants_granted,
        clock_rounds: out.traffic.clock_rounds,
        messages_per_service: out.traffic.messages.clone(),
        plan_bytes: PlanBytes { with_rationales: with, without_rationales: without },
        team_completion_s: Moments::of(&completions),
        sat_calls_mean: mean(&|r| r.sat.calls as f64),
        wifi_links_mean: mean(&|r| r.wifi.links as f64),
        replans_mean: mean(&|r| r.replans() as f64),
        lost_vehicles: lost,
        policy_runs_mean: auvsim_core::policy::PolicyKind::ALL
            .iter()
            .map(|p| (p.name().to_string(), mean(&|r| r.policy_runs(*p) as f64)))
            .filter(|(_, m)| *m > 0.0)
            .collect(),
        timing: TimingBrief {
            round_p50_us: timing.round_latency_us.p50_us,
            round_p99_us: timing.round_latency_us.p99_us,
            sim_to_wall: timing.sim_to_wall,
            busiest: timing
                .processes
                .iter()
                .max_by(|a, b| a.busy_s.total_cmp(&b.busy_s))
                .map(|p| (p.name.clone(), p.busy_s)),
            realtime: timing.realtime.clone(),
        },
        scenario: scenario.to_file(),
    };
    write_atomic(&dir.join("summary.json"), &crate::stamp::json(&summary))?;
    // The run's scenario, self-contained, so it can be rerun as is.
    write_atomic(&dir.join("scenario.toml"), scenario.to_toml().as_bytes())?;
    Ok(summary)
}

/// The mission outputs of a traced run: `tracks.csv`, the map of episode 0
/// and `replay.html`. Returns the tracks' hash and the files written.
fn write_mission(
    dir: &Path,
    scenario: &Scenario,
    out: &mut RunOutput,
) -> std::io::Result<(Option<String>, Vec<String>)> {
    use crate::mission;
    auvsim_core::tracks::merge_tracks(&mut out.tracks);
    let hash = mission::write_tracks(dir, &out.tracks)?;
    let mut files = vec!["tracks.csv".to_string()];
    let campaign = auvsim_core::campaign::Campaign::single(std::sync::Arc::new(scenario.clone()));
    let first = mission::episode_points(&out.tracks, 0, 0);
    stop_point()?;
    if !first.is_empty() {
        match mission::draw_map(dir, &campaign, 0, 0, first) {
            Ok((png, svg)) => {
                for p in [png, svg] {
                    files.push(p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
                }
            }
            // A figure is not worth losing a run's results over.
            Err(e) => eprintln!("warning: cannot draw the mission map: {e:#}"),
        }
    }
    stop_point()?;
    mission::write_replay(dir, &campaign, &scenario.name, &out.tracks, &out.trace)?;
    files.push("replay.html".into());
    Ok((Some(hash), files))
}

/// `summary.json`'s reason for a run rebuilt by `auvsim recover`.
pub const RECOVERED: &str = "recovered from part files: the launcher ended before writing the results";

/// `auvsim recover DIR`: rebuilds the outputs of a co-sim run whose launcher
/// ended (SIGKILL, a crash) before writing them, from `campaign.json`,
/// `scenario.toml` and the processes' `parts/`, marked incomplete.
pub fn recover(dir: &Path) -> Result<Summary, super::Failure> {
    let refuse = |why: String| super::bad_input(format!("recover {}: {why}", dir.display()));
    let failed = |why: String| failed(format!("recover {}: {why}", dir.display()));
    if !dir.is_dir() {
        return Err(refuse("no such folder".into()));
    }
    let has_results = || dir.join("summary.json").exists();
    if has_results() {
        return Err(refuse("the folder already holds the run's results (summary.json); nothing to recover".into()));
    }
    for needed in [auvsim_core::campaign::FILE, "scenario.toml", auvsim_ipc::parts::PARTS_DIR] {
        if !dir.join(needed).exists() {
            return Err(refuse(format!("no {needed}: not the folder of a co-sim run (`auvsim run`)")));
        }
    }
    let _lock = lock_out_dir(dir, "recover").map_err(super::bad_input)?;
    if has_results() {
        return Err(refuse("the folder already holds the run's results (summary.json); nothing to recover".into()));
    }
    let campaign = auvsim_core::campaign::Campaign::load(&dir.join(auvsim_core::campaign::FILE))
        .map_err(|e| refuse(format!("campaign.json: {e:#}")))?;
    if campaign.cells.len() != 1 {
        return Err(refuse(format!(
            "campaign.json holds {} cells: recover rebuilds the folder of an `auvsim run`, not of an experiment",
            campaign.cells.len()
        )));
    }
    let scenario = Scenario::load(&dir.join("scenario.toml")).map_err(|e| refuse(e.0))?;
    // Both were written from one scenario; the summary is made from scenario.toml.
    if scenario.to_toml() != campaign.cells[0].scenario.to_toml() {
        return Err(refuse(
            "scenario.toml and campaign.json describe different scenarios (one of them was edited)".into(),
        ));
    }
    // The killed launcher's run is not live any more (`auvsim watch` finds none).
    let _ = fs::remove_file(dir.join(crate::files::PREFIX_FILE));
    let mut out = auvsim_ipc::parts::collect(dir, &campaign).map_err(|e| failed(format!("cannot read parts/: {e}")))?;
    out.record_losses(&campaign);
    let n_auvs = campaign.max_auvs();
    let mut processes = vec!["clock".to_string()];
    processes.extend(auvsim_core::ids::Role::all(n_auvs).iter().map(|r| r.to_string()));
    let meta = RunMeta {
        transport: "iceoryx2".into(),
        wait_mode: None,
        in_flight: auvsim_ipc::parts::read_clock_report(dir).map(|c| c.in_flight),
        threads: None,
        processes,
        wall_time_s: written_span_s(dir),
        complete: false,
        reason: Some(RECOVERED.into()),
    };
    write_run(dir, &scenario, out, meta).map_err(|e| failed(format!("cannot write the results: {e}")))
}

/// About how long the run went: from `campaign.json` to the last part file written.
fn written_span_s(dir: &Path) -> f64 {
    let modified = |p: &Path| fs::metadata(p).and_then(|m| m.modified()).ok();
    let Some(start) = modified(&dir.join(auvsim_core::campaign::FILE)) else { return 0.0 };
    let last = fs::read_dir(dir.join("parts"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| modified(&e.path()))
        .max()
        .unwrap_or(start);
    last.duration_since(start).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

/// The short human summary printed at the end of a run.
pub fn human_summary(s: &Summary, out_dir: &Path) -> String {
    let mut t = String::new();
    let procs = if s.processes.is_empty() { String::new() } else { format!(", {} processes", s.processes.len()) };
    t.push_str(&format!(
        "{}: {} episode(s), seed {}, transport {}{}{}\n",
        s.scenario_name,
        s.episodes,
        s.seed,
        s.transport,
        s.wait_mode.as_ref().map(|w| format!(" ({w} wait)")).unwrap_or_default(),
        procs
    ));
    if let Some(m) = &s.team_completion_s {
        t.push_str(&format!(
            "  team completion  mean {:.1} s, sd {:.1} s, min {:.1} s, max {:.1} s\n",
            m.mean, m.sd, m.min, m.max
        ));
    }
    t.push_str(&format!(
        "  per episode      {:.2} satellite calls, {:.2} wifi links, {:.2} replans\n",
        s.sat_calls_mean, s.wifi_links_mean, s.replans_mean
    ));
    if !s.lost_vehicles.is_empty() {
        t.push_str(&lost_line(&s.lost_vehicles, s.episodes));
    }
    if !s.policy_runs_mean.is_empty() {
        let runs: Vec<String> = s.policy_runs_mean.iter().map(|(p, m)| format!("{p} {m:.2}")).collect();
        t.push_str(&format!("  policy runs      {} per episode\n", runs.join(", ")));
    }
    t.push_str(&format!(
        "  plan size        {} bytes with rationales, {} without\n",
        s.plan_bytes.with_rationales, s.plan_bytes.without_rationales
    ));
    let msgs: u64 = s.messages_per_service.values().sum();
    let per_episode = if s.episodes > 0 { s.clock_rounds as f64 / s.episodes as f64 } else { 0.0 };
    t.push_str(&format!(
        "  co-sim           {} instants granted in {} clock rounds ({per_episode:.1} per episode), {} hand-overs, \
         {} messages, {:.3} s wall\n",
        s.instants_granted,
        s.clock_rounds,
        s.messages_per_service.get("handover").copied().unwrap_or(0),
        msgs,
        s.wall_time_s
    ));
    let tb = &s.timing;
    t.push_str(&format!(
        "  timing           round p50 {:.1} µs, p99 {:.1} µs; simulated/wall {:.0}×{}\n",
        tb.round_p50_us,
        tb.round_p99_us,
        tb.sim_to_wall,
        tb.busiest.as_ref().map(|(n, b)| format!("; busiest {n} ({b:.3} s busy)")).unwrap_or_default()
    ));
    if let Some(rt) = &tb.realtime {
        t.push_str(&format!(
            "  real time        F = {}: {:.3} s wall for {:.3} s target; worst lag {:.3} s, {} of {} grants late\n",
            rt.factor, rt.paced_wall_s, rt.target_wall_s, rt.max_lag_s, rt.late_grants, rt.paced_grants
        ));
    }
    if let Some(h) = &s.trace_hash {
        t.push_str(&format!("  trace hash       {h}\n"));
    }
    if let Some(h) = &s.tracks_hash {
        t.push_str(&format!("  tracks hash      {h}\n"));
    }
    if !s.complete {
        t.push_str(&format!("  INCOMPLETE: {}\n", s.reason.as_deref().unwrap_or("unknown reason")));
    }
    // What this run left, in reading order.
    let names =
        ["episodes.csv", "trace.jsonl", "tracks.csv", "summary.json", "timing.json", "timing.png", "timeline.json"];
    let present: Vec<&str> = names.into_iter().filter(|n| out_dir.join(n).exists()).collect();
    t.push_str(&format!("  outputs          {}/{{{}}}\n", out_dir.display(), present.join(",")));
    if present.contains(&"timeline.json") {
        t.push_str(
            "  timeline         timeline.json opens in https://ui.perfetto.dev (wall time per process and round)\n",
        );
    }
    let shown: Vec<&String> = s.mission_files.iter().filter(|f| f.as_str() != "tracks.csv").collect();
    if !shown.is_empty() {
        let names: Vec<&str> = shown.iter().map(|f| f.as_str()).collect();
        t.push_str(&format!("  mission          {}/{{{}}}\n", out_dir.display(), names.join(",")));
        t.push_str(&format!(
            "  see it           open replay.html in a browser; another episode's map: ./run.sh show {} --episode N\n",
            out_dir.display()
        ));
    }
    t
}

/// The printout's line on lost vehicles: how many, then each vehicle's first
/// loss and how many episodes it was lost in.
fn lost_line(lost: &[auvsim_core::loss::Loss], episodes: usize) -> String {
    let mut by_vehicle: std::collections::BTreeMap<(u32, u16), Vec<&auvsim_core::loss::Loss>> = Default::default();
    for l in lost {
        by_vehicle.entry((l.cell, l.auv)).or_default().push(l);
    }
    let each: Vec<String> = by_vehicle
        .values()
        .map(|ls| {
            let first = ls[0];
            format!(
                "{} in {} of {} episode(s), first in episode {} at {} s ({})",
                first.vehicle,
                ls.len(),
                episodes,
                first.episode,
                first.t_s,
                first.reason
            )
        })
        .collect();
    format!("  lost vehicles    {}: {}\n", lost.len(), each.join("; "))
}
