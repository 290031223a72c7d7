//! The launcher's commands (`auvsim run | check | experiment | merge |
//! slurm | explore | recover | watch | show | replay | completions | man`), kept in
//! the library so the binary is a one-liner and tests can call them; the
//! benchmarks are `auvsim-bench`. The modules are layers that depend only
//! downward (ARCHITECTURE.md draws them): `files` and `signals`, then
//! `failure` (the error type and exit statuses), `args` and `checks`, the
//! results (`output`, `mission`), `supervisor`, `engine` (`execute`), the
//! commands (`experiment`, `slurm`, `explore`, `watch`, `show`, `replay`;
//! `recover` is `output::recover`) and `cli` on top; `run` and `check` are here.

pub mod args;
pub mod checks;
pub mod cli;
pub mod engine;
pub mod experiment;
pub mod explore;
pub mod failure;
pub mod files;
pub mod limits;
pub mod live;
pub mod mission;
pub mod output;
pub mod progress;
pub mod replay;
pub mod show;
pub mod signals;
pub mod slurm;
pub mod stamp;
pub mod supervisor;
pub mod watch;

pub use args::*;
pub use checks::*;
pub use cli::*;
pub use engine::{execute, Executed};
pub use failure::{bad_input, failed, Failure, EXIT_BAD_INPUT, EXIT_FAILED};

use auvsim_core::campaign::Campaign;
use auvsim_core::scenario::Scenario;
use files::write_atomic;
use output::{human_summary, prepare_out_dir, write_run};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The scenario `./run.sh` runs when given none.
pub const DEFAULT_SCENARIO: &str = include_str!("../../../configs/default.toml");

/// The built-in default scenario (its plan file is found in the source tree's configs/).
pub fn default_scenario() -> Result<Scenario, String> {
    let configs = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"));
    Scenario::from_toml(DEFAULT_SCENARIO, configs).map_err(|e| format!("built-in default scenario: {}", e.0))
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

/// `auvsim run`: returns the out folder.
pub fn run(args: &RunArgs, interrupted: &Arc<AtomicBool>) -> Result<PathBuf, Failure> {
    check_exec(&args.exec)?;
    let mut scenario = load_scenario(args)?;
    // Everything refusable is refused before the out folder exists.
    let external = check_campaign(&Campaign::single(Arc::new(scenario.clone())), &args.exec)?;
    // The folder's scenario.toml carries the outside programs of the command line too.
    scenario.federates = external;
    // Both held until the run ends.
    let _prefix_lock = args.exec.cosim_prefix().map(files::lock_prefix).transpose()?;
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
