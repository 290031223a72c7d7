//! `auvsim explore`: seeded random fault schedules, run in process and
//! checked against invariants, a sample (and every finding) confirmed
//! through the iceoryx2 co-sim; each failure shrunk to a minimal schedule
//! and written as an ordinary scenario that reproduces it (docs/FAULTS.md).

pub mod check;
pub mod invariant;
pub mod schedule;
pub mod shrink;

use super::{bad_input, Failure};
use crate::failed;
use crate::files::write_atomic;
use crate::output::prepare_out_dir;
use auvsim_core::scenario::FaultKind;
use auvsim_core::scenario::Scenario;
use check::{Baseline, Ran, Violation};
use indicatif::{ProgressBar, ProgressStyle};
use invariant::Invariant;
use schedule::Schedule;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

/// The arguments of `auvsim explore`.
#[derive(clap::Args, Debug, Clone)]
pub struct ExploreArgs {
    /// Scenario TOML the schedules are laid over (default: configs/default.toml).
    /// Its own fault plan is replaced by each schedule's.
    pub scenario: Option<PathBuf>,
    /// Seed of the exploration: schedule k derives from (seed, k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// How many schedules to run (default 100 when --wall-s is not given either).
    #[arg(long)]
    pub schedules: Option<u64>,
    /// Stop starting schedules after this many wall seconds.
    #[arg(long)]
    pub wall_s: Option<f64>,
    /// Out folder (default: a fresh folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also confirm every N-th schedule through the iceoryx2 co-sim (0: only findings).
    #[arg(long, default_value_t = 20)]
    pub cosim_every: u64,
    /// Never run the co-sim (in process only).
    #[arg(long)]
    pub no_cosim: bool,
    /// The most episodes one schedule runs.
    #[arg(long, default_value_t = 3)]
    pub max_episodes: u32,
    /// The most faults in one schedule.
    #[arg(long, default_value_t = 5)]
    pub max_faults: usize,
    /// Runs the shrinker may make per finding.
    #[arg(long, default_value_t = 80)]
    pub shrink_budget: usize,
    /// Check one scenario file (a reproducer) instead of exploring.
    #[arg(long)]
    pub replay: Option<PathBuf>,
    /// Round budget of the co-sim runs, ms.
    #[arg(long, default_value_t = 5000)]
    pub round_timeout_ms: u64,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Let the scenario's `[federates]` commands run in the co-sim runs;
    /// without it a scenario (or --replay file) that names one is refused.
    #[arg(long)]
    pub allow_federates: bool,
}

static NONCE: AtomicU64 = AtomicU64::new(0);

/// Refuses (exit 2, naming the flag) a budget that would run nothing or
/// never end, and sizes beyond what a schedule can use.
fn check_args(args: &ExploreArgs) -> Result<(), Failure> {
    const WEEK_S: f64 = 7.0 * 24.0 * 3600.0;
    if args.schedules == Some(0) {
        return Err(bad_input("--schedules: at least 1"));
    }
    if let Some(w) = args.wall_s {
        if !(w.is_finite() && w > 0.0 && w <= WEEK_S) {
            return Err(bad_input(format!("--wall-s: more than 0 and at most {WEEK_S} s (a week), got {w}")));
        }
    }
    if !(1..=1000).contains(&args.max_episodes) {
        return Err(bad_input(format!("--max-episodes: 1 to 1000, got {}", args.max_episodes)));
    }
    if !(1..=100).contains(&args.max_faults) {
        return Err(bad_input(format!("--max-faults: 1 to 100, got {}", args.max_faults)));
    }
    if args.shrink_budget > 100_000 {
        return Err(bad_input(format!("--shrink-budget: at most 100000, got {}", args.shrink_budget)));
    }
    if !(10..=3_600_000).contains(&args.round_timeout_ms) {
        return Err(bad_input(format!("--round-timeout-ms: 10 to 3600000 ms, got {}", args.round_timeout_ms)));
    }
    Ok(())
}

/// A number unique in this process (co-sim prefixes).
pub fn nonce() -> u64 {
    NONCE.fetch_add(1, Ordering::SeqCst)
}

/// One failing schedule, shrunk.
#[derive(Serialize)]
pub struct Finding {
    /// The invariant it breaks.
    pub invariant: Invariant,
    /// The index k of the first schedule found to break it.
    pub schedule: u64,
    /// What that schedule broke.
    pub violations: Vec<Violation>,
    /// Its faults, one line each.
    pub faults: Vec<String>,
    /// The faults left after shrinking.
    pub minimal_faults: Vec<String>,
    /// The episodes left after shrinking.
    pub minimal_episodes: u32,
    /// What the shrunk schedule breaks.
    pub minimal_violations: Vec<Violation>,
    /// Runs the shrinker made.
    pub shrink_runs: usize,
    /// Path of the reproducer scenario written for it.
    pub reproducer: String,
    /// Other schedules that fail the same invariant.
    pub also: Vec<u64>,
}

/// `explore.json`: what an exploration ran and found.
#[derive(Serialize)]
pub struct Report {
    /// The base scenario's name.
    pub scenario: String,
    /// `--seed`.
    pub seed: u64,
    /// Schedules generated and checked in process.
    pub schedules_run: u64,
    /// Schedules also run through the co-sim.
    pub cosim_runs: u64,
    /// Wall time of the exploration, s (shrinking included).
    pub wall_s: f64,
    /// Schedules per wall second of in-process checking.
    pub schedules_per_s_inproc: f64,
    /// Latest team completion of the fault-free run, simulated s (faults
    /// fire up to 1.1 × this).
    pub horizon_s: f64,
    /// Every invariant checked: (name, what it says).
    pub invariants: Vec<(&'static str, &'static str)>,
    /// Faults generated, per kind ([`schedule::KINDS`] or `other`).
    pub kinds: Vec<(&'static str, u64)>,
    /// Schedules that broke at least one invariant.
    pub failures: usize,
    /// One shrunk finding per broken invariant.
    pub findings: Vec<Finding>,
}

fn load(path: Option<&Path>, allow_federates: bool) -> Result<Scenario, Failure> {
    let s = match path {
        Some(p) => Scenario::load(p).map_err(|e| bad_input(e.0))?,
        None => super::default_scenario().map_err(bad_input)?,
    };
    if let (Some((role, command)), false) = (s.federates.iter().next(), allow_federates) {
        return Err(bad_input(format!(
            "federates.{role}: the file would run `{}` in the co-sim; a command from a file runs only with {}",
            auvsim_core::shown::token(command),
            super::ALLOW_FEDERATES
        )));
    }
    Ok(s)
}

/// The fault-free completions of `base` over `episodes` episodes.
fn baseline(base: &Scenario, episodes: u32) -> Result<(Baseline, f64), Failure> {
    let empty = Schedule { index: 0, episodes, continue_on_loss: false, faults: Vec::new() };
    let s = Arc::new(schedule::to_scenario(base, &empty).map_err(bad_input)?);
    let ran = check::run_inproc(&s, 1);
    if ran.panic.is_some() || ran.error.is_some() {
        return Err(failed(format!(
            "the scenario fails without faults: {:?} {:?}",
            ran.panic,
            ran.error.map(|e| e.to_string())
        )));
    }
    let per: Baseline = ran.records.iter().map(|r| r.auvs.iter().map(|a| a.completion_us).collect()).collect();
    let horizon = ran.records.iter().map(|r| r.team_completion_s()).fold(0.0, f64::max);
    Ok((per, horizon))
}

/// Every invariant of one schedule: in process, and through the co-sim when
/// `cosim` names the launcher binary and a work folder.
fn check_all(
    base: &Scenario,
    s: &Schedule,
    baseline: &Baseline,
    cosim: Option<(&Path, &Path)>,
    timeout_ms: u64,
) -> (Vec<Violation>, Option<Ran>) {
    let (mut v, ran) = check::check_inproc(base, s, baseline);
    if let (Some((exe, work)), Some(ran)) = (cosim, &ran) {
        if ran.panic.is_none() && !v.iter().any(|x| x.invariant == Invariant::ValidSchedule) {
            let _ = std::fs::create_dir_all(work);
            let file = work.join("schedule.toml");
            if write_atomic(&file, schedule::to_toml(base, s).as_bytes()).is_ok() {
                v.extend(check::check_cosim(exe, &file, work, ran, timeout_ms));
            }
            let _ = std::fs::remove_dir_all(work);
        }
    }
    (v, ran)
}

/// `auvsim explore`: generate schedules and check each, shrink the first
/// failing schedule of each invariant, write the report.
pub fn run(args: &ExploreArgs, interrupted: &Arc<AtomicBool>) -> Result<(), Failure> {
    check_args(args)?;
    if let Some(file) = &args.replay {
        return replay(file, args);
    }
    let mut base = load(args.scenario.as_deref(), args.allow_federates)?;
    base.trace = true;
    let (dir, _lock) = prepare_out_dir(args.out.as_deref(), &format!("explore-{}", base.name)).map_err(bad_input)?;
    let (base_line, horizon_s) = baseline(&base, args.max_episodes)?;
    let exe = std::env::current_exe().map_err(|e| failed(format!("own binary: {e}")))?;
    let exploration = Exploration { args, base: &base, base_line: &base_line, exe: &exe, dir: &dir };
    let started = std::time::Instant::now();
    let searched = exploration.search(horizon_s, started, interrupted)?;
    let _ = std::fs::remove_dir_all(dir.join("work"));
    let findings = exploration.findings(&searched.failing)?;
    let report = Report {
        scenario: base.name.clone(),
        seed: args.seed,
        schedules_run: searched.schedules,
        cosim_runs: searched.cosim_runs,
        wall_s: started.elapsed().as_secs_f64(),
        schedules_per_s_inproc: if searched.inproc_s > 0.0 {
            searched.schedules as f64 / searched.inproc_s
        } else {
            0.0
        },
        horizon_s,
        invariants: Invariant::ALL.iter().map(|i| (i.name(), i.what())).collect(),
        kinds: searched.kinds.into_iter().collect(),
        failures: searched.failing.len(),
        findings,
    };
    exploration.write_report(&report)
}

/// What one exploration works over: its arguments, the scenario the
/// schedules are laid over with its fault-free completions, the launcher
/// binary (for the co-sim) and the out folder.
struct Exploration<'a> {
    args: &'a ExploreArgs,
    base: &'a Scenario,
    base_line: &'a Baseline,
    exe: &'a Path,
    dir: &'a Path,
}

/// What the search found: how many schedules ran (and how many of them
/// through the co-sim), the in-process time, the fault kinds drawn, and
/// every failing schedule with its violations.
struct Searched {
    schedules: u64,
    cosim_runs: u64,
    inproc_s: f64,
    kinds: std::collections::BTreeMap<&'static str, u64>,
    failing: Vec<(Schedule, Vec<Violation>)>,
}

impl Exploration<'_> {
    fn unwritten(&self, e: std::io::Error) -> Failure {
        failed(format!("cannot write {}: {e}", self.dir.display()))
    }

    /// Schedule after schedule until the count, the wall budget or an
    /// interrupt: each checked in process, and through the co-sim when it
    /// is sampled or already failing.
    fn search(
        &self,
        horizon_s: f64,
        started: std::time::Instant,
        interrupted: &AtomicBool,
    ) -> Result<Searched, Failure> {
        let (args, base) = (self.args, self.base);
        let space = schedule::Space {
            n_auvs: base.n_auvs(),
            horizon_s,
            satellite: base.params.satellite_cost > 0.0,
            restarts: true,
            max_episodes: args.max_episodes,
            max_faults: args.max_faults,
            restartable: schedule::RESTARTABLE.to_vec(),
        };
        let limit = args.schedules.unwrap_or(if args.wall_s.is_some() { u64::MAX } else { 100 });
        let bar = progress_bar(args.quiet, limit);
        let mut found =
            Searched { schedules: 0, cosim_runs: 0, inproc_s: 0.0, kinds: Default::default(), failing: Vec::new() };
        while found.schedules < limit
            && args.wall_s.is_none_or(|w| started.elapsed().as_secs_f64() < w)
            && !interrupted.load(Ordering::SeqCst)
        {
            let k = found.schedules;
            let s = schedule::generate(args.seed, k, &space);
            for f in &s.faults {
                *found.kinds.entry(kind_name(f)).or_default() += 1;
            }
            let t0 = std::time::Instant::now();
            let (mut v, ran) = check::check_inproc(base, &s, self.base_line);
            found.inproc_s += t0.elapsed().as_secs_f64();
            let sample = args.cosim_every > 0 && k.is_multiple_of(args.cosim_every);
            if !args.no_cosim && (sample || !v.is_empty()) {
                if let Some(ran) = &ran {
                    if ran.panic.is_none() && !v.iter().any(|x| x.invariant == Invariant::ValidSchedule) {
                        let work = self.dir.join("work").join(format!("schedule-{k}"));
                        let _ = std::fs::create_dir_all(&work);
                        let file = work.join("schedule.toml");
                        write_atomic(&file, schedule::to_toml(base, &s).as_bytes()).map_err(|e| self.unwritten(e))?;
                        v.extend(check::check_cosim(self.exe, &file, &work, ran, args.round_timeout_ms));
                        found.cosim_runs += 1;
                        let _ = std::fs::remove_dir_all(&work);
                    }
                }
            }
            if interrupted.load(Ordering::SeqCst) {
                // Stopped during this schedule (its co-sim was stopped too): not a finding.
                break;
            }
            if !v.is_empty() {
                bar.set_message(format!("{} failing", found.failing.len() + 1));
                found.failing.push((s, v));
            }
            found.schedules += 1;
            bar.inc(1);
        }
        bar.finish_and_clear();
        Ok(found)
    }

    /// One finding per invariant: its first failing schedule shrunk, the
    /// rest listed as `also`.
    fn findings(&self, failing: &[(Schedule, Vec<Violation>)]) -> Result<Vec<Finding>, Failure> {
        let mut findings: Vec<Finding> = Vec::new();
        for (s, v) in failing {
            let invariant = v[0].invariant;
            if let Some(f) = findings.iter_mut().find(|f| f.invariant == invariant) {
                f.also.push(s.index);
                continue;
            }
            findings.push(self.shrunk(s, v, invariant)?);
        }
        Ok(findings)
    }

    /// Schedule `s` shrunk to a minimal one that still breaks `invariant`,
    /// written as a reproducer under `reproducers/`.
    fn shrunk(&self, s: &Schedule, v: &[Violation], invariant: Invariant) -> Result<Finding, Failure> {
        let (args, base) = (self.args, self.base);
        let uses_cosim = matches!(invariant, Invariant::CosimIdentical | Invariant::CosimClean) && !args.no_cosim;
        let work = self.dir.join("work").join("shrink");
        let cosim = uses_cosim.then_some((self.exe, work.as_path()));
        let mut fails = |c: &Schedule| {
            let (v, _) = check_all(base, c, self.base_line, cosim, args.round_timeout_ms);
            v.iter().any(|x| x.invariant == invariant)
        };
        if !args.quiet {
            eprintln!("shrinking schedule {} ({invariant}) …", s.index);
        }
        let (min, runs) = shrink::shrink(s, args.shrink_budget, &mut fails);
        let (minimal_violations, _) = check_all(base, &min, self.base_line, cosim, args.round_timeout_ms);
        let _ = std::fs::remove_dir_all(self.dir.join("work"));
        let repro_dir = self.dir.join("reproducers");
        std::fs::create_dir_all(&repro_dir).map_err(|e| self.unwritten(e))?;
        let path = repro_dir.join(format!("{invariant}-schedule-{}.toml", s.index));
        let header = format!(
            "# auvsim explore: a minimal reproducer of `{invariant}` (schedule {} of seed {}, shrunk in {runs} runs).\n\
             # Replay: ./run.sh run {}  (through the co-sim; add --transport inproc for in process),\n\
             # or check every invariant: ./run.sh explore --replay {}\n",
            s.index,
            args.seed,
            path.display(),
            path.display()
        );
        write_atomic(&path, format!("{header}{}", schedule::to_toml(base, &min)).as_bytes())
            .map_err(|e| self.unwritten(e))?;
        Ok(Finding {
            invariant,
            schedule: s.index,
            violations: v.to_vec(),
            faults: s.faults.iter().map(schedule::describe).collect(),
            minimal_faults: min.faults.iter().map(schedule::describe).collect(),
            minimal_episodes: min.episodes,
            minimal_violations,
            shrink_runs: runs,
            reproducer: path.display().to_string(),
            also: Vec::new(),
        })
    }

    /// `explore.json` and `explore.md`, a line for the user, and a failed
    /// run when any schedule broke an invariant.
    fn write_report(&self, report: &Report) -> Result<(), Failure> {
        let dir = self.dir;
        write_atomic(&dir.join("explore.json"), &serde_json::to_vec_pretty(report).expect("plain data"))
            .map_err(|e| self.unwritten(e))?;
        let md = markdown(report);
        write_atomic(&dir.join("explore.md"), md.as_bytes()).map_err(|e| self.unwritten(e))?;
        if !self.args.quiet {
            println!(
                "explore {}: {} schedules (seed {}), {} through the co-sim, {:.1} s; {} failing, {} finding(s); report {}",
                auvsim_core::shown::escaped(&report.scenario),
                report.schedules_run,
                report.seed,
                report.cosim_runs,
                report.wall_s,
                report.failures,
                report.findings.len(),
                dir.join("explore.md").display()
            );
        } else {
            println!("{}", dir.display());
        }
        if report.failures > 0 {
            return Err(failed(format!(
                "{} of {} schedules broke an invariant ({}); reproducers in {}",
                report.failures,
                report.schedules_run,
                report.findings.iter().map(|f| f.invariant.name()).collect::<Vec<_>>().join(", "),
                dir.join("reproducers").display()
            )));
        }
        Ok(())
    }
}

/// The explorer's progress: a bar over `limit` schedules, a spinner when
/// only the wall budget ends the search.
fn progress_bar(quiet: bool, limit: u64) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else if limit == u64::MAX {
        ProgressBar::new_spinner()
    } else {
        ProgressBar::new(limit)
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} explore {pos}/{len} schedules [{bar:30}] {per_sec} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// The name a fault is counted under in the report (one of
/// [`schedule::KINDS`]; outages and drops by their mode and target).
fn kind_name(f: &auvsim_core::scenario::FaultFile) -> &'static str {
    schedule::KINDS
        .iter()
        .find(|n| {
            let n = **n;
            n == f.kind
                || (n == "outage-wait" && f.kind() == Some(FaultKind::Outage) && f.mode.as_deref() == Some("wait"))
                || (n == "outage-fail" && f.kind() == Some(FaultKind::Outage) && f.mode.as_deref() == Some("fail"))
                || (n == "drop-wifi" && f.kind() == Some(FaultKind::Drop) && f.target == "wifi")
                || (n == "drop-satellite" && f.kind() == Some(FaultKind::Drop) && f.target == "satellite")
        })
        .copied()
        .unwrap_or("other")
}

fn markdown(r: &Report) -> String {
    let mut s = format!(
        "# auvsim explore: {}\n\nSeed {}; {} schedules run in process ({:.0} schedules/s), {} of them also through \
         the iceoryx2 co-sim; {:.1} s wall. Fault times are drawn in [1 s, 1.1 × {:.0} s] (the fault-free run's \
         latest team completion).\n\n",
        r.scenario, r.seed, r.schedules_run, r.schedules_per_s_inproc, r.cosim_runs, r.wall_s, r.horizon_s
    );
    s.push_str("## Invariants checked\n\n| invariant | what |\n|---|---|\n");
    for (n, w) in &r.invariants {
        s.push_str(&format!("| `{n}` | {w} |\n"));
    }
    s.push_str("\n## Faults drawn\n\n| kind | faults |\n|---|---|\n");
    for (k, n) in &r.kinds {
        s.push_str(&format!("| {k} | {n} |\n"));
    }
    s.push_str(&format!("\n## Findings\n\n{} failing schedule(s).\n", r.failures));
    if r.findings.is_empty() {
        s.push_str("\nNo invariant was broken.\n");
    }
    for f in &r.findings {
        s.push_str(&format!("\n### `{}` (schedule {})\n\n", f.invariant, f.schedule));
        for v in &f.violations {
            s.push_str(&format!("- {}: {}\n", v.invariant, v.detail));
        }
        s.push_str(&format!("\nFaults: {}\n\n", f.faults.join("; ")));
        s.push_str(&format!(
            "Minimal ({} episode(s), {} shrinking runs): {}\n\n",
            f.minimal_episodes,
            f.shrink_runs,
            if f.minimal_faults.is_empty() { "no fault".to_string() } else { f.minimal_faults.join("; ") }
        ));
        for v in &f.minimal_violations {
            s.push_str(&format!("- {}: {}\n", v.invariant, v.detail));
            if let Some((n, a, b)) = &v.first_diverging_line {
                s.push_str(&format!("  - first diverging trace line {n}:\n    - ours:   `{a}`\n    - theirs: `{b}`\n"));
            }
        }
        s.push_str(&format!("\nReproducer: `{}` (`./run.sh run {}`)\n", f.reproducer, f.reproducer));
        if !f.also.is_empty() {
            s.push_str(&format!("\nAlso failing this invariant: schedules {:?}\n", f.also));
        }
    }
    s
}

/// `auvsim explore --replay FILE`: every invariant of one scenario file.
fn replay(file: &Path, args: &ExploreArgs) -> Result<(), Failure> {
    let mut s = load(Some(file), args.allow_federates)?;
    s.trace = true;
    let schedule = Schedule {
        index: 0,
        episodes: s.episodes(),
        continue_on_loss: s.on_vehicle_loss == auvsim_core::scenario::OnVehicleLoss::Continue,
        faults: s.fault_files.clone(),
    };
    let (base_line, _) = baseline(&s, s.episodes())?;
    let exe = std::env::current_exe().map_err(|e| failed(format!("own binary: {e}")))?;
    let work = tempfile::tempdir().map_err(|e| failed(e.to_string()))?;
    let cosim = (!args.no_cosim).then_some((exe.as_path(), work.path()));
    let (v, _) = check_all(&s, &schedule, &base_line, cosim, args.round_timeout_ms);
    if let Some(stop) = crate::signals::received() {
        // Its co-sim was stopped too (`check::wait_passing_stops`): no verdict.
        return Err(Failure { code: stop.exit_code(), message: format!("{}: {}", file.display(), stop.describe()) });
    }
    if v.is_empty() {
        println!("{}: every invariant holds", file.display());
        return Ok(());
    }
    for x in &v {
        println!("{}: {}", x.invariant, x.detail);
        if let Some((n, a, b)) = &x.first_diverging_line {
            println!("  first diverging trace line {n}:\n    ours:   {a}\n    theirs: {b}");
        }
    }
    Err(failed(format!("{}: {} invariant(s) broken", file.display(), v.len())))
}
