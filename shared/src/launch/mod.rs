//! The launcher's commands (`auvsim run | check | bench`), kept in the library
//! so the binary is a one-liner and tests can call them.

pub mod bench;
pub mod output;
pub mod supervisor;

use crate::inproc;
use crate::ipc::cleanup::files_with_prefix;
use crate::ipc::parts;
use crate::ipc::wait::WaitMode;
use crate::scenario::Scenario;
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use output::{human_summary, prepare_out_dir, write_atomic, write_run, RunMeta};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use supervisor::{fresh_prefix, own_bin_dir, CoSim, CoSimOptions};

/// The scenario `./run.sh` runs when given none.
pub const DEFAULT_SCENARIO: &str = include_str!("../../../configs/default.toml");

/// The built-in default scenario (its plan file is found in the source tree's configs/).
pub fn default_scenario() -> Result<Scenario, String> {
    let configs = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs"));
    Scenario::from_toml(DEFAULT_SCENARIO, configs)
        .map_err(|e| format!("built-in default scenario: {}", e.0))
}

/// Exit statuses.
pub const EXIT_FAILED: i32 = 1;
pub const EXIT_BAD_INPUT: i32 = 2;
pub const EXIT_INTERRUPTED: i32 = 130;

#[derive(Parser, Debug)]
#[command(
    name = "auvsim",
    version,
    about = "Co-simulation of AUV teams that repair their own team plan (Cooksey & Veloso)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a scenario (default: configs/default.toml) through the co-sim.
    Run(RunArgs),
    /// Check a scenario and print it resolved, without running it.
    Check {
        /// Scenario TOML file.
        scenario: PathBuf,
    },
    /// Measure round latency, the raw iceoryx2 baseline and episodes/s (see BENCHMARKS.md).
    Bench(bench::BenchArgs),
    /// (internal) one end of the raw iceoryx2 ping-pong baseline.
    #[command(hide = true)]
    Pingpong {
        #[arg(long)]
        prefix: String,
        #[arg(long, value_enum)]
        end: crate::ipc::pingpong::End,
        #[arg(long, value_enum, default_value = "block")]
        wait: WaitMode,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Transport {
    /// One OS process per federate over iceoryx2 shared memory.
    Iceoryx2,
    /// All federates in this process (same results, faster).
    Inproc,
}

impl Transport {
    pub fn name(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Inproc => "inproc",
        }
    }
}

#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Scenario TOML file (default: the built-in configs/default.toml).
    pub scenario: Option<PathBuf>,
    /// Number of episodes (overrides the scenario).
    #[arg(long)]
    pub episodes: Option<u32>,
    /// Run seed (overrides the scenario).
    #[arg(long)]
    pub seed: Option<u64>,
    #[arg(long, value_enum, default_value = "iceoryx2")]
    pub transport: Transport,
    /// Out folder (default: a fresh folder under runs/). Must not hold a run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// How processes wait for messages (iceoryx2 only).
    #[arg(long, value_enum, default_value = "block")]
    pub wait: WaitMode,
    /// Wall-clock budget of one clock round before a process counts as hung.
    #[arg(long, default_value_t = 2000)]
    pub round_timeout_ms: u64,
    /// Do not write trace.jsonl.
    #[arg(long)]
    pub no_trace: bool,
    /// iceoryx2 prefix of the run (default: unique per run).
    #[arg(long, hide = true)]
    pub prefix: Option<String>,
    /// Print only the out folder.
    #[arg(long)]
    pub quiet: bool,
}

/// A command's failure: its exit status and one clear message.
#[derive(Debug)]
pub struct Failure {
    pub code: i32,
    pub message: String,
}

fn bad_input(message: impl Into<String>) -> Failure {
    Failure {
        code: EXIT_BAD_INPUT,
        message: message.into(),
    }
}

/// Loads the scenario a run asks for, with its command-line overrides.
pub fn load_scenario(args: &RunArgs) -> Result<Scenario, Failure> {
    let mut s = match &args.scenario {
        Some(path) => Scenario::load(path).map_err(|e| bad_input(e.0))?,
        None => default_scenario().map_err(bad_input)?,
    };
    if let Some(n) = args.episodes {
        if n == 0 {
            return Err(bad_input("--episodes: must be at least 1"));
        }
        s.episodes = n;
    }
    if let Some(seed) = args.seed {
        s.seed = seed;
    }
    if args.no_trace {
        s.trace = false;
    }
    Ok(s)
}

/// `auvsim run`: returns the out folder.
pub fn run(args: &RunArgs, interrupted: &Arc<AtomicBool>) -> Result<PathBuf, Failure> {
    let scenario = load_scenario(args)?;
    let prefix = args.prefix.clone().unwrap_or_else(fresh_prefix);
    if args.transport == Transport::Iceoryx2 && !files_with_prefix(&prefix).is_empty() {
        return Err(bad_input(format!(
            "iceoryx2 prefix `{prefix}` is in use by another co-sim; choose another"
        )));
    }
    let dir = prepare_out_dir(args.out.as_deref(), &scenario).map_err(bad_input)?;
    write_atomic(&dir.join("scenario.toml"), scenario.to_toml().as_bytes()).map_err(|e| {
        Failure {
            code: EXIT_FAILED,
            message: format!("cannot write {}: {e}", dir.display()),
        }
    })?;
    let bar = progress_bar(scenario.episodes, args.quiet);
    let started = std::time::Instant::now();
    let scenario = Arc::new(scenario);
    let (output, processes, failure) = match args.transport {
        Transport::Inproc => match inproc::run(&scenario, 0..scenario.episodes, |_| bar.inc(1)) {
            Ok(out) => (out, Vec::new(), None),
            Err(e) => (
                inproc::RunOutput::default(),
                Vec::new(),
                Some(Failure {
                    code: EXIT_FAILED,
                    message: e.to_string(),
                }),
            ),
        },
        Transport::Iceoryx2 => {
            let opts = CoSimOptions {
                prefix,
                wait: args.wait,
                round_timeout_ms: args.round_timeout_ms,
                bin_dir: own_bin_dir(),
            };
            let result = CoSim::run(&dir, scenario.n_auvs(), &opts, interrupted, |n| {
                bar.set_position(n as u64)
            });
            let mut processes = vec!["clock".to_string()];
            processes.extend(
                crate::ids::Role::all(scenario.n_auvs())
                    .iter()
                    .map(|r| r.to_string()),
            );
            let failure = result.err().map(|f| Failure {
                code: if f.interrupted {
                    EXIT_INTERRUPTED
                } else {
                    EXIT_FAILED
                },
                message: f.message,
            });
            let out = parts::collect(&dir, &scenario).map_err(|e| Failure {
                code: EXIT_FAILED,
                message: format!("cannot read the run's parts: {e}"),
            })?;
            (out, processes, failure)
        }
    };
    bar.finish_and_clear();
    let meta = RunMeta {
        transport: args.transport.name().into(),
        wait_mode: (args.transport == Transport::Iceoryx2).then(|| args.wait.name().to_string()),
        processes,
        wall_time_s: started.elapsed().as_secs_f64(),
        complete: failure.is_none(),
        reason: failure.as_ref().map(|f| f.message.clone()),
    };
    let summary = write_run(&dir, &scenario, output, meta).map_err(|e| Failure {
        code: EXIT_FAILED,
        message: format!("cannot write results to {}: {e}", dir.display()),
    })?;
    if args.quiet {
        println!("{}", dir.display());
    } else {
        print!("{}", human_summary(&summary, &dir));
    }
    match failure {
        Some(mut f) => {
            f.message = format!("{}; partial results kept in {}", f.message, dir.display());
            Err(f)
        }
        None => Ok(dir),
    }
}

fn progress_bar(episodes: u32, quiet: bool) -> ProgressBar {
    if quiet || episodes < 2 {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(episodes as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} episodes {pos}/{len} [{bar:30}] {per_sec} eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// `auvsim check`.
pub fn check(path: &Path) -> Result<(), Failure> {
    let s = Scenario::load(path).map_err(|e| bad_input(e.0))?;
    let (with, without) = s.plan.encoded_bytes();
    println!(
        "{}: ok — {} AUVs, {} rendezvous, {} episode(s), seed {}, policies {}; plan {} bytes with rationales, {} without",
        path.display(),
        s.n_auvs(),
        s.plan.rendezvous.len(),
        s.episodes,
        s.seed,
        s.policies.iter().map(|p| p.kind.name()).collect::<Vec<_>>().join(", "),
        with,
        without
    );
    Ok(())
}

/// Runs the launcher's command line; returns the exit status.
pub fn main_with(cli: Cli) -> i32 {
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        let _ = ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::SeqCst));
    }
    let result = match &cli.command {
        Command::Run(args) => run(args, &interrupted).map(|_| ()),
        Command::Check { scenario } => check(scenario),
        Command::Bench(args) => bench::run(args, &interrupted),
        Command::Pingpong { prefix, end, wait } => {
            crate::ipc::pingpong::run(prefix, *end, *wait, 0)
                .map(|_| ())
                .map_err(|e| Failure {
                    code: EXIT_FAILED,
                    message: format!("{e:#}"),
                })
        }
    };
    match result {
        Ok(()) => 0,
        Err(f) => {
            eprintln!("error: {}", f.message);
            f.code
        }
    }
}
