//! `auvsim bench`: in one run, the clock round latency of the multi-process
//! co-sim, the raw iceoryx2 two-process ping-pong with the same wait mode, and
//! episodes per second on both transports. Speed is measured here, never
//! asserted in tests.

use crate::pingpong::{self, End};
use auvsim_core::scenario::Scenario;
use auvsim_inproc as inproc;
use auvsim_ipc::clock_host::percentiles;
use auvsim_ipc::parts::ClockReport;
use auvsim_ipc::wait::WaitMode;
use auvsim_launch::failed;
use auvsim_launch::output::Moments;
use auvsim_launch::supervisor::fresh_prefix;
use auvsim_launch::{default_scenario, Failure};
use serde::Serialize;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Scenario to run (default: the built-in default scenario).
    pub scenario: Option<PathBuf>,
    /// Episodes per co-sim measurement.
    #[arg(long, default_value_t = 200)]
    pub episodes: u32,
    /// Episodes of the in-process measurement.
    #[arg(long, default_value_t = 20000)]
    pub inproc_episodes: u32,
    /// Round trips of the raw ping-pong.
    #[arg(long, default_value_t = 20000)]
    pub pings: usize,
    /// Episodes in flight in the co-sim.
    #[arg(long, default_value_t = auvsim_ipc::clock_host::DEFAULT_IN_FLIGHT)]
    pub in_flight: usize,
    /// Wait modes to measure (spin needs a free core per process to be meaningful).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "block,hybrid")]
    pub wait: Vec<WaitMode>,
    /// Where to write bench.json (default: runs/bench-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Instead: time the whole reproduction (`experiment all` at the paper's
    /// run counts) in process and through the co-sim, in this one run.
    #[arg(long)]
    pub reproduction: bool,
    /// Instead: the scaling study, N = 2 … 32 AUVs × block/spin/hybrid × K = 1, 16, 256, then
    /// N = 64, 128, 250 (block, K = 16), each also in process: scaling.png, scaling-cost.png.
    #[arg(long)]
    pub scaling: bool,
    /// Instead: redraw scaling.png/svg (and scaling-cost.png/svg when the rows
    /// have a cost per episode) into --out from a recorded scaling.json
    /// (the figures' styles changed, the numbers did not).
    #[arg(long, value_name = "SCALING_JSON")]
    pub redraw_scaling: Option<PathBuf>,
    /// Instead (or with --scaling): the lock-step peer benchmark against HELICS, N = 2 … 32.
    #[arg(long)]
    pub peer: bool,
    /// Instead: a Python ocean (examples/python/ocean.py, the project venv)
    /// against the built-in Rust ocean on configs/scripted-current.toml,
    /// alternating, `--episodes` each: round cost and episodes/s.
    #[arg(long)]
    pub federation: bool,
    /// Instead: what the mission files cost (trace, tracks.csv, map,
    /// replay.html): the default run and the reproduction with and without,
    /// alternating.
    #[arg(long)]
    pub mission: bool,
    /// HELICS core types the peer benchmark runs (`bench/helics/lockstep.py --list-cores`).
    #[arg(long, value_delimiter = ',', default_value = "zmq,tcp,tcp_ss,ipc,inproc")]
    pub helics_cores: Vec<String>,
}

/// `bench --reproduction`: both transports over the paper's 149 000 episodes.
fn reproduction(dir: &std::path::Path, interrupted: &Arc<AtomicBool>) -> Result<(), Failure> {
    use auvsim_launch::experiment::{run as experiment, ExperimentArgs};
    use auvsim_launch::{ExecArgs, Transport};
    let mut timings = Vec::new();
    for (name, transport) in [("inproc", Transport::Inproc), ("iceoryx2", Transport::Iceoryx2)] {
        let out = dir.join(format!("repro-{name}"));
        let args = ExperimentArgs {
            config: "all".into(),
            runs: None,
            seed: None,
            out: Some(out.clone()),
            shard: None,
            resume: false,
            tracks: None,
            exec: ExecArgs {
                transport,
                wait: WaitMode::Block,
                in_flight: auvsim_ipc::clock_host::DEFAULT_IN_FLIGHT,
                threads: None,
                round_timeout_ms: Some(5000),
                prefix: None,
                no_pipeline: false,
                no_chains: false,
                rt_factor: None,
                federates: Vec::new(),
                record: Vec::new(),
                allow_federates: false,
                live: false,
                live_port: 0,
            },
            quiet: true,
        };
        let t0 = std::time::Instant::now();
        experiment(&args, interrupted)?;
        let total = t0.elapsed().as_secs_f64();
        // Simulation time only (without writing outputs), from each experiment's summary.
        let mut sim = 0.0;
        let mut episodes = 0u64;
        let mut csvs = Vec::new();
        let mut subdirs: Vec<PathBuf> =
            std::fs::read_dir(&out).map_err(|e| failed(e.to_string()))?.flatten().map(|e| e.path()).collect();
        subdirs.sort();
        for d in subdirs {
            let s: serde_json::Value =
                serde_json::from_slice(&std::fs::read(d.join("summary.json")).map_err(|e| failed(e.to_string()))?)
                    .map_err(|e| failed(e.to_string()))?;
            sim += s["wall_time_s"].as_f64().unwrap_or(0.0);
            episodes += s["episodes"].as_u64().unwrap_or(0);
            csvs.push(std::fs::read(d.join("summary.csv")).map_err(|e| failed(e.to_string()))?);
        }
        eprintln!("{name}: {episodes} episodes, {sim:.2} s simulating, {total:.2} s with outputs");
        timings.push((name, episodes, sim, total, csvs));
    }
    let identical = timings[0].4 == timings[1].4;
    println!("machine: {}", machine_description());
    println!("| transport | episodes | simulation wall (s) | episodes/s | with outputs (s) |");
    println!("|---|---|---|---|---|");
    for (name, episodes, sim, total, _) in &timings {
        println!("| {name} | {episodes} | {sim:.2} | {:.0} | {total:.2} |", *episodes as f64 / sim);
    }
    let ratio = (timings[1].1 as f64 / timings[1].2) / (timings[0].1 as f64 / timings[0].2);
    println!("co-sim throughput / in-process throughput: {:.2}", ratio);
    println!("summary.csv identical on both transports: {identical}");
    if !identical {
        return Err(failed("the transports disagree on summary.csv"));
    }
    Ok(())
}

#[derive(Serialize, Debug)]
struct ModeResult {
    wait: &'static str,
    raw_rtt_us: [f64; 4],
    round_us: [f64; 4],
    round_over_raw_p50: f64,
    round_over_raw_p99: f64,
    cosim_episodes_per_s_k1: f64,
    cosim_episodes_per_s: f64,
    in_flight: usize,
    cosim_clock_rounds: u64,
    cosim_wall_s: f64,
}

#[derive(Serialize, Debug)]
struct BenchReport {
    machine: String,
    scenario: String,
    episodes_cosim: u32,
    episodes_inproc: u32,
    inproc_episodes_per_s: f64,
    modes: Vec<ModeResult>,
    team_completion_s: Option<Moments>,
}

/// The raw baseline: this process pings, a child `auvsim-bench pingpong` pongs.
fn raw_pingpong(mode: WaitMode, pings: usize) -> Result<Vec<f64>, Failure> {
    let prefix = fresh_prefix();
    let exe = std::env::current_exe().map_err(|e| failed(e.to_string()))?;
    let mut child = Command::new(exe)
        .args(["pingpong", "--prefix", &prefix, "--end", "pong", "--wait", mode.name()])
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| failed(format!("cannot start the ping-pong peer: {e}")))?;
    let result = pingpong::run(&prefix, End::Ping, mode, pings).map_err(|e| failed(format!("{e:#}")));
    if result.is_err() {
        let _ = child.kill();
    }
    let _ = child.wait();
    auvsim_ipc::cleanup::remove_prefix_files(&prefix);
    result
}

pub fn run(args: &BenchArgs, interrupted: &Arc<AtomicBool>) -> Result<(), Failure> {
    let base = match &args.scenario {
        Some(p) => Scenario::load(p).map_err(|e| auvsim_launch::bad_input(e.0))?,
        None => default_scenario().map_err(failed)?,
    };
    let dir = args.out.clone().unwrap_or_else(|| {
        let stamp =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
        PathBuf::from(format!("runs/bench-{stamp}"))
    });
    std::fs::create_dir_all(&dir).map_err(|e| failed(format!("cannot create {}: {e}", dir.display())))?;
    if args.reproduction {
        return reproduction(&dir, interrupted);
    }
    if let Some(json) = &args.redraw_scaling {
        return crate::scaling::redraw(json, &dir);
    }
    if args.scaling || args.peer {
        return studies(args, &dir, interrupted);
    }
    if args.federation {
        return crate::federation::run(args.episodes, &dir, interrupted);
    }
    if args.mission {
        return crate::mission::run(&dir, interrupted);
    }

    // In-process throughput.
    let mut s = base.clone();
    s.trace = false;
    s.set_episodes(args.inproc_episodes)
        .map_err(|e| auvsim_launch::bad_input(format!("--inproc-episodes: {}", e.0)))?;
    let s = Arc::new(s);
    let t0 = std::time::Instant::now();
    let campaign = Arc::new(auvsim_core::campaign::Campaign::single(s.clone()));
    let out = match inproc::run_campaign(&campaign, 1, inproc::Chains::ALL, interrupted, &|_| {}) {
        (out, None) => out,
        (_, Some(e)) => return Err(failed(e.to_string())),
    };
    let inproc_eps = s.episodes() as f64 / t0.elapsed().as_secs_f64();
    let completions: Vec<f64> = out.episodes.iter().map(|r| r.team_completion_s()).collect();
    eprintln!("inproc: {} episodes, {inproc_eps:.0} episodes/s", s.episodes());

    let mut modes = Vec::new();
    for &mode in &args.wait {
        let mut rtts = raw_pingpong(mode, args.pings)?;
        let raw = percentiles(&mut rtts).ok_or_else(|| failed("no ping-pong samples"))?;
        eprintln!("raw iceoryx2 ping-pong ({}): p50 {:.1} µs, p99 {:.1} µs", mode.name(), raw[0], raw[2]);

        let mut s = base.clone();
        s.trace = false;
        s.set_episodes(args.episodes).map_err(|e| auvsim_launch::bad_input(format!("--episodes: {}", e.0)))?;
        // One episode in flight: a round is then the protocol's own cost,
        // comparable with the raw round trip. Then the default batching, for
        // throughput.
        let cosim = |k: usize, tag: &str| -> Result<(f64, ClockReport), Failure> {
            let run_dir = dir.join(format!("cosim-{}-{tag}", mode.name()));
            let campaign = auvsim_core::campaign::Campaign::single(Arc::new(s.clone()));
            crate::timed::timed_cosim(&run_dir, &campaign, mode, k, &Default::default(), interrupted)
        };
        let (wall1, report1) = cosim(1, "k1")?;
        let round = report1.round_latency_us.ok_or_else(|| failed("no rounds measured"))?;
        let (wall, report) = cosim(args.in_flight, "batched")?;
        eprintln!(
            "co-sim ({}): round p50 {:.1} µs, p99 {:.1} µs with 1 episode in flight; {:.1} episodes/s with 1, {:.1} with {}",
            mode.name(),
            round[0],
            round[2],
            s.episodes() as f64 / wall1,
            s.episodes() as f64 / wall,
            args.in_flight
        );
        modes.push(ModeResult {
            wait: mode.name(),
            raw_rtt_us: raw,
            round_us: round,
            round_over_raw_p50: round[0] / raw[0],
            round_over_raw_p99: round[2] / raw[2],
            cosim_episodes_per_s_k1: s.episodes() as f64 / wall1,
            cosim_episodes_per_s: s.episodes() as f64 / wall,
            in_flight: args.in_flight,
            cosim_clock_rounds: report.traffic.clock_rounds,
            cosim_wall_s: wall,
        });
    }
    let report = BenchReport {
        machine: machine_description(),
        scenario: base.name.clone(),
        episodes_cosim: args.episodes,
        episodes_inproc: args.inproc_episodes,
        inproc_episodes_per_s: inproc_eps,
        modes,
        team_completion_s: Moments::of(&completions),
    };
    std::fs::write(dir.join("bench.json"), auvsim_launch::stamp::json(&report)).map_err(|e| failed(e.to_string()))?;
    println!("machine: {}", report.machine);
    println!("in-process: {:.0} episodes/s ({} episodes)", report.inproc_episodes_per_s, report.episodes_inproc);
    println!("| wait | raw RTT p50 / p99 (µs) | round p50 / p99 (µs), K = 1 | round/raw p50 | round/raw p99 | co-sim episodes/s, K = 1 | co-sim episodes/s, K = {} | co-sim / in-process |", args.in_flight);
    println!("|---|---|---|---|---|---|---|---|");
    for m in &report.modes {
        println!(
            "| {} | {:.1} / {:.1} | {:.1} / {:.1} | {:.2} | {:.2} | {:.1} | {:.1} | {:.3} |",
            m.wait,
            m.raw_rtt_us[0],
            m.raw_rtt_us[2],
            m.round_us[0],
            m.round_us[2],
            m.round_over_raw_p50,
            m.round_over_raw_p99,
            m.cosim_episodes_per_s_k1,
            m.cosim_episodes_per_s,
            m.cosim_episodes_per_s / report.inproc_episodes_per_s
        );
    }
    println!("written: {}", dir.join("bench.json").display());
    Ok(())
}

/// `bench --scaling` and/or `--peer`: writes scaling.json / peer.json and
/// their figures, and prints the tables for BENCHMARKS.md.
fn studies(args: &BenchArgs, dir: &std::path::Path, interrupted: &Arc<AtomicBool>) -> Result<(), Failure> {
    use crate::scaling;
    let write = |name: &str, json: Vec<u8>| -> Result<(), Failure> {
        std::fs::write(dir.join(name), json).map_err(|e| failed(e.to_string()))
    };
    let scaling_rows = if args.scaling {
        let rows = scaling::scaling(dir, &[WaitMode::Block, WaitMode::Spin, WaitMode::Hybrid], interrupted)?;
        write("scaling.json", auvsim_launch::stamp::json_rows(&rows))?;
        rows
    } else {
        Vec::new()
    };
    let peer_rows = if args.peer {
        let rows = scaling::peer(dir, &args.helics_cores)?;
        write("peer.json", auvsim_launch::stamp::json_rows(&rows))?;
        rows
    } else {
        Vec::new()
    };
    println!("machine: {}", machine_description());
    print!("{}", scaling::markdown(&scaling_rows, &peer_rows));
    println!("written: {}", dir.display());
    Ok(())
}

fn machine_description() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    format!("{cpu}, {cores} cores")
}
