//! The launcher's commands (`auvsim run | check | experiment | merge |
//! slurm | explore | recover | watch | show | replay | completions | man`), kept in
//! the library so the binary is a one-liner and tests can call them; the
//! benchmarks are `auvsim-bench`. Each command's arguments and work live in
//! its module (`experiment`, `slurm`, `explore`, `watch`, `show`, `replay`); `run`,
//! `check` and `recover` are here, with the error type and exit statuses.

pub mod experiment;
pub mod explore;
pub mod failure;
pub mod files;
pub mod limits;
pub mod live;
pub mod mission;
pub mod output;
pub mod replay;
pub mod show;
pub mod signals;
pub mod slurm;
pub mod stamp;
pub mod supervisor;
pub mod watch;

pub use failure::{bad_input, failed, Failure, EXIT_BAD_INPUT, EXIT_FAILED};

use auvsim_core::campaign::Campaign;
use auvsim_core::ids::Role;
use auvsim_core::scenario::Scenario;
use auvsim_inproc as inproc;
use auvsim_ipc::parts;
use auvsim_ipc::wait::WaitMode;
use clap::{Parser, Subcommand, ValueEnum};
use files::write_atomic;
use indicatif::{ProgressBar, ProgressStyle};
use output::{human_summary, prepare_out_dir, write_run, RunMeta};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use supervisor::{fresh_prefix, own_bin_dir, CoSim, CoSimOptions, Progress};

/// The scenario `./run.sh` runs when given none.
pub const DEFAULT_SCENARIO: &str = include_str!("../../../configs/default.toml");

/// The built-in default scenario (its plan file is found in the source tree's configs/).
pub fn default_scenario() -> Result<Scenario, String> {
    let configs = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"));
    Scenario::from_toml(DEFAULT_SCENARIO, configs).map_err(|e| format!("built-in default scenario: {}", e.0))
}

/// Limits on what a launch may ask for: beyond them a machine runs out of
/// memory or threads long before a result (refused with exit 2).
pub const MAX_THREADS: usize = 256;
/// Episodes per launch; their records are held until the outputs are written.
pub const MAX_EPISODES: u64 = 10_000_000;
/// Traced episodes per launch (`trace.jsonl`, `tracks.csv`: every event is held until written).
pub const MAX_TRACED_EPISODES: u64 = 200_000;
/// Round budget bounds, ms.
pub const ROUND_TIMEOUT_MS: std::ops::RangeInclusive<u64> = 10..=3_600_000;
/// `--rt-factor` bounds: below, a simulated second takes over 11 wall days.
pub const RT_FACTOR: std::ops::RangeInclusive<f64> = 1e-6..=1e12;
/// The longest `--prefix`: it starts every shared-memory file name of the run.
pub const MAX_PREFIX: usize = 64;
/// The longest run of non-blank characters an `error:` line shows whole.
pub const MAX_SHOWN_WORD: usize = 200;
/// The flag that lets a file's `[federates]` commands run.
pub const ALLOW_FEDERATES: &str = "--allow-federates";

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
    /// Check a scenario and print it fully resolved, as TOML that `check` and `run` accept again.
    Check {
        /// Scenario TOML file.
        scenario: PathBuf,
    },
    /// Print a shell completion script (e.g. `auvsim completions bash > ~/.local/share/bash-completion/completions/auvsim`).
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
    /// Print the man page, roff (e.g. `auvsim man > ~/.local/share/man/man1/auvsim.1`).
    Man,
    /// Run a paper experiment (configs/experiments/*.toml) or `all` of them.
    Experiment(experiment::ExperimentArgs),
    /// Merge shard folders of an experiment into the unsharded result.
    Merge(experiment::MergeArgs),
    /// Run an experiment on a Slurm cluster: a job array of shards and a merge job (docs/DISTRIBUTED.md).
    Slurm(slurm::SlurmArgs),
    /// Search random fault schedules for broken invariants; shrink and write each failure as a scenario.
    Explore(explore::ExploreArgs),
    /// Rebuild the results of a co-sim run whose launcher was killed, from its part files.
    Recover {
        /// The run's out folder (holds campaign.json, scenario.toml and parts/).
        dir: PathBuf,
    },
    /// Print a running co-sim's live tap, one line per event, until it ends.
    Watch(watch::WatchArgs),
    /// Draw the mission map of a traced episode (PNG and SVG) from a run's tracks.csv.
    Show(show::ShowArgs),
    /// Run one federate again alone from a run made with --record ROLE; fails at the first message that differs.
    Replay(replay::ReplayArgs),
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
    /// Out folder (default: a fresh folder under runs/). Must not hold a run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub exec: ExecArgs,
    /// Do not write trace.jsonl, tracks.csv, the mission map and replay.html.
    #[arg(long)]
    pub no_trace: bool,
    /// Print only the out folder.
    #[arg(long)]
    pub quiet: bool,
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
        s.set_episodes(n).map_err(|e| bad_input(format!("--episodes {n}: {}", e.0)))?;
    }
    if let Some(seed) = args.seed {
        s.seed = seed;
    }
    if args.no_trace {
        s.trace = false;
    }
    Ok(s)
}

/// How to execute a campaign: the transport and its knobs.
#[derive(clap::Args, Debug, Clone)]
pub struct ExecArgs {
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

/// The outside programs of a run: the scenario's `[federates]` (the same in
/// every cell), then `--federate` flags over them. A command that comes only
/// from a file is refused unless `--allow-federates` asks for it: a file
/// runs no code unasked.
pub fn external_federates(campaign: &Campaign, exec: &ExecArgs) -> Result<BTreeMap<String, String>, Failure> {
    let mut map = campaign.cells.first().map(|c| c.scenario.federates.clone()).unwrap_or_default();
    if campaign.cells.iter().any(|c| c.scenario.federates != map) {
        return Err(bad_input("[federates]: every cell of a campaign must name the same outside programs"));
    }
    let from_file = map.clone();
    let mut explicit = std::collections::BTreeSet::new();
    for flag in &exec.federates {
        let Some((role, command)) = flag.split_once('=') else {
            return Err(bad_input(format!(
                "--federate `{flag}`: expected ROLE=COMMAND (e.g. ocean=\"python3 ocean.py\")"
            )));
        };
        let one = BTreeMap::from([(role.trim().to_string(), command.to_string())]);
        let checked = auvsim_core::scenario::resolve_federates(one, campaign.max_auvs())
            .map_err(|e| bad_input(format!("--federate: {}", e.0)))?;
        explicit.extend(checked.keys().cloned());
        map.extend(checked);
    }
    if !exec.allow_federates {
        // What the command line names is asked for; the rest came from a file.
        if let Some((role, command)) = from_file.iter().find(|(role, _)| !explicit.contains(*role)) {
            return Err(bad_input(format!(
                "federates.{role}: the file would run `{}`; a command from a file runs only with {ALLOW_FEDERATES} (or give it as --federate {role}=COMMAND)",
                auvsim_core::shown::token(command)
            )));
        }
    }
    if !map.is_empty() && exec.transport != Transport::Iceoryx2 {
        let names: Vec<&str> = map.keys().map(String::as_str).collect();
        return Err(bad_input(format!(
            "outside federates ({}) join through iceoryx2; they need --transport iceoryx2",
            names.join(", ")
        )));
    }
    for role in &exec.record {
        if exec.transport != Transport::Iceoryx2 {
            return Err(bad_input("--record: a record is of one process of the co-sim; it needs --transport iceoryx2"));
        }
        if role.id().index() >= 4 + campaign.max_auvs() {
            return Err(bad_input(format!("--record {role}: the team has only {} AUVs", campaign.max_auvs())));
        }
        // An outside program records too when it honours AUVSIM_RECORD
        // (the Python SDK does); the run checks it wrote the record.
    }
    Ok(map)
}

/// A `--record` role whose process wrote no record: an outside program
/// that does not honour `AUVSIM_RECORD` (docs/PROTOCOL.md §13).
fn unwritten_record(dir: &Path, record: &[Role], external: &BTreeMap<String, String>) -> Option<Failure> {
    let role = record.iter().find(|r| !auvsim_ipc::record::path(dir, **r).exists())?;
    let who =
        external.get(&role.to_string()).map_or("its process".to_string(), |c| format!("the outside program `{c}`"));
    Some(failed(format!(
        "--record {role}: {who} wrote no {} (a federate records when AUVSIM_RECORD is set, docs/PROTOCOL.md §13)",
        auvsim_ipc::record::path(dir, *role).display()
    )))
}

/// Starts `--live`'s reader and server before the co-sim; says where to look.
fn start_live(
    campaign: &Campaign,
    dir: &Path,
    prefix: &str,
    n_auvs: usize,
    port: u16,
) -> Result<(live::LiveView, files::RemovedOnDrop), Failure> {
    let title = match campaign.cells.as_slice() {
        [one] => one.scenario.name.clone(),
        cells => format!("{} cells", cells.len()),
    };
    let note = format!(
        "Live from {}: this page is served by the launcher and ends with the run; replay.html has the whole run when it is done.",
        dir.display()
    );
    let view = live::LiveView::start(prefix, n_auvs, port, mission::live_page(campaign, &title, &note))?;
    let url_file = files::RemovedOnDrop::write(&dir.join("live-url"), &format!("{}\n", view.url()))
        .map_err(|e| failed(format!("cannot write {}: {e}", dir.display())))?;
    eprintln!("live view: {} (open it in a browser; it ends with the run)", view.url());
    Ok((view, url_file))
}

/// What executing a campaign produced.
pub struct Executed {
    pub output: auvsim_core::run_output::RunOutput,
    pub meta: RunMeta,
    pub failure: Option<Failure>,
}

/// Runs a campaign on the chosen transport, with a progress bar over episodes.
/// The campaign is written to `dir/campaign.json` first (the processes read it).
pub fn execute(
    campaign: &Arc<Campaign>,
    dir: &Path,
    exec: &ExecArgs,
    quiet: bool,
    interrupted: &Arc<AtomicBool>,
) -> Result<Executed, Failure> {
    check_exec(exec)?;
    check_size(campaign)?;
    check_live(campaign, exec)?;
    if exec.transport == Transport::Iceoryx2 {
        limits::ensure_open_files(campaign.max_auvs()).map_err(bad_input)?;
    }
    let external = external_federates(campaign, exec)?;
    write_atomic(&dir.join(auvsim_core::campaign::FILE), &campaign.to_json())
        .map_err(|e| failed(format!("cannot write {}: {e}", dir.display())))?;
    let prefix = exec.prefix.clone().unwrap_or_else(fresh_prefix);
    let bar = progress_bar(campaign.episodes(), quiet);
    let total_cells = campaign.cells.len();
    let cells_done = std::sync::atomic::AtomicUsize::new(0);
    let cell_finished = |bar: &ProgressBar| {
        let n = cells_done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
        if total_cells > 1 {
            bar.set_message(format!("cells {n}/{total_cells}"));
        }
    };
    if total_cells > 1 {
        bar.set_message(format!("cells 0/{total_cells}"));
    }
    let started = std::time::Instant::now();
    let threads = exec.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    // In process, a cell is done when its last episode is.
    let left: Vec<std::sync::atomic::AtomicU32> =
        campaign.cells.iter().map(|c| std::sync::atomic::AtomicU32::new(c.runs())).collect();
    let on_record = |r: &auvsim_core::results::EpisodeRecord| {
        bar.inc(1);
        if left[r.cell as usize].fetch_sub(1, std::sync::atomic::Ordering::SeqCst) == 1 {
            cell_finished(&bar);
        }
    };
    let (output, processes, failure) = match exec.transport {
        Transport::Inproc => {
            let (mut out, error) = inproc::run_campaign(
                campaign,
                threads,
                inproc::Chains::for_run(campaign, exec.in_flight, exec.no_chains, exec.rt_factor.is_some()),
                interrupted,
                &on_record,
            );
            out.measured.processes.push(auvsim_core::timing::ProcessTiming {
                name: format!("auvsim (in process, {threads} threads)"),
                busy_s: started.elapsed().as_secs_f64(),
                wait_s: 0.0,
                cpu_s: auvsim_ipc::wall::cpu_seconds(),
            });
            let failure = match (error, signals::Stop::received(interrupted)) {
                (Some(e), _) => Some(failed(e.to_string())),
                (None, Some(stop)) => Some(Failure::stopped(stop)),
                (None, None) => None,
            };
            (out, Vec::new(), failure)
        }
        Transport::Iceoryx2 => {
            // Where `auvsim watch DIR` finds the run, for as long as it runs.
            let prefix_file = watch::PrefixFile::write(dir, &prefix)
                .map_err(|e| failed(format!("cannot write {}: {e}", dir.display())))?;
            if !quiet {
                eprintln!(
                    "co-sim in {}, iceoryx2 prefix {prefix} (watch it: auvsim watch {})",
                    dir.display(),
                    dir.display()
                );
            }
            let n_auvs = campaign.max_auvs();
            let opts = CoSimOptions {
                prefix,
                wait: exec.wait,
                round_timeout_ms: exec.round_timeout_for(n_auvs),
                in_flight: exec.in_flight,
                bin_dir: own_bin_dir(),
                rt_factor: exec.rt_factor,
                external: external.clone(),
                no_pipeline: exec.no_pipeline,
                no_chains: exec.no_chains,
                record: exec.record.clone(),
            };
            let live = match exec.live {
                true => match start_live(campaign, dir, &opts.prefix, n_auvs, exec.live_port) {
                    Ok(live) => Some(live),
                    Err(f) => {
                        // The tap's node made the run's first shared memory;
                        // no process started, so nothing else removes it.
                        auvsim_ipc::cleanup::remove_prefix_files(&opts.prefix);
                        return Err(f);
                    }
                },
                false => None,
            };
            let result = CoSim::run(dir, n_auvs, &opts, interrupted, |p| match p {
                Progress::Episodes(n) => bar.inc(n as u64),
                Progress::Cell(_) => cell_finished(&bar),
            });
            if let Some((view, url_file)) = live {
                view.finish();
                drop(url_file);
                // The viewer's own iceoryx2 node outlived the co-sim's teardown.
                auvsim_ipc::cleanup::remove_prefix_files(&opts.prefix);
            }
            // The run's shared memory is gone: so is the way to watch it.
            drop(prefix_file);
            let mut processes = vec!["clock".to_string()];
            processes.extend(auvsim_core::ids::Role::all(n_auvs).iter().map(|r| match external.get(&r.to_string()) {
                Some(command) => format!("{r} (outside: {command})"),
                None => r.to_string(),
            }));
            let failure = result.err().map(|f| Failure {
                code: f.stopped_by.map_or(EXIT_FAILED, signals::Stop::exit_code),
                message: f.message,
            });
            let failure = failure.or_else(|| unwritten_record(dir, &exec.record, &external));
            let out = parts::collect(dir, campaign).map_err(|e| failed(format!("cannot read the run's parts: {e}")))?;
            // Wall time only (docs/TIMING.md): the processes' spans, for Perfetto.
            let stamp = serde_json::to_value(stamp::stamp()).expect("plain data");
            match auvsim_ipc::timeline::merge(&parts::parts_dir(dir), stamp) {
                Ok(Some(json)) => files::write_atomic(&dir.join("timeline.json"), &json)
                    .map_err(|e| failed(format!("cannot write timeline.json: {e}")))?,
                Ok(None) => {}
                Err(e) => eprintln!("warning: no timeline.json: {e}"),
            }
            (out, processes, failure)
        }
    };
    bar.finish_and_clear();
    let mut output = output;
    output.record_losses(campaign);
    let meta = RunMeta {
        transport: exec.transport.name().into(),
        wait_mode: (exec.transport == Transport::Iceoryx2).then(|| exec.wait.name().to_string()),
        // What the clock really ran with (a fault plan with a kill forces 1).
        in_flight: (exec.transport == Transport::Iceoryx2)
            .then(|| parts::read_clock_report(dir).map_or(exec.in_flight, |c| c.in_flight)),
        threads: (exec.transport == Transport::Inproc).then_some(threads),
        processes,
        wall_time_s: started.elapsed().as_secs_f64(),
        complete: failure.is_none(),
        reason: failure.as_ref().map(|f| f.message.clone()),
    };
    Ok(Executed { output, meta, failure })
}

/// Refuses `--live` for a campaign that makes no trace to show.
pub fn check_live(campaign: &Campaign, exec: &ExecArgs) -> Result<(), Failure> {
    if exec.live && !campaign.tracing() {
        return Err(bad_input(
            "--live: the page shows the trace, and this run makes none (`--no-trace`, `[run] trace = false`, or an experiment without --tracks)",
        ));
    }
    Ok(())
}

/// Everything about how a campaign would run that can be refused, checked
/// before any folder or file is created: the flags, the size, `--live`, the
/// outside programs (returned).
pub fn check_campaign(campaign: &Campaign, exec: &ExecArgs) -> Result<BTreeMap<String, String>, Failure> {
    check_exec(exec)?;
    check_size(campaign)?;
    check_live(campaign, exec)?;
    if exec.transport == Transport::Iceoryx2 {
        limits::ensure_open_files(campaign.max_auvs()).map_err(bad_input)?;
    }
    external_federates(campaign, exec)
}

/// Refuses a `--prefix` that iceoryx2 cannot use as the start of a file
/// name in /dev/shm (or that would leave it: `/`, `..`).
pub fn check_prefix(prefix: &str) -> Result<(), Failure> {
    let ok = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
    if prefix.is_empty() || prefix.chars().count() > MAX_PREFIX || !prefix.chars().all(ok) {
        return Err(bad_input(format!(
            "--prefix `{}`: 1 to {MAX_PREFIX} characters of letters, digits, `_` and `-`",
            auvsim_core::shown::token(prefix)
        )));
    }
    Ok(())
}

/// Refuses execution flags that cannot work, before anything is written.
pub fn check_exec(exec: &ExecArgs) -> Result<(), Failure> {
    if let Some(p) = &exec.prefix {
        check_prefix(p)?;
    }
    if let Some(t) = exec.threads {
        if !(1..=MAX_THREADS).contains(&t) {
            return Err(bad_input(format!("--threads: 1 to {MAX_THREADS}, got {t}")));
        }
    }
    if !(1..=u16::MAX as usize).contains(&exec.in_flight) {
        return Err(bad_input(format!("--in-flight: 1 to {}, got {}", u16::MAX, exec.in_flight)));
    }
    if let Some(ms) = exec.round_timeout_ms.filter(|ms| !ROUND_TIMEOUT_MS.contains(ms)) {
        return Err(bad_input(format!(
            "--round-timeout-ms: {} to {} ms, got {ms}",
            ROUND_TIMEOUT_MS.start(),
            ROUND_TIMEOUT_MS.end(),
        )));
    }
    if let Some(f) = exec.rt_factor {
        if !(f.is_finite() && RT_FACTOR.contains(&f)) {
            return Err(bad_input(format!(
                "--rt-factor: a number from {:e} to {:e}, got {f}",
                RT_FACTOR.start(),
                RT_FACTOR.end()
            )));
        }
        if exec.transport != Transport::Iceoryx2 {
            return Err(bad_input("--rt-factor: paces the co-sim's clock; it needs --transport iceoryx2"));
        }
    }
    if exec.live && exec.transport != Transport::Iceoryx2 {
        return Err(bad_input("--live: reads the co-sim's live tap; it needs --transport iceoryx2"));
    }
    Ok(())
}

/// Refuses a campaign too large to hold its results in memory.
pub fn check_size(campaign: &Campaign) -> Result<(), Failure> {
    let episodes = campaign.episodes();
    let traced = campaign.traced_episodes();
    let (n, limit, what) = if traced > MAX_TRACED_EPISODES {
        (traced, MAX_TRACED_EPISODES, "with the trace on (`--no-trace` or `[run] trace = false` allows more)")
    } else {
        (episodes, MAX_EPISODES, "per launch")
    };
    if n > limit {
        return Err(bad_input(format!(
            "episodes: {n} asked for, at most {limit} {what}; split the campaign into several launches (seeds or --shard)"
        )));
    }
    Ok(())
}

/// `auvsim run`: returns the out folder.
pub fn run(args: &RunArgs, interrupted: &Arc<AtomicBool>) -> Result<PathBuf, Failure> {
    check_exec(&args.exec)?;
    let mut scenario = load_scenario(args)?;
    // Everything refusable is refused before the out folder exists.
    let external = check_campaign(&Campaign::single(Arc::new(scenario.clone())), &args.exec)?;
    // The folder's scenario.toml carries the outside programs of the command line too.
    scenario.federates = external;
    // Both held until the run ends.
    let _prefix_lock = output::lock_prefix(&args.exec)?;
    let (dir, _out_lock) = prepare_out_dir(args.out.as_deref(), &scenario.name).map_err(bad_input)?;
    write_atomic(&dir.join("scenario.toml"), scenario.to_toml().as_bytes())
        .map_err(|e| failed(format!("cannot write {}: {e}", dir.display())))?;
    let scenario = Arc::new(scenario);
    let campaign = Arc::new(Campaign::single(scenario.clone()));
    let done = execute(&campaign, &dir, &args.exec, args.quiet, interrupted)?;
    // From here a stopping signal stops the writing promptly (issue 21):
    // the files written are whole, the others are left out.
    signals::arm_outputs();
    let summary =
        write_run(&dir, &scenario, done.output, done.meta).map_err(|e| match signals::Stop::of_error(&e) {
            Some(stop) => Failure {
                code: stop.exit_code(),
                message: format!(
                    "{} while writing the results to {}: the files written are whole, the others left out",
                    stop.describe(),
                    dir.display()
                ),
            },
            None => failed(format!("cannot write results to {}: {e}", dir.display())),
        })?;
    if args.quiet {
        println!("{}", dir.display());
    } else {
        print!("{}", auvsim_core::shown::escaped(&human_summary(&summary, &dir)));
    }
    match done.failure {
        Some(mut f) => {
            f.message = format!("{}; partial results kept in {}", f.message, dir.display());
            Err(f)
        }
        None => Ok(dir),
    }
}

fn progress_bar(episodes: u64, quiet: bool) -> ProgressBar {
    if quiet || episodes < 2 {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(episodes);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} episodes {pos}/{len} [{bar:30}] {per_sec}{honest_eta}")
            .map(|s| s.with_key("honest_eta", honest_eta))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// The progress bar's ETA, from the bar's own counts and clock.
fn honest_eta(state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write) {
    if let Some(eta) = eta_text(state.pos(), state.len(), state.elapsed()) {
        let _ = w.write_str(&eta);
    }
}

/// The ETA text for `done` of `total` episodes after `elapsed`, or `None`
/// until it rests on measurements: at least 2 episodes done and 2 s elapsed
/// (before that any estimate is a guess, e.g. `eta 8m` for a run that takes
/// 1 s). The estimate is the mean time per episode so far times the episodes
/// left. Time comes in as an argument, so it is tested without a clock.
fn eta_text(done: u64, total: Option<u64>, elapsed: std::time::Duration) -> Option<String> {
    const MIN_DONE: u64 = 2;
    const MIN_ELAPSED: std::time::Duration = std::time::Duration::from_secs(2);
    if done < MIN_DONE || elapsed < MIN_ELAPSED {
        return None;
    }
    let left = total?.saturating_sub(done);
    // try_: a campaign too long for a Duration shows no ETA rather than panicking.
    let eta = std::time::Duration::try_from_secs_f64(elapsed.as_secs_f64() * left as f64 / done as f64).ok()?;
    Some(format!(" eta {:#}", indicatif::HumanDuration(eta)))
}

/// `auvsim check`.
pub fn check(path: &Path) -> Result<(), Failure> {
    let s = Scenario::load(path).map_err(|e| bad_input(e.0))?;
    let (with, without) = s.plan.encoded_bytes();
    let line = format!(
        "{}: ok — {} AUVs, {} rendezvous, {} episode(s), seed {}, policies {}; plan {} bytes with rationales, {} without",
        path.display(),
        s.n_auvs(),
        s.plan.rendezvous.len(),
        s.episodes(),
        s.seed,
        s.policies.iter().map(|p| p.kind.name()).collect::<Vec<_>>().join(", "),
        with,
        without
    );
    // What it is, then every command it would run (none runs without the
    // flag), as TOML comments, then the scenario fully resolved: the output
    // is a scenario `check` and `run` accept again, resolving the same.
    println!("# {}", auvsim_core::shown::escaped(&line));
    for (role, command) in &s.federates {
        println!(
            "#   federates.{role}: would run the command `{}` (only with {ALLOW_FEDERATES})",
            auvsim_core::shown::escaped(command)
        );
    }
    print!("{}", auvsim_core::shown::escaped(&s.to_toml()));
    Ok(())
}

/// The source tree's root: the working directory if it holds `bench/` and
/// `configs/`, else the tree this binary was built from.
pub fn source_root() -> std::path::PathBuf {
    let here = std::path::PathBuf::from(".");
    if here.join("bench").is_dir() && here.join("configs").is_dir() {
        here
    } else {
        std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
    }
}

/// Runs the launcher's command line; returns the exit status.
pub fn main_with(cli: Cli) -> i32 {
    let interrupted = Arc::new(AtomicBool::new(false));
    if let Err(e) = signals::install(&interrupted) {
        eprintln!("error: cannot install the signal handlers: {e}");
        return EXIT_FAILED;
    }
    let result = match &cli.command {
        Command::Run(args) => run(args, &interrupted).map(|_| ()),
        Command::Check { scenario } => check(scenario),
        Command::Completions { shell } => {
            clap_complete::generate(
                *shell,
                &mut <Cli as clap::CommandFactory>::command(),
                "auvsim",
                &mut std::io::stdout(),
            );
            Ok(())
        }
        Command::Man => clap_mangen::Man::new(<Cli as clap::CommandFactory>::command())
            .render(&mut std::io::stdout())
            .map_err(|e| failed(format!("man: cannot write the page: {e}"))),
        Command::Experiment(args) => experiment::run(args, &interrupted),
        Command::Merge(args) => experiment::merge(args),
        Command::Slurm(args) => slurm::run(args, &interrupted),
        Command::Explore(args) => explore::run(args, &interrupted),
        Command::Recover { dir } => {
            output::recover(dir).map(|s| print!("{}", auvsim_core::shown::escaped(&human_summary(&s, dir))))
        }
        Command::Watch(args) => watch::watch(args, &interrupted),
        Command::Replay(args) => replay::replay(args).map(|s| print!("{s}")),
        Command::Show(args) => show::show(args).map(|(png, svg)| println!("{}\n{}", png.display(), svg.display())),
    };
    match result {
        Ok(()) => 0,
        Err(f) => {
            eprintln!("error: {}", auvsim_core::shown::message(&f.message, MAX_SHOWN_WORD));
            f.code
        }
    }
}

#[cfg(test)]
mod tests {
    use super::eta_text;
    use std::time::Duration;

    #[test]
    fn the_eta_is_hidden_until_two_episodes_and_two_seconds_are_measured() {
        let s = Duration::from_secs;
        // Too few episodes, however long it ran; too short, however many finished.
        for (done, elapsed) in [(0, s(0)), (0, s(100)), (1, s(3600)), (2, Duration::from_millis(1999)), (500, s(1))] {
            assert_eq!(eta_text(done, Some(1000), elapsed), None, "{done} episodes after {elapsed:?}");
        }
        // A bar without a length has nothing to estimate.
        assert_eq!(eta_text(10, None, s(10)), None);
    }

    #[test]
    fn the_eta_is_the_mean_time_per_episode_times_the_episodes_left() {
        let s = Duration::from_secs;
        assert_eq!(eta_text(2, Some(10), s(2)).as_deref(), Some(" eta 8s"));
        assert_eq!(eta_text(10, Some(100), s(20)).as_deref(), Some(" eta 3m"));
        assert_eq!(eta_text(1000, Some(3000), s(1800)).as_deref(), Some(" eta 60m"));
        // Done (or past the length): nothing left.
        assert_eq!(eta_text(20, Some(20), s(5)).as_deref(), Some(" eta 0s"));
        assert_eq!(eta_text(25, Some(20), s(5)).as_deref(), Some(" eta 0s"));
        // Far too long for a Duration: no ETA rather than a panic.
        assert_eq!(eta_text(2, Some(u64::MAX), s(u64::MAX / 4)), None);
    }
}
