//! Slurm's own tools, run as child processes: `sbatch --parsable` to
//! submit, `squeue` for job states (it needs no accounting store), `sacct`
//! only as a fallback for jobs the controller has forgotten (most clusters
//! without accounting answer it with an error, which counts as "unknown"),
//! `scancel` to drop a merge whose shards failed.

use crate::{bad_input, failed, Failure};
use std::collections::BTreeMap;
use std::process::{Command, Output};

/// What a job looks like to the scheduler: Slurm's state word (`PENDING`,
/// `RUNNING`, `COMPLETED`, `CANCELLED`, `FAILED`, …) and its reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct JobState {
    pub state: String,
    pub reason: String,
}

fn run(tool: &str, args: &[String]) -> Result<Output, Failure> {
    Command::new(tool).args(args).output().map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => bad_input(format!(
            "{tool}: not found on PATH; `auvsim slurm` uses Slurm's own tools (run it on a submit host of the cluster)"
        )),
        _ => failed(format!("{tool}: cannot run it: {e}")),
    })
}

fn said(o: &Output) -> String {
    let text = String::from_utf8_lossy(&o.stderr).trim().to_string();
    if text.is_empty() {
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    } else {
        text
    }
}

/// Refuses (exit 2) when `sbatch` is not on PATH, before anything is written.
pub(crate) fn require_sbatch() -> Result<(), Failure> {
    let o = run("sbatch", &["--version".to_string()])?;
    if !o.status.success() {
        return Err(bad_input(format!("sbatch --version failed: {}", said(&o))));
    }
    Ok(())
}

/// `sbatch --parsable ARGS`: the new job's id (the cluster name after `;` dropped).
pub(crate) fn sbatch(args: &[String]) -> Result<String, Failure> {
    let mut all = vec!["--parsable".to_string()];
    all.extend_from_slice(args);
    let o = run("sbatch", &all)?;
    if !o.status.success() {
        return Err(failed(format!("sbatch {}: {}", args.join(" "), said(&o))));
    }
    let out = String::from_utf8_lossy(&o.stdout);
    let id = out.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(failed(format!("sbatch {}: answered `{}`, not a job id", args.join(" "), out.trim())));
    }
    Ok(id)
}

/// `scancel JOB`.
pub(crate) fn scancel(job: &str) -> Result<(), Failure> {
    let o = run("scancel", &[job.to_string()])?;
    if !o.status.success() {
        return Err(failed(format!("scancel {job}: {}", said(&o))));
    }
    Ok(())
}

/// The states the controller still holds of `job` and, for an array, of
/// each of its tasks (keys `JOB` and `JOB_TASK`). A job the controller no
/// longer knows (purged after `MinJobAge`, or cancelled before it started)
/// is absent; a controller that cannot be reached is an error.
pub(crate) fn squeue(job: &str) -> Result<BTreeMap<String, JobState>, Failure> {
    let args: Vec<String> =
        ["-h", "-r", "--states=all", "-j", job, "-o", "%i|%T|%r"].iter().map(|s| s.to_string()).collect();
    let o = run("squeue", &args)?;
    if !o.status.success() {
        let why = said(&o);
        if why.contains("Invalid job id") {
            return Ok(BTreeMap::new());
        }
        return Err(failed(format!("squeue -j {job}: {why}")));
    }
    Ok(parse_squeue(&String::from_utf8_lossy(&o.stdout)))
}

fn parse_squeue(text: &str) -> BTreeMap<String, JobState> {
    text.lines()
        .filter_map(|l| {
            let mut f = l.trim().splitn(3, '|');
            let (id, state, reason) = (f.next()?, f.next()?, f.next().unwrap_or(""));
            Some((id.to_string(), JobState { state: state.to_string(), reason: reason.to_string() }))
        })
        .collect()
}

/// The accounting store's final states of `job` and its tasks, or nothing
/// when the cluster keeps none (`sacct` fails) or has no record.
pub(crate) fn sacct(job: &str) -> BTreeMap<String, JobState> {
    let args: Vec<String> = ["-n", "-P", "-X", "-j", job, "-o", "JobID,State"].iter().map(|s| s.to_string()).collect();
    match run("sacct", &args) {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter_map(|l| {
                let (id, state) = l.trim().split_once('|')?;
                // "CANCELLED by 0": the word is the state.
                let word = state.split_whitespace().next()?;
                Some((id.to_string(), JobState { state: word.to_string(), reason: String::new() }))
            })
            .collect(),
        _ => BTreeMap::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squeue_lines_are_read_per_task() {
        let m = parse_squeue("7_0|COMPLETED|None\n7_3|PENDING|JobHeldUser\n8|CANCELLED|DependencyNeverSatisfied\n");
        assert_eq!(m["7_0"].state, "COMPLETED");
        assert_eq!(m["7_3"], JobState { state: "PENDING".into(), reason: "JobHeldUser".into() });
        assert_eq!(m["8"].reason, "DependencyNeverSatisfied");
        assert_eq!(m.len(), 3);
    }
}
