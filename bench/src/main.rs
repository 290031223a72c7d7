//! `auvsim-bench` (`./run.sh bench`): the project's measurements, apart from
//! the user's CLI. See BENCHMARKS.md and docs/TIMING.md.

mod bench;
mod federation;
mod mission;
mod pingpong;
mod scaling;
mod timed;

use auvsim_ipc::wait::WaitMode;
use auvsim_launch::failed;
use clap::{Parser, Subcommand};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "auvsim-bench",
    version,
    about = "Measure the co-sim: round latency against raw iceoryx2, episodes/s, the reproduction, scaling, the HELICS peer"
)]
struct Cli {
    #[command(subcommand)]
    worker: Option<Worker>,
    #[command(flatten)]
    args: bench::BenchArgs,
}

/// Child processes the benchmarks start (this binary, again).
#[derive(Subcommand, Debug)]
enum Worker {
    /// (internal) one end of the raw iceoryx2 ping-pong baseline.
    #[command(hide = true)]
    Pingpong {
        #[arg(long)]
        prefix: String,
        #[arg(long, value_enum)]
        end: pingpong::End,
        #[arg(long, value_enum, default_value = "block")]
        wait: WaitMode,
    },
    /// (internal) one worker of the lock-step peer benchmark.
    #[command(hide = true)]
    LockstepWorker {
        #[arg(long)]
        prefix: String,
        #[arg(long)]
        index: usize,
        #[arg(long)]
        n: usize,
        #[arg(long, value_enum, default_value = "block")]
        wait: WaitMode,
    },
}

fn main() {
    auvsim_ipc::logging::init();
    let cli = Cli::parse();
    let interrupted = Arc::new(AtomicBool::new(false));
    if let Err(e) = auvsim_launch::signals::install(&interrupted) {
        eprintln!("error: cannot install the signal handlers: {e}");
        std::process::exit(auvsim_launch::EXIT_FAILED);
    }
    let worker = |r: anyhow::Result<()>| r.map_err(|e| failed(format!("{e:#}")));
    let result = match &cli.worker {
        None => bench::run(&cli.args, &interrupted),
        Some(Worker::Pingpong { prefix, end, wait }) => worker(pingpong::run(prefix, *end, *wait, 0).map(|_| ())),
        Some(Worker::LockstepWorker { prefix, index, n, wait }) => {
            worker(pingpong::lockstep_worker(prefix, *index, *n, *wait))
        }
    };
    if let Err(f) = result {
        eprintln!("error: {}", f.message);
        std::process::exit(f.code);
    }
}
