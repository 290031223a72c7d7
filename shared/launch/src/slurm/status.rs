//! Where a submission stands: each shard and the merge, from its folder
//! first (a complete folder is done, whatever the scheduler says) and from
//! the scheduler otherwise; `--wait` polls it until the merge is over.

use super::scheduler::{self, JobState};
use super::scripts::{shard_dir, MERGED};
use super::state::Submission;
use crate::{failed, Failure};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// One shard's (or the merge's) progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Phase {
    /// Queued, held, suspended or requeued.
    Pending,
    /// Running, finishing or stopped (`RUNNING`, `COMPLETING`, `STOPPED` …).
    Running,
    /// Its folder is complete.
    Done,
    /// Ended otherwise than completed or cancelled, completed with its
    /// folder incomplete, or a merge whose shards can no longer all succeed.
    Failed,
    /// Cancelled (or revoked).
    Cancelled,
    /// The scheduler has no record and the folder is not complete
    /// (cancelled before it started, or purged after `MinJobAge`).
    Missing,
}

impl Phase {
    /// The word the report prints.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Pending => "pending",
            Phase::Running => "running",
            Phase::Done => "done",
            Phase::Failed => "failed",
            Phase::Cancelled => "cancelled",
            Phase::Missing => "missing",
        }
    }

    /// Whether it is over (it will not change without a resubmit).
    pub fn over(self) -> bool {
        !matches!(self, Phase::Pending | Phase::Running)
    }
}

/// A shard's or the merge's line of the report.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Item {
    /// Where it stands.
    pub phase: Phase,
    /// The job (e.g. `12_3`), when one was submitted.
    pub job: Option<String>,
    /// What the scheduler or the folder said, for the report.
    pub detail: String,
}

/// The whole submission's progress.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Report {
    /// One item per shard, in shard order.
    pub shards: Vec<Item>,
    /// The merge job's item.
    pub merge: Item,
}

/// A scheduler state word as a phase, or `None` for `COMPLETED` (the
/// folder says whether that is done).
fn phase_of(state: &str) -> Option<Phase> {
    Some(match state {
        "PENDING" | "CONFIGURING" | "REQUEUED" | "REQUEUE_FED" | "REQUEUE_HOLD" | "RESV_DEL_HOLD" | "SUSPENDED"
        | "RESIZING" => Phase::Pending,
        "RUNNING" | "COMPLETING" | "STAGE_OUT" | "SIGNALING" | "STOPPED" => Phase::Running,
        "COMPLETED" => return None,
        "CANCELLED" | "REVOKED" => Phase::Cancelled,
        _ => Phase::Failed,
    })
}

/// Whether every experiment folder under the shard (or merged) folder `dir` is complete.
pub fn complete(s: &Submission, dir: &Path) -> Result<bool, String> {
    if !s.nested {
        return crate::experiment::folder_complete(dir);
    }
    for (name, _) in &s.experiments {
        if !crate::experiment::folder_complete(&dir.join(name))? {
            return Ok(false);
        }
    }
    Ok(true)
}

/// A line of the report; `incomplete` says what an incomplete folder means.
fn item(job: Option<String>, folder: Result<bool, String>, known: Option<&JobState>, incomplete: &str) -> Item {
    let folder_says = match &folder {
        Ok(true) => return Item { phase: Phase::Done, job, detail: String::new() },
        Ok(false) => incomplete.to_string(),
        Err(e) => e.clone(),
    };
    let Some(job_id) = &job else {
        return Item { phase: Phase::Missing, job, detail: format!("never submitted; {folder_says}") };
    };
    match known {
        None => Item {
            phase: Phase::Missing,
            detail: format!("the scheduler has no record of job {job_id}; {folder_says}"),
            job,
        },
        Some(js) => {
            let reason =
                if js.reason.is_empty() || js.reason == "None" { String::new() } else { format!(" ({})", js.reason) };
            match phase_of(&js.state) {
                Some(phase) if !phase.over() => Item { phase, job, detail: format!("{}{reason}", js.state) },
                Some(phase) => Item { phase, job, detail: format!("{}{reason}; {folder_says}", js.state) },
                None => Item { phase: Phase::Failed, job, detail: format!("COMPLETED, but {folder_says}") },
            }
        }
    }
}

/// Asks the folders and the scheduler where the submission in `dir` stands.
pub fn report(s: &Submission, dir: &Path) -> Result<Report, Failure> {
    // One query per array job (each round's), and the merge job.
    let mut jobs: BTreeMap<String, JobState> = BTreeMap::new();
    let mut asked = std::collections::BTreeSet::new();
    let mut ask = |job: &str, jobs: &mut BTreeMap<String, JobState>| -> Result<(), Failure> {
        if asked.insert(job.to_string()) {
            let mut found = scheduler::squeue(job)?;
            if found.is_empty() {
                found = scheduler::sacct(job);
            }
            jobs.extend(found);
        }
        Ok(())
    };
    let mut shards = Vec::new();
    for k in 0..s.shards {
        let folder = complete(s, &shard_dir(dir, k));
        let job = s.job_of(k).map(|a| format!("{a}_{k}"));
        if let (Ok(false) | Err(_), Some(a)) = (&folder, s.job_of(k)) {
            ask(a, &mut jobs)?;
        }
        let known = job.as_ref().and_then(|j| jobs.get(j));
        shards.push(item(job, folder, known, "its folder is not complete"));
    }
    let merged = complete(s, &dir.join(MERGED));
    let merge_job = s.merge_job().map(str::to_string);
    if let (Ok(false) | Err(_), Some(m)) = (&merged, &merge_job) {
        ask(m, &mut jobs)?;
    }
    let known = merge_job.as_ref().and_then(|j| jobs.get(j));
    let mut merge = item(merge_job, merged, known, "no merged result yet");
    // A merge held by a dependency that can never be met is over too.
    if merge.phase == Phase::Pending && merge.detail.contains("DependencyNeverSatisfied") {
        merge.phase = Phase::Failed;
    }
    Ok(Report { shards, merge })
}

impl Report {
    /// The shards in `phase`.
    pub fn in_phase(&self, phase: Phase) -> Vec<u32> {
        (0..self.shards.len() as u32).filter(|k| self.shards[*k as usize].phase == phase).collect()
    }

    /// The shards that are over without being done: what `resubmit` runs again.
    pub fn unfinished(&self) -> Vec<u32> {
        (0..self.shards.len() as u32)
            .filter(|k| self.shards[*k as usize].phase.over() && self.shards[*k as usize].phase != Phase::Done)
            .collect()
    }

    /// One line: how many shards are in each phase, and the merge.
    pub fn line(&self) -> String {
        let all = [Phase::Done, Phase::Running, Phase::Pending, Phase::Failed, Phase::Cancelled, Phase::Missing];
        let counts: Vec<String> = all
            .iter()
            .filter_map(|p| {
                let n = self.in_phase(*p).len();
                (n > 0).then(|| format!("{n} {}", p.name()))
            })
            .collect();
        format!("shards: {}; merge: {}", counts.join(", "), self.merge.phase.name())
    }

    /// The full report: a line per shard, the merge, the summary line.
    pub fn text(&self, s: &Submission, dir: &Path) -> String {
        let mut out = format!("{}: {} shards in {}\n", s.title(), s.shards, dir.display());
        let row = |what: String, i: &Item| {
            let line =
                format!("  {what:<9} {:<9} {:<10} {}", i.phase.name(), i.job.as_deref().unwrap_or("-"), i.detail);
            format!("{}\n", line.trim_end())
        };
        for (k, i) in self.shards.iter().enumerate() {
            out.push_str(&row(format!("shard {k}"), i));
        }
        out.push_str(&row("merge".into(), &self.merge));
        out.push_str(&self.line());
        out.push('\n');
        if self.merge.phase == Phase::Done {
            out.push_str(&format!("merged result: {}\n", dir.join(MERGED).display()));
        } else if !self.unfinished().is_empty() || self.merge.phase.over() {
            out.push_str(&format!("run the unfinished part again with: auvsim slurm resubmit {}\n", dir.display()));
        }
        out
    }

    /// The failure `--wait` ends with when the merge is over but not done,
    /// naming the shards that did not finish.
    pub fn failure(&self, dir: &Path) -> Option<Failure> {
        if self.merge.phase == Phase::Done {
            return None;
        }
        let named: Vec<String> =
            self.unfinished().iter().map(|k| format!("shard {k} {}", self.shards[*k as usize].phase.name())).collect();
        let why = if named.is_empty() {
            format!("the merge job is {} ({})", self.merge.phase.name(), self.merge.detail)
        } else {
            format!("{}; the merge did not run", named.join(", "))
        };
        Some(failed(format!("{}: {why}; run them again with: auvsim slurm resubmit {}", dir.display(), dir.display())))
    }
}

/// Polls every `poll` until the merge is over, printing the summary line
/// each time it changes; `Err` names the shards that failed. A stopping
/// signal ends the wait (the jobs go on).
pub fn wait(s: &Submission, dir: &Path, poll: Duration, interrupted: &AtomicBool) -> Result<(), Failure> {
    let mut last = String::new();
    loop {
        let r = report(s, dir)?;
        let line = r.line();
        if line != last {
            println!("{line}");
            last = line;
        }
        if r.merge.phase.over() {
            print!("{}", r.text(s, dir));
            return r.failure(dir).map_or(Ok(()), Err);
        }
        let until = std::time::Instant::now() + poll;
        while std::time::Instant::now() < until {
            if let Some(stop) = crate::signals::Stop::received(interrupted) {
                return Err(Failure {
                    code: stop.exit_code(),
                    message: format!("{}; the jobs go on (auvsim slurm status {})", stop.describe(), dir.display()),
                });
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn js(state: &str) -> JobState {
        JobState { state: state.into(), reason: "None".into() }
    }

    fn phase(folder: Result<bool, String>, known: Option<JobState>) -> Phase {
        item(Some("7_1".into()), folder, known.as_ref(), "incomplete").phase
    }

    #[test]
    fn a_complete_folder_is_done_whatever_the_scheduler_says() {
        for s in ["FAILED", "CANCELLED", "RUNNING", "COMPLETED"] {
            assert_eq!(phase(Ok(true), Some(js(s))), Phase::Done, "{s}");
        }
        assert_eq!(phase(Ok(true), None), Phase::Done);
    }

    #[test]
    fn an_incomplete_folder_takes_the_schedulers_word() {
        let cases = [
            ("PENDING", Phase::Pending),
            ("RUNNING", Phase::Running),
            ("COMPLETING", Phase::Running),
            ("CANCELLED", Phase::Cancelled),
            ("FAILED", Phase::Failed),
            ("TIMEOUT", Phase::Failed),
            ("OUT_OF_MEMORY", Phase::Failed),
            // Finished by Slurm's account, yet a cell is missing: not done.
            ("COMPLETED", Phase::Failed),
        ];
        for (s, p) in cases {
            assert_eq!(phase(Ok(false), Some(js(s))), p, "{s}");
        }
        assert_eq!(phase(Ok(false), None), Phase::Missing, "forgotten by the controller");
        assert_eq!(phase(Err("broken cell".into()), Some(js("FAILED"))), Phase::Failed);
        assert_eq!(item(None, Ok(false), None, "x").phase, Phase::Missing, "never submitted");
    }
}
