//! `bench --scaling` and `bench --peer`: how the co-sim grows with the team
//! size, the wait mode and the episodes in flight, and the lock-step pattern
//! on our transport against HELICS on the same machine, in the same run.

use auvsim_core::scenario::Scenario;
use auvsim_ipc::clock_host::percentiles;
use auvsim_ipc::wait::WaitMode;
use auvsim_launch::failed;
use auvsim_launch::supervisor::fresh_prefix;
use auvsim_launch::Failure;
use auvsim_plots::{render, Figure, Scale, Series};
use serde::Serialize;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Team sizes of both studies.
pub const TEAM_SIZES: [usize; 5] = [2, 4, 8, 16, 32];
/// Team sizes the scaling study adds beyond [`TEAM_SIZES`]: one process per
/// AUV on 2 cores, so blocking waits and K = 16 only, and few episodes.
pub const LARGE_TEAMS: [usize; 3] = [64, 128, 250];

/// Episodes of a large team's co-sim run.
fn large_team_episodes(n: usize) -> u32 {
    match n {
        0..=64 => 16,
        65..=128 => 8,
        _ => 4,
    }
}
/// Episodes in flight of the scaling study.
pub const IN_FLIGHT: [usize; 3] = [1, 16, 256];

fn cores() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// One cell of the scaling study.
#[derive(Serialize, Debug, Clone)]
pub struct ScalingRow {
    pub n_auvs: usize,
    /// `iceoryx2` (the co-sim) or `inproc` (one thread).
    pub transport: &'static str,
    pub processes: usize,
    pub wait: &'static str,
    pub in_flight: usize,
    pub episodes: u32,
    /// Why it was not run (spin without a core per process).
    pub skipped: Option<String>,
    pub wall_s: f64,
    pub clock_rounds: u64,
    /// Clock rounds per second of the clock's round time (1 / mean round latency).
    pub rounds_per_s: f64,
    /// Episodes over the whole wall time, process start-up included.
    pub episodes_per_s: f64,
    /// Clock round wall latency, µs: p50, p90, p99, max.
    pub round_us: Option<[f64; 4]>,
    /// CPU seconds of all the run's processes, and that over the wall time
    /// (how many cores the wait mode kept busy).
    pub cpu_s: f64,
    pub cores_busy: f64,
    /// Wall time per episode, ms (start-up included for the co-sim).
    pub ms_per_episode: f64,
}

/// Runs the generated N-vehicle mission (with a current, so it replans)
/// through the co-sim for every N × wait mode × K.
pub fn scaling(dir: &Path, waits: &[WaitMode], interrupted: &Arc<AtomicBool>) -> Result<Vec<ScalingRow>, Failure> {
    let mut rows = Vec::new();
    for &n in TEAM_SIZES.iter().chain(&LARGE_TEAMS) {
        let text = format!(
            "name = \"team-{n}\"\n[plan]\nauvs = {n}\n[current]\nsd_x = 0.05\nsd_y = 0.05\n[run]\ntrace = false\n"
        );
        let base = Scenario::from_toml(&text, Path::new(".")).map_err(|e| failed(e.0))?;
        let processes = n + 5;
        let large = LARGE_TEAMS.contains(&n);
        rows.push(inproc_row(&base, n, if large { 16 } else { 256 }, interrupted)?);
        let waits: Vec<WaitMode> = if large { vec![WaitMode::Block] } else { waits.to_vec() };
        let ks: &[usize] = if large { &[16] } else { &IN_FLIGHT };
        for &wait in &waits {
            for &k in ks {
                // Spinning processes share 2 cores by time slices: few episodes.
                let episodes = match wait {
                    _ if large => large_team_episodes(n),
                    WaitMode::Spin => (k as u32).max(8),
                    _ => (4 * k as u32).max(64),
                };
                let mut row = ScalingRow {
                    n_auvs: n,
                    transport: "iceoryx2",
                    processes,
                    wait: wait.name(),
                    in_flight: k,
                    episodes,
                    skipped: None,
                    wall_s: 0.0,
                    clock_rounds: 0,
                    rounds_per_s: 0.0,
                    episodes_per_s: 0.0,
                    round_us: None,
                    cpu_s: 0.0,
                    cores_busy: 0.0,
                    ms_per_episode: 0.0,
                };
                if wait == WaitMode::Spin && processes > 4 * cores() {
                    row.skipped = Some(format!(
                        "{processes} spinning processes on {} cores: a round waits for time slices",
                        cores()
                    ));
                    eprintln!(
                        "scaling N={n} {} K={k}: skipped ({})",
                        wait.name(),
                        row.skipped.as_deref().unwrap_or("")
                    );
                    rows.push(row);
                    continue;
                }
                let mut s = base.clone();
                s.set_episodes(episodes).map_err(|e| failed(e.0))?;
                let run_dir = dir.join(format!("scaling-n{n}-{}-k{k}", wait.name()));
                let campaign = auvsim_core::campaign::Campaign::single(Arc::new(s));
                let (wall_s, report) =
                    crate::timed::timed_cosim(&run_dir, &campaign, wait, k, &Default::default(), interrupted)?;
                row.wall_s = wall_s;
                row.clock_rounds = report.traffic.clock_rounds;
                // Rounds per second of round time: process start-up is not a round.
                row.rounds_per_s =
                    report.round_histogram.count as f64 / (report.round_histogram.sum_us / 1e6).max(1e-9);
                row.episodes_per_s = episodes as f64 / row.wall_s;
                row.round_us = report.round_latency_us;
                let parts = auvsim_ipc::parts::collect(&run_dir, &campaign).map_err(|e| failed(e.to_string()))?;
                row.cpu_s = parts.measured.processes.iter().filter_map(|p| p.cpu_s).sum();
                row.cores_busy = row.cpu_s / row.wall_s;
                row.ms_per_episode = row.wall_s * 1e3 / episodes as f64;
                eprintln!(
                    "scaling N={n} {} K={k}: {:.0} rounds/s, {:.1} episodes/s, round p50 {:.0} µs",
                    wait.name(),
                    row.rounds_per_s,
                    row.episodes_per_s,
                    row.round_us.map_or(0.0, |r| r[0])
                );
                rows.push(row);
            }
        }
    }
    let cells: Vec<RoundsCell> = rows
        .iter()
        .filter(|r| r.transport == "iceoryx2" && r.skipped.is_none() && !LARGE_TEAMS.contains(&r.n_auvs))
        .map(|r| RoundsCell { n: r.n_auvs, wait: r.wait.to_string(), k: r.in_flight, rounds_per_s: r.rounds_per_s })
        .collect();
    let waits: Vec<String> = waits.iter().map(|w| w.name().to_string()).collect();
    render(&rounds_figure(&cells, &waits), &dir.join("scaling.png"), &dir.join("scaling.svg"))
        .map_err(|e| failed(format!("{e:#}")))?;
    let costs: Vec<CostCell> = rows.iter().filter_map(CostCell::of).collect();
    render(&cost_figure(&costs), &dir.join("scaling-cost.png"), &dir.join("scaling-cost.svg"))
        .map_err(|e| failed(format!("{e:#}")))?;
    Ok(rows)
}

/// One co-sim cell of the rounds-per-second figure.
struct RoundsCell {
    n: usize,
    wait: String,
    k: usize,
    rounds_per_s: f64,
}

/// Clock rounds per second against the team size, a line per wait mode and K.
fn rounds_figure(cells: &[RoundsCell], waits: &[String]) -> Figure {
    let mut series = Vec::new();
    for wait in waits {
        for &k in &IN_FLIGHT {
            let points: Vec<(f64, f64, f64)> = cells
                .iter()
                .filter(|c| &c.wait == wait && c.k == k)
                .map(|c| (c.n as f64, c.rounds_per_s, 0.0))
                .collect();
            if !points.is_empty() {
                series.push(Series { label: format!("{wait}, K = {k}"), points });
            }
        }
    }
    Figure {
        title: "Co-sim scaling: clock rounds per second vs team size".into(),
        x_label: "AUVs in the team (log scale; processes = AUVs + 5)".into(),
        y_label: "clock rounds per second".into(),
        series,
        // Team sizes double: on a linear axis 2, 4 and 8 crowd the left edge.
        x_scale: Scale::Log2,
        ..Default::default()
    }
}

/// Redraws scaling.png/svg from a recorded scaling.json (the figure's
/// styles change; the numbers do not), into `dir`.
pub fn redraw(json: &Path, dir: &Path) -> Result<(), Failure> {
    // A file that cannot be read or is not a scaling.json is bad input (exit 2).
    let failed = |message: String| auvsim_launch::bad_input(message);
    let text = auvsim_core::input::read_text(json, auvsim_core::input::SMALL)
        .map_err(|e| failed(format!("cannot read {}: {e}", json.display())))?;
    let doc: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| failed(format!("{}: not a scaling.json: {e}", json.display())))?;
    // Written as `{host, rows}` since the large teams; a bare list before.
    let rows = match doc.get("rows").unwrap_or(&doc) {
        serde_json::Value::Array(rows) => rows.clone(),
        _ => return Err(failed(format!("{}: not a scaling.json: no list of rows", json.display()))),
    };
    let mut cells = Vec::new();
    let mut costs = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        let bad = || failed(format!("{}: row {i} lacks n_auvs, wait, in_flight or rounds_per_s", json.display()));
        if !r["skipped"].is_null() {
            continue;
        }
        // Recorded before the cost figure existed: no ms_per_episode.
        if let Some(ms) = r["ms_per_episode"].as_f64() {
            costs.push(CostCell {
                n: r["n_auvs"].as_u64().ok_or_else(bad)? as usize,
                transport: r["transport"].as_str().ok_or_else(bad)?.to_string(),
                wait: r["wait"].as_str().ok_or_else(bad)?.to_string(),
                k: r["in_flight"].as_u64().ok_or_else(bad)? as usize,
                ms_per_episode: ms,
            });
        }
        if r["transport"].as_str().is_some_and(|t| t != "iceoryx2")
            || LARGE_TEAMS.contains(&(r["n_auvs"].as_u64().unwrap_or(0) as usize))
        {
            continue;
        }
        cells.push(RoundsCell {
            n: r["n_auvs"].as_u64().ok_or_else(bad)? as usize,
            wait: r["wait"].as_str().ok_or_else(bad)?.to_string(),
            k: r["in_flight"].as_u64().ok_or_else(bad)? as usize,
            rounds_per_s: r["rounds_per_s"].as_f64().ok_or_else(bad)?,
        });
    }
    let waits = ["block", "spin", "hybrid"].map(String::from);
    let drawn = |e: anyhow::Error| failed(format!("{e:#}"));
    render(&rounds_figure(&cells, &waits), &dir.join("scaling.png"), &dir.join("scaling.svg")).map_err(drawn)?;
    if !costs.is_empty() {
        render(&cost_figure(&costs), &dir.join("scaling-cost.png"), &dir.join("scaling-cost.svg")).map_err(drawn)?;
    }
    Ok(())
}

/// The cost of an episode as the team grows, both transports: wall ms per
/// episode on a log10 axis (the transports differ by orders of magnitude),
/// team size on a log2 axis (2 … 250).
fn cost_figure(cells: &[CostCell]) -> Figure {
    let line = |label: &str, keep: &dyn Fn(&CostCell) -> bool| Series {
        label: label.to_string(),
        points: cells
            .iter()
            .filter(|c| c.ms_per_episode > 0.0 && keep(c))
            .map(|c| (c.n as f64, c.ms_per_episode, 0.0))
            .collect(),
    };
    Figure {
        title: "Cost of an episode vs team size (default mission, N AUVs, Gaussian current)".into(),
        x_label: "AUVs in the team (log scale; the co-sim runs AUVs + 5 processes; the last point is 250)".into(),
        y_label: "wall time per episode, ms (log scale)".into(),
        series: vec![
            line("co-sim, block, K = 16", &|c| c.transport == "iceoryx2" && c.wait == "block" && c.k == 16),
            line("co-sim, block, K = 256", &|c| c.transport == "iceoryx2" && c.wait == "block" && c.k == 256),
            line("in process, 1 thread", &|c| c.transport == "inproc"),
        ],
        x_scale: Scale::Log2,
        y_scale: Scale::Log10,
    }
}

/// One measured cell of the cost figure (from a run or a scaling.json).
struct CostCell {
    n: usize,
    transport: String,
    wait: String,
    k: usize,
    ms_per_episode: f64,
}

impl CostCell {
    fn of(r: &ScalingRow) -> Option<CostCell> {
        r.skipped.is_none().then(|| CostCell {
            n: r.n_auvs,
            transport: r.transport.to_string(),
            wait: r.wait.to_string(),
            k: r.in_flight,
            ms_per_episode: r.ms_per_episode,
        })
    }
}

/// The same mission in process on one thread: its cost per episode.
fn inproc_row(base: &Scenario, n: usize, episodes: u32, interrupted: &Arc<AtomicBool>) -> Result<ScalingRow, Failure> {
    let mut s = base.clone();
    s.set_episodes(episodes).map_err(|e| failed(e.0))?;
    let campaign = Arc::new(auvsim_core::campaign::Campaign::single(Arc::new(s)));
    let t0 = std::time::Instant::now();
    let (out, error) = auvsim_inproc::run_campaign(&campaign, 1, auvsim_inproc::Chains::ALL, interrupted, &|_| {});
    if let Some(e) = error {
        return Err(failed(format!("scaling N={n} in process: {e}")));
    }
    let wall_s = t0.elapsed().as_secs_f64();
    eprintln!("scaling N={n} in process: {:.2} ms per episode", wall_s * 1e3 / episodes as f64);
    Ok(ScalingRow {
        n_auvs: n,
        transport: "inproc",
        processes: 1,
        wait: "-",
        in_flight: 1,
        episodes,
        skipped: None,
        wall_s,
        clock_rounds: out.traffic.clock_rounds,
        rounds_per_s: 0.0,
        episodes_per_s: episodes as f64 / wall_s,
        round_us: None,
        cpu_s: wall_s,
        cores_busy: 1.0,
        ms_per_episode: wall_s * 1e3 / episodes as f64,
    })
}

/// One team size of the peer benchmark.
#[derive(Serialize, Debug, Clone)]
pub struct PeerRow {
    pub n: usize,
    pub steps: usize,
    /// Ours: lock steps per second and step latency p50/p99 (µs), block wait.
    pub ours_steps_per_s: f64,
    pub ours_step_us: [f64; 4],
    /// HELICS per core type: steps per second (None: failed or skipped, with why).
    pub helics: Vec<(String, Option<f64>, Option<String>)>,
    /// Ours over HELICS's fastest core type at this N.
    pub ratio_vs_fastest: Option<f64>,
    pub fastest_helics_core: Option<String>,
}

/// Steps per run of both sides (fewer for large teams: 2 cores).
fn steps_for(n: usize) -> usize {
    match n {
        0..=2 => 2000,
        3..=4 => 1500,
        5..=8 => 1000,
        9..=16 => 500,
        _ => 250,
    }
}

/// Our side: this process coordinates, `n` child processes work.
fn ours(n: usize, steps: usize, wait: WaitMode) -> Result<Vec<f64>, Failure> {
    let prefix = fresh_prefix();
    let exe = std::env::current_exe().map_err(|e| failed(e.to_string()))?;
    let mut children = Vec::new();
    for k in 0..n {
        let child = Command::new(&exe)
            .args(["lockstep-worker", "--prefix", &prefix, "--index", &k.to_string(), "--n", &n.to_string()])
            .args(["--wait", wait.name()])
            .stdout(Stdio::null())
            .spawn()
            .map_err(|e| failed(format!("cannot start a lock-step worker: {e}")))?;
        children.push(child);
    }
    let result = crate::pingpong::lockstep_coordinator(&prefix, n, steps, wait).map_err(|e| failed(format!("{e:#}")));
    for c in &mut children {
        if result.is_err() {
            let _ = c.kill();
        }
        let _ = c.wait();
    }
    auvsim_ipc::cleanup::remove_prefix_files(&prefix);
    result
}

/// The HELICS side: `bench/helics/lockstep.py`, or why it cannot run.
fn helics(script: &Path, n: usize, steps: usize, core: &str) -> Result<f64, String> {
    if !script.exists() {
        return Err(format!("{} not found", script.display()));
    }
    let out = Command::new("python3")
        .arg(script)
        .args(["--n", &n.to_string(), "--steps", &steps.to_string(), "--core", core, "--json", "--timeout-s", "120"])
        .stderr(Stdio::null())
        .output()
        .map_err(|e| format!("cannot run python3: {e}"))?;
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .map_err(|_| format!("no JSON from lockstep.py (exit {:?})", out.status.code()))?;
    if v["skipped"].as_bool() == Some(true) {
        return Err(format!("skipped: {}", v["reason"].as_str().unwrap_or("helics unavailable")));
    }
    v["steps_per_s"].as_f64().ok_or_else(|| format!("failed: {}", v["error"].as_str().unwrap_or("no steps_per_s")))
}

/// Whether HELICS can run here: its version, or why not.
fn helics_available(script: &Path) -> Result<String, String> {
    if !script.exists() {
        return Err(format!("{} not found", script.display()));
    }
    let out = Command::new("python3")
        .arg(script)
        .args(["--list-cores", "--json"])
        .stderr(Stdio::null())
        .output()
        .map_err(|e| format!("cannot run python3: {e}"))?;
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|_| "no answer from lockstep.py".to_string())?;
    match v["helics_version"].as_str() {
        Some(version) => Ok(version.to_string()),
        None => Err(v["reason"].as_str().unwrap_or("helics unavailable").to_string()),
    }
}

/// The peer benchmark for every team size.
pub fn peer(dir: &Path, cores_list: &[String]) -> Result<Vec<PeerRow>, Failure> {
    let script = auvsim_launch::source_root().join("bench/helics/lockstep.py");
    let available = helics_available(&script);
    match &available {
        Ok(v) => eprintln!("peer: HELICS {v}"),
        Err(why) => eprintln!("peer: HELICS skipped ({why}); install it with `bash bench/helics/install.sh`"),
    }
    let mut rows = Vec::new();
    for &n in &TEAM_SIZES {
        let steps = steps_for(n);
        let mut lat = ours(n, steps, WaitMode::Block)?;
        let p = percentiles(&mut lat).ok_or_else(|| failed("no lock steps measured"))?;
        let ours_steps_per_s = lat.len() as f64 / (lat.iter().sum::<f64>() / 1e6);
        eprintln!("peer N={n}: ours {ours_steps_per_s:.0} steps/s (p50 {:.0} µs)", p[0]);
        let mut helics_rows = Vec::new();
        for core in cores_list {
            let r = match &available {
                Ok(_) => helics(&script, n, steps, core),
                Err(why) => Err(format!("skipped: {why}")),
            };
            eprintln!(
                "peer N={n}: HELICS {core}: {}",
                r.as_ref().map_or_else(|e| e.clone(), |v| format!("{v:.0} steps/s"))
            );
            let (v, why) = match r {
                Ok(v) => (Some(v), None),
                Err(e) => (None, Some(e)),
            };
            helics_rows.push((core.clone(), v, why));
        }
        let fastest =
            helics_rows.iter().filter_map(|(c, v, _)| v.map(|v| (c.clone(), v))).max_by(|a, b| a.1.total_cmp(&b.1));
        rows.push(PeerRow {
            n,
            steps,
            ours_steps_per_s,
            ours_step_us: p,
            ratio_vs_fastest: fastest.as_ref().map(|(_, v)| ours_steps_per_s / v),
            fastest_helics_core: fastest.map(|(c, _)| c),
            helics: helics_rows,
        });
    }
    let mut series = vec![Series {
        label: "ours (iceoryx2, block)".into(),
        points: rows.iter().map(|r| (r.n as f64, r.ours_steps_per_s, 0.0)).collect(),
    }];
    for core in cores_list {
        let points: Vec<(f64, f64, f64)> = rows
            .iter()
            .filter_map(|r| {
                r.helics.iter().find(|(c, _, _)| c == core).and_then(|(_, v, _)| *v).map(|v| (r.n as f64, v, 0.0))
            })
            .collect();
        if !points.is_empty() {
            series.push(Series { label: format!("HELICS {core}"), points });
        }
    }
    let fig = Figure {
        title: "Lock step, one coordinator and N federates: steps per second".into(),
        x_label: "federates N".into(),
        y_label: "lock steps per second".into(),
        series,
        ..Default::default()
    };
    render(&fig, &dir.join("peer.png"), &dir.join("peer.svg")).map_err(|e| failed(format!("{e:#}")))?;
    Ok(rows)
}

/// Markdown tables of both studies, for BENCHMARKS.md.
pub fn markdown(scaling: &[ScalingRow], peer: &[PeerRow]) -> String {
    let mut t = String::new();
    if !scaling.is_empty() {
        t.push_str(
            "| N AUVs | transport | processes | wait | K | episodes | rounds/s | episodes/s | ms per episode | round p50 / p99 (µs) | cores busy |\n",
        );
        t.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
        for r in scaling {
            match &r.skipped {
                Some(why) => t.push_str(&format!(
                    "| {} | {} | {} | {} | {} | – | skipped: {why} | | | | |\n",
                    r.n_auvs, r.transport, r.processes, r.wait, r.in_flight
                )),
                None => t.push_str(&format!(
                    "| {} | {} | {} | {} | {} | {} | {:.0} | {:.1} | {:.2} | {:.0} / {:.0} | {:.2} |\n",
                    r.n_auvs,
                    r.transport,
                    r.processes,
                    r.wait,
                    r.in_flight,
                    r.episodes,
                    r.rounds_per_s,
                    r.episodes_per_s,
                    r.ms_per_episode,
                    r.round_us.map_or(0.0, |u| u[0]),
                    r.round_us.map_or(0.0, |u| u[2]),
                    r.cores_busy
                )),
            }
        }
    }
    if !peer.is_empty() {
        let cores: Vec<String> = peer[0].helics.iter().map(|(c, _, _)| c.clone()).collect();
        t.push_str("\n| N | steps | ours steps/s (p50 µs) |");
        for c in &cores {
            t.push_str(&format!(" HELICS {c} |"));
        }
        t.push_str(" ours / fastest HELICS |\n|---|---|---|");
        t.push_str(&"---|".repeat(cores.len() + 1));
        t.push('\n');
        for r in peer {
            t.push_str(&format!("| {} | {} | {:.0} ({:.0}) |", r.n, r.steps, r.ours_steps_per_s, r.ours_step_us[0]));
            for (_, v, why) in &r.helics {
                t.push_str(&match (v, why) {
                    (Some(v), _) => format!(" {v:.0} |"),
                    (None, Some(w)) => format!(" – ({w}) |"),
                    _ => " – |".into(),
                });
            }
            t.push_str(&match (&r.ratio_vs_fastest, &r.fastest_helics_core) {
                (Some(x), Some(c)) => format!(" {x:.1}× (vs {c}) |\n"),
                _ => " – |\n".into(),
            });
        }
    }
    t
}
