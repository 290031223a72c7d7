//! What a run takes on the command line: the scenario and its overrides
//! (`RunArgs`), and how to execute a campaign (`ExecArgs`: the transport
//! and its knobs), shared by `run`, `experiment` and `explore`.

use auvsim_core::ids::Role;
use auvsim_ipc::wait::WaitMode;
use clap::ValueEnum;
use std::path::PathBuf;

/// Which transport carries the federates' messages (`--transport`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Transport {
    /// One OS process per federate over iceoryx2 shared memory.
    Iceoryx2,
    /// All federates in this process (same results, faster).
    Inproc,
}

impl Transport {
    /// The name `--transport` takes (and `summary.json` records).
    pub fn name(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Inproc => "inproc",
        }
    }
}

/// The arguments of `auvsim run`.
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
    /// Out folder (default: a fresh folder under runs/). Must not hold a run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// How to execute the campaign.
    #[command(flatten)]
    pub exec: ExecArgs,
    /// Do not write trace.jsonl, tracks.csv, the mission map and replay.html.
    #[arg(long)]
    pub no_trace: bool,
    /// Print only the out folder.
    #[arg(long)]
    pub quiet: bool,
}

/// How to execute a campaign: the transport and its knobs.
#[derive(clap::Args, Debug, Clone)]
pub struct ExecArgs {
    /// One OS process per federate (iceoryx2) or all in this process.
    #[arg(long, value_enum, default_value = "iceoryx2")]
    pub transport: Transport,
    /// How processes wait for messages (iceoryx2 only).
    #[arg(long, value_enum, default_value = "block")]
    pub wait: WaitMode,
    /// Episodes kept in flight at once by the co-sim (iceoryx2 only); results do not depend on it.
    #[arg(long, default_value_t = auvsim_ipc::clock_host::DEFAULT_IN_FLIGHT)]
    pub in_flight: usize,
    /// Threads of the in-process transport (default: all cores); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Wall-clock budget of one clock round before a process counts as hung
    /// (default: 2000 ms, plus 80 ms per AUV beyond 16: a round may wake
    /// every vehicle's process, and a machine has few cores).
    #[arg(long)]
    pub round_timeout_ms: Option<u64>,
    /// iceoryx2 prefix of the run (default: unique per run).
    #[arg(long, hide = true)]
    pub prefix: Option<String>,
    /// The co-sim's clock keeps one round in flight, not two (for measuring
    /// its pipeline, BENCHMARKS.md §9; results are the same either way).
    #[arg(long, hide = true)]
    pub no_pipeline: bool,
    /// Grant one instant at a time, never a chain (docs/PROTOCOL.md §3; for
    /// measuring what chains save and for showing that results are the same
    /// bytes either way), on both transports.
    #[arg(long, hide = true)]
    pub no_chains: bool,
    /// Keep simulated time at most F × wall time, for demos and hardware in the
    /// loop (iceoryx2 only; one episode in flight); lag is reported in timing.json.
    #[arg(long)]
    pub rt_factor: Option<f64>,
    /// `ROLE=COMMAND`: an outside program plays ROLE (`ocean`, `planner`,
    /// `wifi`, `satellite`, `auv:N`) instead of the built-in federate; it is
    /// started with the co-sim's federate arguments appended (docs/PROTOCOL.md).
    /// Repeatable; overrides the scenario's `[federates]` (iceoryx2 only).
    #[arg(long = "federate", value_name = "ROLE=COMMAND")]
    pub federates: Vec<String>,
    /// Record everything ROLE's process receives and sends
    /// (`parts/ROLE.record.jsonl`), to run it again alone with `auvsim replay`
    /// (iceoryx2 only; built-in federates). Repeatable.
    #[arg(long, value_name = "ROLE")]
    pub record: Vec<Role>,
    /// Let the scenario's (or experiment's) `[federates]` table start the
    /// commands it names; without it a file that names one is refused.
    #[arg(long)]
    pub allow_federates: bool,
    /// Serve the replay page on http://127.0.0.1:PORT while the run goes and
    /// stream the run into it from the live tap (iceoryx2 only; the run must
    /// trace; the server ends with the run). Useful with --rt-factor.
    #[arg(long)]
    pub live: bool,
    /// The port of --live (0: any free port; the URL is printed and kept in
    /// <out>/live-url while the run goes).
    #[arg(long, default_value_t = 8717, requires = "live")]
    pub live_port: u16,
}

impl ExecArgs {
    /// The `--prefix` a co-sim run was given (in process none is used).
    pub fn cosim_prefix(&self) -> Option<&str> {
        self.prefix.as_deref().filter(|_| self.transport == Transport::Iceoryx2)
    }

    /// The round budget for a team of `n_auvs`: `--round-timeout-ms`, or
    /// 2000 ms plus 80 ms per AUV beyond 16. A round of a team of 250 that
    /// wakes every vehicle took 1.6 s on the idle 2-core machine
    /// (BENCHMARKS.md), and one CI run on a loaded machine saw the clock
    /// starved for 6.7 s: the budget is a hang detector, so it keeps a
    /// margin of about 13x the idle round (20.7 s at 250).
    pub fn round_timeout_for(&self, n_auvs: usize) -> u64 {
        self.round_timeout_ms.unwrap_or(2000 + 80 * n_auvs.saturating_sub(16) as u64)
    }
}
