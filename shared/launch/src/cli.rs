//! The launcher's command line: every subcommand and its arguments (the
//! top layer: it names every command's module). What a run takes is in
//! `args`, which the commands share.

use crate::args::RunArgs;
use crate::{experiment, explore, replay, show, slurm, watch};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// The `auvsim` command line.
#[derive(Parser, Debug)]
#[command(
    name = "auvsim",
    version,
    about = "Co-simulation of AUV teams that repair their own team plan (Cooksey & Veloso)"
)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// Every command of the launcher.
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
