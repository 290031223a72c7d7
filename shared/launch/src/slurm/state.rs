//! `DIR/slurm.json`: what a submission asked for and the jobs it made, so
//! `status` and `resubmit` work later from a fresh shell (any machine that
//! sees DIR and the cluster).

use crate::files::write_atomic;
use crate::{bad_input, failed, Failure};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The state file's name in the submission folder.
pub const STATE_FILE: &str = "slurm.json";
/// Its format; another is refused rather than misread.
pub const VERSION: u32 = 1;

/// One submission folder's record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Submission {
    /// The file's format, [`VERSION`].
    pub version: u32,
    /// The experiment file (absolute) or `all`, as given to `experiment`.
    pub config: String,
    /// The experiments run, each with its number of cells.
    pub experiments: Vec<(String, u32)>,
    /// Whether each experiment has its own subfolder of a shard (`all`).
    pub nested: bool,
    /// Number of shards (array tasks `0..shards`).
    pub shards: u32,
    /// The launcher every job runs (absolute).
    pub auvsim: String,
    /// The `experiment` arguments of every shard but `--shard` and `--out`.
    pub experiment_args: Vec<String>,
    /// The exact command of array task `$k` (bash), as in `slurm/shard.sh`.
    pub command: String,
    /// The working directory of every job (`sbatch --chdir`).
    pub cwd: String,
    /// `--partition` of every job, if given.
    pub partition: Option<String>,
    /// Given to every `sbatch` of the submission, resubmits included.
    pub sbatch_args: Vec<String>,
    /// Every round of jobs, the first submission then each resubmit.
    pub rounds: Vec<Round>,
}

/// One `sbatch` of shards and the merge job that waits for them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Round {
    /// The array job's id (`None` when a resubmit ran only the merge).
    pub array_job: Option<String>,
    /// The shards (array task ids) of this round.
    pub shards: Vec<u32>,
    /// The merge job's id.
    pub merge_job: String,
}

impl Submission {
    /// The latest array job that ran `shard`, if any.
    pub fn job_of(&self, shard: u32) -> Option<&str> {
        self.rounds.iter().rev().find(|r| r.shards.contains(&shard)).and_then(|r| r.array_job.as_deref())
    }

    /// The current merge job.
    pub fn merge_job(&self) -> Option<&str> {
        self.rounds.last().map(|r| r.merge_job.as_str())
    }

    /// The experiment names, joined for messages.
    pub fn title(&self) -> String {
        match self.experiments.as_slice() {
            [(one, _)] => one.clone(),
            many => format!("all ({} experiments)", many.len()),
        }
    }
}

/// Where the state file of submission folder `dir` is.
pub fn path(dir: &Path) -> PathBuf {
    dir.join(STATE_FILE)
}

/// Reads `DIR/slurm.json`; a folder without one is bad input, named.
pub fn read(dir: &Path) -> Result<Submission, Failure> {
    let p = path(dir);
    let bytes = match std::fs::read(&p) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(bad_input(format!(
                "{}: holds no submission (no {STATE_FILE}; `auvsim slurm submit … --out {}` makes one)",
                dir.display(),
                dir.display()
            )))
        }
        Err(e) => return Err(bad_input(format!("{}: {e}", p.display()))),
    };
    let s: Submission = serde_json::from_slice(&bytes)
        .map_err(|e| bad_input(format!("{}: not a submission record ({e})", p.display())))?;
    if s.version != VERSION {
        return Err(bad_input(format!("{}: format {} is not this auvsim's ({VERSION})", p.display(), s.version)));
    }
    Ok(s)
}

/// Writes `DIR/slurm.json` atomically.
pub fn write(dir: &Path, s: &Submission) -> Result<(), Failure> {
    write_atomic(&path(dir), &serde_json::to_vec_pretty(s).expect("plain data"))
        .map_err(|e| failed(format!("cannot write {}: {e}", path(dir).display())))
}
