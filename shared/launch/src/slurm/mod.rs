//! `auvsim slurm submit | status | resubmit`: an experiment as a Slurm job
//! array, one task per shard (`auvsim experiment … --shard K/N`), and a
//! merge job that runs once every task succeeded (`afterok`). The folder
//! DIR holds the scripts, the jobs' logs, `slurm.json`, a folder per shard
//! and `merged/`; it must be on a filesystem every node sees. Only shards
//! whose folder is not complete run again, and the merge is the unsharded
//! result byte for byte (`merge` checks it got every cell once).

mod scheduler;
pub mod scripts;
pub mod state;
pub mod status;

use crate::args::Transport;
use crate::files::{lock_out_dir, write_atomic, FolderLock};
use crate::{bad_input, failed, Failure};
use clap::Parser;
use scripts::{MERGE_SCRIPT, SCRIPTS, SHARD_SCRIPT};
use state::{Round, Submission};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// The arguments of `auvsim slurm`.
#[derive(clap::Args, Debug, Clone)]
pub struct SlurmArgs {
    /// `submit`, `status` or `resubmit`.
    #[command(subcommand)]
    pub command: SlurmCommand,
}

/// The subcommands of `auvsim slurm`.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum SlurmCommand {
    /// Submit an experiment as a job array of shards plus a merge job.
    Submit(SubmitArgs),
    /// Show each shard's and the merge's progress, from the folder and the scheduler.
    Status(StatusArgs),
    /// Submit again only the shards whose folder is not complete, and a new merge.
    Resubmit(StatusArgs),
}

/// The arguments of `auvsim slurm submit`.
#[derive(clap::Args, Debug, Clone)]
pub struct SubmitArgs {
    /// An experiment file (configs/experiments/*.toml), or `all`.
    pub config: String,
    /// Number of shards: array tasks, each running the cells whose index is K modulo N.
    #[arg(long)]
    pub shards: u32,
    /// The submission folder, on a filesystem every node sees; new or empty.
    #[arg(long)]
    pub out: PathBuf,
    /// Runs per cell (default: the paper's, from the file).
    #[arg(long)]
    pub runs: Option<u32>,
    /// Seed (default: the file's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// How each task runs its cells: the co-sim on its node, or in process.
    #[arg(long, value_enum, default_value = "iceoryx2")]
    pub transport: Transport,
    /// Threads of each task with `--transport inproc` (default: all the node's cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// The Slurm partition of every job.
    #[arg(long)]
    pub partition: Option<String>,
    /// One more argument for every `sbatch` (e.g. `--sbatch-arg=--cpus-per-task=2`); repeatable.
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// Submit the shards held (`scontrol release JOB` lets them run).
    #[arg(long)]
    pub hold: bool,
    /// Whether to follow the jobs after submitting.
    #[command(flatten)]
    pub follow: Follow,
}

/// The arguments of `auvsim slurm status` and `resubmit`.
#[derive(clap::Args, Debug, Clone)]
pub struct StatusArgs {
    /// The submission folder (holds slurm.json).
    pub dir: PathBuf,
    /// Whether to follow the jobs until the merge is over.
    #[command(flatten)]
    pub follow: Follow,
}

/// `--wait` and its polling interval, shared by the slurm subcommands.
#[derive(clap::Args, Debug, Clone)]
pub struct Follow {
    /// Follow the progress until the merge is over; exit 1 naming the shards that failed.
    #[arg(long)]
    pub wait: bool,
    /// How often `--wait` asks the scheduler, ms.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(100..=600_000))]
    pub poll_ms: u64,
}

/// `auvsim slurm`: runs the subcommand.
pub fn run(args: &SlurmArgs, interrupted: &AtomicBool) -> Result<(), Failure> {
    match &args.command {
        SlurmCommand::Submit(a) => submit(a, interrupted),
        SlurmCommand::Status(a) => {
            let dir = absolute(&a.dir)?;
            let s = state::read(&dir)?;
            if a.follow.wait {
                return status::wait(&s, &dir, Duration::from_millis(a.follow.poll_ms), interrupted);
            }
            print!("{}", status::report(&s, &dir)?.text(&s, &dir));
            Ok(())
        }
        SlurmCommand::Resubmit(a) => resubmit(a, interrupted),
    }
}

fn absolute(p: &Path) -> Result<PathBuf, Failure> {
    std::path::absolute(p).map_err(|e| bad_input(format!("{}: {e}", p.display())))
}

fn text(p: &Path, what: &str) -> Result<String, Failure> {
    p.to_str().map(str::to_string).ok_or_else(|| bad_input(format!("{what} {}: not UTF-8", p.display())))
}

/// The `experiment` arguments of every shard but `--shard` and `--out`.
fn experiment_args(a: &SubmitArgs) -> Result<Vec<String>, Failure> {
    let config = if a.config == "all" { a.config.clone() } else { text(&absolute(Path::new(&a.config))?, "CONFIG")? };
    let mut v = vec![config, "--transport".into(), a.transport.name().into()];
    if let Some(r) = a.runs {
        v.extend(["--runs".into(), r.to_string()]);
    }
    if let Some(s) = a.seed {
        v.extend(["--seed".into(), s.to_string()]);
    }
    if let Some(t) = a.threads {
        v.extend(["--threads".into(), t.to_string()]);
    }
    Ok(v)
}

/// The shard command as `experiment` would parse it, checked as it would
/// check it: a job that would be refused is refused here, before sbatch.
fn check_command(args: &[String], shards: u32) -> Result<(Vec<(String, u32)>, bool), Failure> {
    /// `auvsim experiment`'s own arguments, parsed alone.
    #[derive(clap::Parser)]
    #[command(name = "auvsim experiment")]
    struct ShardCommand {
        #[command(flatten)]
        args: crate::experiment::ExperimentArgs,
    }
    let mut argv = vec!["auvsim experiment".to_string()];
    argv.extend_from_slice(args);
    argv.extend(["--shard".into(), format!("0/{shards}")]);
    let parsed = ShardCommand::try_parse_from(&argv).map_err(|e| bad_input(format!("the shard command: {e}")))?;
    crate::experiment::plan(&parsed.args)
}

/// Locks DIR (creating it) against a second submit or resubmit at once.
fn lock(dir: &Path) -> Result<FolderLock, Failure> {
    std::fs::create_dir_all(dir).map_err(|e| bad_input(format!("--out {}: cannot create it: {e}", dir.display())))?;
    lock_out_dir(dir, "slurm").map_err(bad_input)
}

fn submit(a: &SubmitArgs, interrupted: &AtomicBool) -> Result<(), Failure> {
    if a.shards < 1 {
        return Err(bad_input("--shards: must be at least 1"));
    }
    let dir = absolute(&a.out)?;
    text(&dir, "--out")?;
    if state::path(&dir).exists() {
        let before = state::read(&dir)?;
        return Err(bad_input(format!(
            "--out {}: already holds a submission of {} ({} shards); see `auvsim slurm status {}`, or `resubmit` it",
            dir.display(),
            before.title(),
            before.shards,
            dir.display()
        )));
    }
    if std::fs::read_dir(&dir).is_ok_and(|mut e| e.next().is_some()) {
        return Err(bad_input(format!(
            "--out {}: the folder is not empty; a submission needs a new or empty one",
            dir.display()
        )));
    }
    let args = experiment_args(a)?;
    let (experiments, nested) = check_command(&args, a.shards)?;
    if let Some((name, cells)) = experiments.iter().find(|(_, c)| *c < a.shards) {
        return Err(bad_input(format!(
            "--shards {}: {name} has only {cells} cells; every shard needs at least one",
            a.shards
        )));
    }
    scheduler::require_sbatch()?;
    let auvsim = std::env::current_exe().map_err(|e| failed(format!("cannot find this auvsim's path: {e}")))?;
    let cwd = std::env::current_dir().map_err(|e| failed(format!("cannot read the working directory: {e}")))?;
    let mut s = Submission {
        version: state::VERSION,
        config: args[0].clone(),
        experiments,
        nested,
        shards: a.shards,
        auvsim: text(&auvsim, "the launcher")?,
        experiment_args: args,
        command: String::new(),
        cwd: text(&cwd, "the working directory")?,
        partition: a.partition.clone(),
        sbatch_args: a.sbatch_args.clone(),
        rounds: Vec::new(),
    };
    s.command = scripts::shard_command(&s, &dir)?;
    let _lock = lock(&dir)?;
    let scripts = dir.join(SCRIPTS);
    std::fs::create_dir_all(&scripts).map_err(|e| failed(format!("cannot create {}: {e}", scripts.display())))?;
    for (name, body) in
        [(SHARD_SCRIPT, scripts::shard_script(&s, &dir)?), (MERGE_SCRIPT, scripts::merge_script(&s, &dir)?)]
    {
        write_atomic(&scripts.join(name), body.as_bytes())
            .map_err(|e| failed(format!("cannot write {}: {e}", scripts.join(name).display())))?;
    }
    let all: Vec<u32> = (0..a.shards).collect();
    // Refused by sbatch (a partition, a limit): nothing was submitted, and
    // the folder is left empty again for the next try.
    let round = submit_round(&s, &dir, &all, a.hold).inspect_err(|_| {
        let _ = std::fs::remove_dir_all(&scripts);
    })?;
    println!(
        "submitted {}: array job {} ({} shards{}), merge job {} → {}",
        s.title(),
        round.array_job.as_deref().unwrap_or("-"),
        a.shards,
        if a.hold { ", held" } else { "" },
        round.merge_job,
        dir.join(scripts::MERGED).display()
    );
    s.rounds.push(round);
    state::write(&dir, &s)?;
    if a.follow.wait {
        return status::wait(&s, &dir, Duration::from_millis(a.follow.poll_ms), interrupted);
    }
    Ok(())
}

/// The `sbatch` arguments every job of `s` shares.
fn common(s: &Submission) -> Vec<String> {
    let mut v = vec![format!("--chdir={}", s.cwd)];
    if let Some(p) = &s.partition {
        v.push(format!("--partition={p}"));
    }
    v.extend(s.sbatch_args.iter().cloned());
    v
}

/// Submits `shards` as one array (none: only the merge) and a merge job
/// that waits for all of them; a merge that cannot be submitted cancels the array.
fn submit_round(s: &Submission, dir: &Path, shards: &[u32], hold: bool) -> Result<Round, Failure> {
    let scripts = dir.join(SCRIPTS);
    let name = format!("auvsim-{}", s.title().split_whitespace().next().unwrap_or("experiment"));
    let array_job = if shards.is_empty() {
        None
    } else {
        let list: Vec<String> = shards.iter().map(u32::to_string).collect();
        let mut args = vec![
            format!("--job-name={name}"),
            format!("--array={}", list.join(",")),
            format!("--output={}/shard-%a.%A.out", scripts.display()),
        ];
        if hold {
            args.push("--hold".into());
        }
        args.extend(common(s));
        args.push(text(&scripts.join(SHARD_SCRIPT), "the shard script")?);
        Some(scheduler::sbatch(&args)?)
    };
    let mut args = vec![format!("--job-name={name}-merge"), format!("--output={}/merge.%j.out", scripts.display())];
    if let Some(a) = &array_job {
        // A shard that fails makes the merge impossible: Slurm drops it.
        args.extend([format!("--dependency=afterok:{a}"), "--kill-on-invalid-dep=yes".into()]);
    }
    args.extend(common(s));
    args.push(text(&scripts.join(MERGE_SCRIPT), "the merge script")?);
    let merge_job = match scheduler::sbatch(&args) {
        Ok(id) => id,
        Err(f) => {
            if let Some(a) = &array_job {
                let _ = scheduler::scancel(a);
            }
            return Err(failed(format!(
                "{}; the shards' array job {} was cancelled",
                f.message,
                array_job.as_deref().unwrap_or("-")
            )));
        }
    };
    Ok(Round { array_job, shards: shards.to_vec(), merge_job })
}

fn resubmit(a: &StatusArgs, interrupted: &AtomicBool) -> Result<(), Failure> {
    let dir = absolute(&a.dir)?;
    let mut s = state::read(&dir)?;
    scheduler::require_sbatch()?;
    let _lock = lock(&dir)?;
    let r = status::report(&s, &dir)?;
    let busy: Vec<String> = (0..s.shards)
        .filter(|k| !r.shards[*k as usize].phase.over())
        .map(|k| format!("shard {k} ({})", r.shards[k as usize].phase.name()))
        .collect();
    if !busy.is_empty() {
        return Err(bad_input(format!(
            "{}: {} not over yet; wait for it (`auvsim slurm status {} --wait`) or scancel it first",
            dir.display(),
            busy.join(", "),
            dir.display()
        )));
    }
    if r.merge.phase == status::Phase::Done {
        println!(
            "{}: nothing to resubmit, the merged result is whole: {}",
            dir.display(),
            dir.join(scripts::MERGED).display()
        );
        return Ok(());
    }
    if r.merge.phase == status::Phase::Running {
        return Err(bad_input(format!(
            "{}: the merge job {} is running; wait for it",
            dir.display(),
            r.merge.job.as_deref().unwrap_or("-")
        )));
    }
    // An old merge still waiting (on a dependency that failed) is replaced.
    if let (status::Phase::Pending | status::Phase::Failed, Some(old)) = (r.merge.phase, &r.merge.job) {
        if r.merge.detail.starts_with("PENDING") {
            scheduler::scancel(old)?;
        }
    }
    let todo = r.unfinished();
    let round = submit_round(&s, &dir, &todo, false)?;
    println!(
        "resubmitted {}: {}, merge job {}",
        s.title(),
        match &round.array_job {
            Some(j) => format!(
                "array job {j} (shard{} {})",
                if todo.len() == 1 { "" } else { "s" },
                todo.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")
            ),
            None => "no shard (all complete)".to_string(),
        },
        round.merge_job
    );
    s.rounds.push(round);
    state::write(&dir, &s)?;
    if a.follow.wait {
        return status::wait(&s, &dir, Duration::from_millis(a.follow.poll_ms), interrupted);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn submission() -> Submission {
        Submission {
            version: state::VERSION,
            config: "/c/fig7 it's.toml".into(),
            experiments: vec![("fig7".into(), 80)],
            nested: false,
            shards: 4,
            auvsim: "/bin/auvsim".into(),
            experiment_args: vec!["/c/fig7 it's.toml".into(), "--runs".into(), "2".into()],
            command: String::new(),
            cwd: "/".into(),
            partition: None,
            sbatch_args: vec![],
            rounds: vec![
                Round { array_job: Some("7".into()), shards: vec![0, 1, 2, 3], merge_job: "8".into() },
                Round { array_job: Some("9".into()), shards: vec![2], merge_job: "10".into() },
            ],
        }
    }

    #[test]
    fn a_shard_is_followed_through_its_latest_round() {
        let s = submission();
        assert_eq!(s.job_of(1), Some("7"));
        assert_eq!(s.job_of(2), Some("9"));
        assert_eq!(s.merge_job(), Some("10"));
    }

    #[test]
    fn the_shard_script_quotes_what_it_passes() {
        let text = scripts::shard_script(&submission(), Path::new("/d/x y")).unwrap();
        assert!(
            text.contains(
                "experiment \"/c/fig7 it's.toml\" --runs 2 --resume --shard \"$k/4\" --out '/d/x y'/shard-\"$k\""
            ),
            "{text}"
        );
    }
}
