//! `auvsim experiment` and `auvsim merge`: the paper's experiments through the
//! co-sim (or in process), with per-cell results kept on disk as they finish,
//! so an interrupted run resumes and shards merge into exactly the unsharded
//! result.
//!
//! An experiment folder holds `experiment.json` (what was asked), `cells/`
//! (one JSON per finished cell, with its episodes), and once every cell of the
//! run is done: `summary.csv`, `episodes.csv`, the figure (PNG, SVG) and
//! `summary.json`.

use crate::args::ExecArgs;
use crate::engine::execute;
use crate::failed;
use crate::failure::{bad_input, Failure};
use crate::files::{lock_out_dir, lock_prefix, write_atomic, FolderLock, LOCK_FILE};
use auvsim_core::campaign::{Campaign, CellLabel};
use auvsim_core::experiment::summary::{self, SummaryRow};
use auvsim_core::experiment::{all_in, Experiment};
use auvsim_core::results::EpisodeRecord;
use auvsim_plots::{render, Figure, Series};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// `I/N`: this run does the cells whose index is I modulo N.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// I, in `0..count`.
    pub index: u32,
    /// N, the number of shards.
    pub count: u32,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s.split_once('/').ok_or("expected I/N, e.g. 0/4")?;
        let (index, count): (u32, u32) =
            (i.trim().parse().map_err(|_| "I must be a number")?, n.trim().parse().map_err(|_| "N must be a number")?);
        if count == 0 || index >= count {
            return Err(format!("shard {index}/{count}: need 0 <= I < N"));
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// Whether this shard runs cell `cell`.
    pub fn takes(&self, cell: u32) -> bool {
        cell % self.count == self.index
    }
}

/// The arguments of `auvsim experiment`.
#[derive(clap::Args, Debug, Clone)]
pub struct ExperimentArgs {
    /// An experiment file (configs/experiments/*.toml), or `all`.
    pub config: String,
    /// Runs per cell (default: the paper's, from the file).
    #[arg(long)]
    pub runs: Option<u32>,
    /// Seed (default: the file's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Out folder (default: a fresh folder under runs/); with `all`, one subfolder per experiment.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run only the cells whose index is I modulo N (merge the shards with `auvsim merge`).
    #[arg(long)]
    pub shard: Option<Shard>,
    /// Continue the interrupted run in --out, keeping its finished cells.
    #[arg(long)]
    pub resume: bool,
    /// Trace the first N episodes of every cell and write tracks.csv and
    /// replay.html into the experiment folder (off by default: results are the same).
    #[arg(long, value_name = "N")]
    pub tracks: Option<u32>,
    /// How to execute the cells' campaigns.
    #[command(flatten)]
    pub exec: ExecArgs,
    /// Print no progress and no summary.
    #[arg(long)]
    pub quiet: bool,
}

/// What an experiment folder was asked to do (`experiment.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Request {
    /// The experiment file's name without extension (e.g. `fig4-satellite-cost`).
    pub name: String,
    /// The paper's section it reproduces (e.g. `V-B`).
    pub id: String,
    /// Runs (episodes) per cell.
    pub runs: u32,
    /// The run seed.
    pub seed: u64,
    /// Cells of the whole experiment (all shards).
    pub cells: u32,
    /// The shard this folder runs (none: every cell).
    pub shard: Option<Shard>,
    /// The experiment file's content, so a merge can check shards agree.
    pub config: String,
    /// The folder the experiment's files are found in (absolute), so a
    /// merge or `show` rebuilds the campaign from the files the run used.
    #[serde(default)]
    pub dir: Option<String>,
    /// SHA-256 of every other file the results depend on (plan files,
    /// tables, grids; [`Experiment::input_files`]), by the name the
    /// experiment gives it: `--resume` and `merge` refuse a file that changed.
    #[serde(default)]
    pub inputs: BTreeMap<String, String>,
    /// The outside programs the cells ran with (`--federate`, `[federates]`):
    /// a resume or merge with others would mix their numbers.
    #[serde(default)]
    pub federates: BTreeMap<String, String>,
}

/// The fingerprints of `exp`'s input files, read now.
fn fingerprints(exp: &Experiment) -> Result<BTreeMap<String, String>, Failure> {
    let mut out = BTreeMap::new();
    for name in exp.input_files().map_err(|e| bad_input(e.to_string()))? {
        let path = exp.dir.join(&name);
        // Plan files, tables and grids: the largest of them is a learned table.
        let bytes = auvsim_core::input::read(&path, auvsim_core::input::LEARNED)
            .map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
        out.insert(name, auvsim_core::results::sha256_hex(&bytes));
    }
    Ok(out)
}

/// Refuses (naming the file) when an input of `exp` differs from the
/// fingerprints `recorded` when the run in `out` began.
fn check_inputs(exp: &Experiment, recorded: &BTreeMap<String, String>, what: &str, out: &Path) -> Result<(), Failure> {
    let now = fingerprints(exp)?;
    for (name, hash) in &now {
        if recorded.get(name) != Some(hash) {
            return Err(bad_input(format!(
                "{what}: {} changed since the run in {} began (its content differs from the one the finished cells were made with); start a new run",
                exp.dir.join(name).display(),
                out.display()
            )));
        }
    }
    if let Some(name) = recorded.keys().find(|k| !now.contains_key(*k)) {
        return Err(bad_input(format!(
            "{what}: the run in {} used {name}, which the experiment no longer names",
            out.display()
        )));
    }
    Ok(())
}

/// The experiment folder's absolute path, as recorded in `experiment.json`.
fn absolute_dir(dir: &Path) -> String {
    std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf()).to_string_lossy().into_owned()
}

/// Where the files of a stored run are: its recorded folder, else configs/experiments.
fn stored_dir(request: &Request) -> PathBuf {
    request.dir.as_ref().map(PathBuf::from).filter(|d| d.is_dir()).unwrap_or_else(experiments_dir)
}

/// One finished cell on disk.
#[derive(Serialize, Deserialize)]
struct CellResult {
    index: u32,
    label: CellLabel,
    episodes: Vec<EpisodeRecord>,
    /// SHA-256 of the file's JSON without this field ([`cell_bytes`]): an
    /// edited number no longer matches it. Empty in memory.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    sha256: String,
}

/// The bytes of a cell file: the cell's JSON, then its checksum as the last field.
fn cell_bytes(c: &CellResult) -> Vec<u8> {
    debug_assert!(c.sha256.is_empty());
    let mut bytes = serde_json::to_vec(c).expect("plain data");
    let sum = auvsim_core::results::sha256_hex(&bytes);
    bytes.pop(); // the closing brace
    bytes.extend_from_slice(format!(",\"sha256\":\"{sum}\"}}").as_bytes());
    bytes
}

/// Checks a cell read from `path` against its checksum (and clears it).
fn verify_cell(c: &mut CellResult, path: &Path) -> Result<(), String> {
    let recorded = std::mem::take(&mut c.sha256);
    if recorded.is_empty() {
        return Err(format!(
            "{}: no checksum (not written by this auvsim); delete it to run that cell again",
            path.display()
        ));
    }
    if auvsim_core::results::sha256_hex(&serde_json::to_vec(&*c).expect("plain data")) != recorded {
        return Err(format!(
            "{}: the content does not match its checksum (the file was edited); delete it to run that cell again",
            path.display()
        ));
    }
    Ok(())
}

/// `summary.json` of an experiment folder.
#[derive(Serialize)]
struct ExperimentSummary<'a> {
    complete: bool,
    experiment: &'a str,
    figure: &'a str,
    cells: usize,
    episodes: usize,
    runs_per_cell: u32,
    seed: u64,
    shard: Option<Shard>,
    transport: Option<String>,
    in_flight: Option<usize>,
    threads: Option<usize>,
    wall_time_s: Option<f64>,
    episodes_per_s: Option<f64>,
    summary_csv_hash: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    learning: Option<LearningSummary>,
}

/// What the learning experiment adds to `summary.json` (docs/LEARNING.md).
#[derive(Serialize)]
struct LearningSummary {
    /// Episodes per cell before the reported means start.
    warmup: u32,
    /// Per policy row, the mean over all points of the cells' means.
    overall_mean_s: BTreeMap<String, f64>,
    /// Points where `learned` is within 5 % of the best fixed policy, and all points.
    learned_within_5pct: usize,
    points: usize,
    learned_max_regret_pct: f64,
    /// Whether `learned`'s overall mean is below every fixed policy's.
    learned_beats_every_fixed_overall: bool,
}

/// The configs folder: `configs/experiments` under the working directory, or in the source tree.
fn experiments_dir() -> PathBuf {
    let local = PathBuf::from("configs/experiments");
    if local.is_dir() {
        local
    } else {
        PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/experiments"))
    }
}

/// The experiments `args` asks for and their campaigns (with `--runs`,
/// `--seed`, `--tracks`), and whether they go into one subfolder each
/// (`all`): everything refusable about them is refused here, before any
/// folder exists.
fn prepare(args: &ExperimentArgs) -> Result<(Vec<Experiment>, Vec<Campaign>, bool), Failure> {
    if let Some(0) = args.runs {
        return Err(bad_input("--runs: must be at least 1"));
    }
    if let Some(0) = args.tracks {
        return Err(bad_input("--tracks: must be at least 1 (episodes traced per cell)"));
    }
    if args.tracks.is_some() && args.resume {
        return Err(bad_input(
            "--tracks cannot be combined with --resume: the cells finished before would have no tracks",
        ));
    }
    let (files, nested) = if args.config == "all" {
        (all_in(&experiments_dir()).map_err(|e| bad_input(e.to_string()))?, true)
    } else {
        (vec![PathBuf::from(&args.config)], false)
    };
    let experiments: Vec<Experiment> =
        files.iter().map(|f| Experiment::load(f)).collect::<Result<_, _>>().map_err(|e| bad_input(e.to_string()))?;
    super::check_exec(&args.exec)?;
    // The files' own runs were checked when they were loaded: a refusal here is
    // the --runs override's (e.g. a fault in an episode the cells no longer have).
    let mut campaigns: Vec<Campaign> =
        experiments.iter().map(|e| e.campaign(args.runs, args.seed)).collect::<Result<_, _>>().map_err(
            |e| match args.runs {
                Some(r) => bad_input(format!("--runs {r}: {e}")),
                None => bad_input(e.to_string()),
            },
        )?;
    if let Some(n) = args.tracks {
        for c in &mut campaigns {
            trace_first(c, n);
        }
    }
    for c in &campaigns {
        super::check_campaign(c, &args.exec)?;
    }
    Ok((experiments, campaigns, nested))
}

/// What `auvsim experiment` with `args` would run, refused as it would be
/// (without creating anything): each experiment's name and number of
/// cells, and whether each has its own subfolder (`all`). `auvsim slurm`
/// checks a job's command with it before submitting.
pub fn plan(args: &ExperimentArgs) -> Result<(Vec<(String, u32)>, bool), Failure> {
    let (experiments, campaigns, nested) = prepare(args)?;
    let cells = experiments.iter().zip(&campaigns).map(|(e, c)| (e.name.clone(), c.cells.len() as u32)).collect();
    Ok((cells, nested))
}

/// Whether the experiment folder `dir` holds every cell its shard asks for
/// (all cells when unsharded): the test `merge` applies to a shard. `Ok(false)`
/// when it has no `experiment.json` yet; an error names a broken file.
pub fn folder_complete(dir: &Path) -> Result<bool, String> {
    if !dir.join("experiment.json").exists() {
        return Ok(false);
    }
    let request = read_request(dir).map_err(|f| f.message)?;
    let full = stored_campaign(dir).map_err(|f| f.message)?;
    let cells = load_cells(dir, &full)?;
    Ok((0..request.cells).filter(|i| request.shard.is_none_or(|s| s.takes(*i))).all(|i| cells.contains_key(&i)))
}

/// `auvsim experiment`: runs one experiment (or `all`), writing each cell as
/// it finishes and the outputs once every cell of the run is done.
pub fn run(args: &ExperimentArgs, interrupted: &Arc<AtomicBool>) -> Result<(), Failure> {
    // Everything refusable is refused before the out folder exists.
    let (experiments, campaigns, nested) = prepare(args)?;
    let root = args.out.clone().unwrap_or_else(|| {
        let stamp =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
        PathBuf::from(format!("runs/experiment-{}-{stamp}", if nested { "all" } else { &experiments[0].name }))
    });
    // Held until every experiment is done.
    let _prefix_lock = args.exec.cosim_prefix().map(lock_prefix).transpose()?;
    let _root_lock = lock_new_or_own(&root)?;
    for (exp, full) in experiments.iter().zip(campaigns) {
        let dir = if nested { root.join(&exp.name) } else { root.clone() };
        // With `all`, each subfolder is locked too (against a run given it as --out).
        let _dir_lock = if nested { Some(lock_new_or_own(&dir)?) } else { None };
        run_one(exp, full, &dir, args, interrupted)?;
    }
    if !args.quiet && nested {
        println!("all experiments written under {}", root.display());
    }
    Ok(())
}

/// Traces the first `n` episodes of every cell (`--tracks`); nothing else changes.
fn trace_first(c: &mut Campaign, n: u32) {
    for cell in &mut c.cells {
        let s = Arc::make_mut(&mut cell.scenario);
        s.trace = true;
        s.trace_episodes = Some(n);
    }
}

/// Creates the out folder `dir` if need be and locks it.
fn lock_new_or_own(dir: &Path) -> Result<FolderLock, Failure> {
    std::fs::create_dir_all(dir)
        .map_err(|e| bad_input(format!("--out {}: cannot create the folder: {e}", dir.display())))?;
    lock_out_dir(dir, "--out").map_err(bad_input)
}

/// The finished cells of an experiment folder. A cell file that cannot be read,
/// is not a finished cell of `full`, or sits under another cell's name is an
/// error naming it (temporary files of an interrupted write are skipped).
fn load_cells(dir: &Path, full: &Campaign) -> Result<BTreeMap<u32, CellResult>, String> {
    let mut cells = BTreeMap::new();
    let folder = dir.join("cells");
    let entries = match std::fs::read_dir(&folder) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(cells),
        Err(e) => return Err(format!("{}: {e}", folder.display())),
    };
    let mut paths = Vec::new();
    for e in entries {
        paths.push(e.map_err(|e| format!("{}: {e}", folder.display()))?.path());
    }
    paths.sort();
    for path in paths {
        if path.extension().is_none_or(|x| x != "json") {
            continue;
        }
        let bytes = auvsim_core::input::read(&path, auvsim_core::input::CELL)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let mut c: CellResult = serde_json::from_slice(&bytes)
            .map_err(|e| format!("{}: not a cell result ({e}); delete it to run that cell again", path.display()))?;
        let named = path.file_stem().and_then(|s| s.to_str()).and_then(|s| s.parse::<u32>().ok());
        if named != Some(c.index) {
            return Err(format!("{}: holds cell {}, not the cell of its name", path.display(), c.index));
        }
        verify_cell(&mut c, &path)?;
        let Some(cell) = full.cells.get(c.index as usize) else {
            return Err(format!(
                "{}: cell {} is not in this experiment ({} cells)",
                path.display(),
                c.index,
                full.cells.len()
            ));
        };
        if c.episodes.len() != cell.runs() as usize {
            return Err(format!(
                "{}: {} episodes, but a finished cell has {}",
                path.display(),
                c.episodes.len(),
                cell.runs()
            ));
        }
        cells.insert(c.index, c);
    }
    Ok(cells)
}

/// One attempt at an experiment in `dir`: the folder claimed (or resumed),
/// the cells not yet done run, every complete cell kept, the outputs written.
fn run_one(
    exp: &Experiment,
    full: Campaign,
    dir: &Path,
    args: &ExperimentArgs,
    interrupted: &Arc<AtomicBool>,
) -> Result<(), Failure> {
    let request = Request {
        name: exp.name.clone(),
        id: exp.file.id.clone(),
        runs: args.runs.unwrap_or(exp.file.runs),
        seed: args.seed.unwrap_or(exp.file.seed),
        cells: full.cells.len() as u32,
        shard: args.shard,
        config: toml::to_string(&exp.file).unwrap_or_default(),
        dir: Some(absolute_dir(&exp.dir)),
        inputs: fingerprints(exp)?,
        federates: super::external_federates(&full, &args.exec)?,
    };
    let done = claim_folder(exp, &full, dir, args, &request)?;
    // The cells still to run, re-indexed for this attempt.
    let todo: Vec<u32> = full
        .cells
        .iter()
        .map(|c| c.index)
        .filter(|i| args.shard.is_none_or(|s| s.takes(*i)) && !done.contains_key(i))
        .collect();
    let work = dir.join("work");
    let _ = std::fs::remove_dir_all(&work);
    let (mut written, executed) = match todo.is_empty() {
        true => (BTreeMap::new(), None),
        false => {
            let attempt = Attempt { exp, full: &full, dir, args, todo: &todo };
            let (written, meta) = attempt.run(request.runs, done.len(), interrupted)?;
            (written, Some(meta))
        }
    };
    let _ = std::fs::remove_dir_all(&work);
    // What `cells/` holds now: the cells found there at the start and those
    // this attempt wrote.
    let mut cells = done;
    cells.append(&mut written);
    let s = write_outputs(exp, &full, dir, cells.into_values().collect(), args.shard, executed.as_ref())?;
    if !args.quiet {
        println!("{}", auvsim_core::shown::escaped(&s));
        if let (Some(n), Some(_)) = (args.tracks, &executed) {
            println!(
                "  tracks of the first {n} episode(s) of every cell → {}/{{tracks.csv,replay.html}} (maps: auvsim show {} --cell C --episode N)",
                dir.display(),
                dir.display()
            );
        }
    }
    Ok(())
}

/// The out folder for `request`: a new one gets `experiment.json`; one that
/// holds a run is resumed only with `--resume` and the same experiment,
/// inputs and settings. Returns the cells already finished there.
fn claim_folder(
    exp: &Experiment,
    full: &Campaign,
    dir: &Path,
    args: &ExperimentArgs,
    request: &Request,
) -> Result<BTreeMap<u32, CellResult>, Failure> {
    let request_path = dir.join("experiment.json");
    if !request_path.exists() {
        std::fs::create_dir_all(dir.join("cells"))
            .map_err(|e| failed(format!("cannot create {}: {e}", dir.display())))?;
        write_atomic(&request_path, &serde_json::to_vec_pretty(request).expect("plain data"))
            .map_err(|e| failed(e.to_string()))?;
        return Ok(BTreeMap::new());
    }
    let before: Request = serde_json::from_slice(
        &auvsim_core::input::read(&request_path, auvsim_core::input::EXPERIMENT)
            .map_err(|e| failed(format!("{}: {e}", request_path.display())))?,
    )
    .map_err(|e| failed(format!("{}: {e}", request_path.display())))?;
    if !args.resume {
        return Err(bad_input(format!(
            "--out {}: the folder already holds a run of {}; add --resume to continue it, or choose another folder",
            dir.display(),
            before.name
        )));
    }
    if before.config != request.config {
        return Err(bad_input(format!(
            "--resume: {} was started from another version of the experiment file {} (its content differs)",
            dir.display(),
            exp.name
        )));
    }
    check_inputs(exp, &before.inputs, "--resume", dir)?;
    if before != *request {
        return Err(bad_input(format!(
            "--resume: {} was started with other settings (experiment, runs, seed, shard or outside federates differ)",
            dir.display()
        )));
    }
    load_cells(dir, full).map_err(|e| bad_input(format!("--resume: {e}")))
}

/// The cells of one attempt that were not done yet (`todo`, by their index
/// in the full campaign).
struct Attempt<'a> {
    exp: &'a Experiment,
    full: &'a Campaign,
    dir: &'a Path,
    args: &'a ExperimentArgs,
    todo: &'a [u32],
}

impl Attempt<'_> {
    /// Runs the cells in `work/`, writes the timing, every complete cell
    /// (whatever happened) and the tracks; a failure says how to resume.
    /// Returns the cells written and what ran them.
    fn run(
        &self,
        runs: u32,
        already_done: usize,
        interrupted: &Arc<AtomicBool>,
    ) -> Result<(BTreeMap<u32, CellResult>, crate::output::RunMeta), Failure> {
        let (exp, full, dir, args, todo) = (self.exp, self.full, self.dir, self.args, self.todo);
        let mut sub = Campaign::default();
        for (k, orig) in todo.iter().enumerate() {
            let mut cell = full.cell(*orig).clone();
            cell.index = k as u32;
            sub.cells.push(cell);
        }
        let sub = Arc::new(sub);
        let work = dir.join("work");
        std::fs::create_dir_all(&work).map_err(|e| failed(e.to_string()))?;
        if !args.quiet {
            eprintln!(
                "{} ({}): {} cells × {} runs{}",
                auvsim_core::shown::escaped(&exp.file.id),
                auvsim_core::shown::escaped(&exp.name),
                sub.cells.len(),
                runs,
                if already_done == 0 { String::new() } else { format!(" ({already_done} cells already done)") }
            );
        }
        let mut ran = execute(&sub, &work, &args.exec, args.quiet, interrupted)?;
        // Where this attempt's wall time went (docs/TIMING.md); never a result.
        let timing = super::output::timing_report(&ran.output, &ran.meta);
        write_atomic(&dir.join("timing.json"), &crate::stamp::json(&timing)).map_err(|e| failed(e.to_string()))?;
        if let Err(e) = auvsim_plots::timing_plot::render(&timing, &dir.join("timing.png"), &dir.join("timing.svg")) {
            eprintln!("warning: cannot draw timing.png: {e:#}");
        }
        // Keep every complete cell, whatever happened.
        let mut by_cell: BTreeMap<u32, Vec<EpisodeRecord>> = BTreeMap::new();
        for mut r in std::mem::take(&mut ran.output.episodes) {
            let orig = todo[r.cell as usize];
            r.cell = orig;
            by_cell.entry(orig).or_default().push(r);
        }
        let mut written: BTreeMap<u32, CellResult> = BTreeMap::new();
        for (orig, episodes) in by_cell {
            if episodes.len() as u32 == full.cell(orig).runs() {
                written.insert(
                    orig,
                    CellResult { index: orig, label: full.cell(orig).label.clone(), episodes, sha256: String::new() },
                );
            }
        }
        write_cells(dir, &written).map_err(|e| failed(e.to_string()))?;
        if ran.failure.is_none() && args.tracks.is_some() {
            write_tracks(dir, full, todo, ran.output.tracks, ran.output.trace)?;
        }
        if let Some(f) = &ran.failure {
            return Err(self.resumable(f));
        }
        Ok((written, ran.meta))
    }

    /// The attempt's failure, with what is kept and the command that resumes it.
    fn resumable(&self, f: &Failure) -> Failure {
        let (full, dir, args) = (self.full, self.dir, self.args);
        let finished = match load_cells(dir, full) {
            Ok(cells) => cells.len(),
            Err(e) => return failed(e),
        };
        let share = full.cells.iter().filter(|c| args.shard.is_none_or(|s| s.takes(c.index))).count();
        let resume = format!(
            "./run.sh experiment {} --out {} --resume{}{}{}",
            args.config,
            dir.display(),
            args.runs.map(|r| format!(" --runs {r}")).unwrap_or_default(),
            args.seed.map(|s| format!(" --seed {s}")).unwrap_or_default(),
            args.shard.map(|s| format!(" --shard {}/{}", s.index, s.count)).unwrap_or_default()
        );
        Failure {
            code: f.code,
            message: format!(
                "{}; {finished} of {share} cells are kept in {}; resume with: {resume}",
                f.message,
                dir.display()
            ),
        }
    }
}

/// Writes `cells/NNNNN.json` of every cell in `cells`, serialized in parallel
/// and synced as one batch ([`crate::files::write_atomic_all`]).
fn write_cells(dir: &Path, cells: &BTreeMap<u32, CellResult>) -> std::io::Result<()> {
    use rayon::prelude::*;
    let files = cells
        .par_iter()
        .map(|(index, c)| (dir.join("cells").join(format!("{index:05}.json")), cell_bytes(c)))
        .collect();
    crate::files::write_atomic_all(files)
}

/// `--tracks`: `tracks.csv` and `replay.html` of the cells this launch ran
/// (`todo[k]` is the original index of the run's cell k).
fn write_tracks(
    dir: &Path,
    full: &Campaign,
    todo: &[u32],
    mut tracks: Vec<auvsim_core::tracks::TrackPoint>,
    mut trace: Vec<auvsim_core::federate::TraceEvent>,
) -> Result<(), Failure> {
    let io = |e: std::io::Error| failed(format!("cannot write to {}: {e}", dir.display()));
    for p in &mut tracks {
        p.cell = todo[p.cell as usize];
    }
    for e in &mut trace {
        e.cell = todo[e.cell as usize];
    }
    auvsim_core::tracks::merge_tracks(&mut tracks);
    auvsim_core::results::merge_trace(&mut trace);
    crate::mission::write_tracks(dir, &tracks).map_err(io)?;
    let title = full.cells.first().map(|c| c.label.experiment.clone()).unwrap_or_default();
    crate::mission::write_replay(dir, full, &title, &tracks, &trace).map_err(io)
}

/// Writes summary.csv, episodes.csv, the figure and summary.json from cell results.
fn write_outputs(
    exp: &Experiment,
    full: &Campaign,
    dir: &Path,
    cells: Vec<CellResult>,
    shard: Option<Shard>,
    meta: Option<&super::output::RunMeta>,
) -> Result<String, Failure> {
    let io = |e: std::io::Error| failed(format!("cannot write to {}: {e}", dir.display()));
    let mut cells = cells;
    for c in &mut cells {
        c.episodes.sort_by_key(|e| e.episode);
    }
    let runs = full.cells.first().map(|c| c.runs()).unwrap_or(0);
    let (rows, learning) = if exp.file.grids.is_empty() {
        (cells.iter().map(|c| SummaryRow::of(&c.label, &c.episodes)).collect::<Vec<_>>(), None)
    } else {
        // A smaller --runs than the file's warm-up keeps a third for the warm-up.
        let warmup = if exp.file.warmup < runs { exp.file.warmup } else { runs / 3 };
        let (rows, summary) = learning_outputs(exp, dir, &cells, warmup)?;
        (rows, Some(summary))
    };
    let summary_csv = summary::csv(&rows);
    write_atomic(&dir.join("summary.csv"), &summary_csv).map_err(io)?;
    let stem = exp.name.clone();
    // The figure is drawn while the rows of episodes.csv are made, a part
    // per cell, in parallel: the same bytes as one pass.
    let (drawn, rows_csv) = rayon::join(
        || match learning {
            None => render(&figure(exp, &rows), &dir.join(format!("{stem}.png")), &dir.join(format!("{stem}.svg")))
                .map_err(|e| failed(format!("cannot draw {stem}: {e:#}"))),
            Some(_) => Ok(()),
        },
        || {
            use rayon::prelude::*;
            let parts: Vec<Vec<u8>> =
                cells.par_iter().map(|c| auvsim_core::results::episodes_csv_rows(&c.episodes, Some(full))).collect();
            let mut csv = auvsim_core::results::episodes_csv_header(full.max_auvs(), true);
            parts.iter().for_each(|p| csv.extend_from_slice(p));
            csv
        },
    );
    drawn?;
    write_atomic(&dir.join("episodes.csv"), &rows_csv).map_err(io)?;
    let episodes: usize = cells.iter().map(|c| c.episodes.len()).sum();
    let summary = ExperimentSummary {
        complete: true,
        experiment: &exp.file.id,
        figure: &exp.file.figure,
        cells: rows.len(),
        episodes,
        runs_per_cell: runs,
        seed: full.cells.first().map(|c| c.scenario.seed).unwrap_or(0),
        shard,
        transport: meta.map(|m| m.transport.clone()),
        in_flight: meta.and_then(|m| m.in_flight),
        threads: meta.and_then(|m| m.threads),
        wall_time_s: meta.map(|m| m.wall_time_s),
        episodes_per_s: meta.map(|m| episodes as f64 / m.wall_time_s),
        summary_csv_hash: auvsim_core::results::sha256_hex(&summary_csv),
        learning,
    };
    write_atomic(&dir.join("summary.json"), &crate::stamp::json(&summary)).map_err(io)?;
    let files = if exp.file.grids.is_empty() {
        format!("{stem}.png,{stem}.svg")
    } else {
        "regret.csv,learning-*.png,learning-curves.png".to_string()
    };
    Ok(format!(
        "{} ({}): {} cells, {} episodes{} → {}/{{summary.csv,episodes.csv,{files}}}",
        exp.file.id,
        exp.file.figure,
        cells.len(),
        episodes,
        meta.map(|m| format!(
            ", {:.1} s wall ({:.0} episodes/s, {})",
            m.wall_time_s,
            episodes as f64 / m.wall_time_s,
            m.transport
        ))
        .unwrap_or_default(),
        dir.display()
    ))
}

/// The learning experiment's files besides summary.csv: regret.csv, one
/// figure per grid with the learned and predicted lines, and the learning
/// curves. Returns the summary rows and what summary.json adds.
fn learning_outputs(
    exp: &Experiment,
    dir: &Path,
    cells: &[CellResult],
    warmup: u32,
) -> Result<(Vec<SummaryRow>, LearningSummary), Failure> {
    use auvsim_core::experiment::learning as l;
    let io = |e: std::io::Error| failed(format!("cannot write to {}: {e}", dir.display()));
    let view: Vec<l::CellEpisodes> =
        cells.iter().map(|c| l::CellEpisodes { label: &c.label, episodes: &c.episodes }).collect();
    let rows = l::rows(&view, warmup);
    let regrets = l::regret(&rows, &view);
    write_atomic(&dir.join("regret.csv"), &l::regret_csv(&regrets)).map_err(io)?;
    for g in &exp.file.grids {
        let sub = Experiment::load(&exp.dir.join(g)).map_err(|e| bad_input(e.to_string()))?;
        let mine: Vec<SummaryRow> = rows.iter().filter(|r| r.label.experiment == sub.file.id).cloned().collect();
        let mut fig = figure(&sub, &mine);
        fig.title = format!("{} with learned costs (episodes {warmup}..)", sub.file.id);
        let stem = format!("learning-{}", sub.file.id);
        render(&fig, &dir.join(format!("{stem}.png")), &dir.join(format!("{stem}.svg")))
            .map_err(|e| failed(format!("cannot draw {stem}: {e:#}")))?;
    }
    let curves = l::curves(&view, &regrets, 20);
    let fig = Figure {
        title: "Learning curves: learned / best fixed policy, same episodes (moving mean of 20)".into(),
        x_label: "episodes seen in the cell".into(),
        y_label: "team completion time / best fixed policy's".into(),
        series: curves
            .into_iter()
            .map(|(exp, pts)| Series { label: exp, points: pts.into_iter().map(|(x, y)| (x, y, 0.0)).collect() })
            .collect(),
        ..Default::default()
    };
    render(&fig, &dir.join("learning-curves.png"), &dir.join("learning-curves.svg"))
        .map_err(|e| failed(format!("cannot draw the learning curves: {e:#}")))?;
    let overall_mean_s = l::overall(&rows);
    let learned: Vec<f64> = regrets.iter().filter_map(|r| r.regret_pct.get("learned").copied()).collect();
    let best_fixed_overall =
        overall_mean_s.iter().filter(|(k, _)| l::is_fixed(k)).map(|(_, v)| *v).fold(f64::INFINITY, f64::min);
    let summary = LearningSummary {
        warmup,
        learned_within_5pct: learned.iter().filter(|r| **r <= 5.0).count(),
        points: regrets.len(),
        learned_max_regret_pct: learned.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        learned_beats_every_fixed_overall: overall_mean_s.get("learned").is_some_and(|v| *v < best_fixed_overall),
        overall_mean_s,
    };
    Ok((rows, summary))
}

/// The paper-style figure: x = the first varied parameter; one line per
/// policy, or per value of the second parameter (V-D).
fn figure(exp: &Experiment, rows: &[SummaryRow]) -> Figure {
    let f = &exp.file;
    let mut series: Vec<Series> = Vec::new();
    let mut push = |label: String, x: f64, r: &SummaryRow| match series.iter_mut().find(|s| s.label == label) {
        Some(s) => s.points.push((x, r.mean_s, r.sd_s)),
        None => series.push(Series { label, points: vec![(x, r.mean_s, r.sd_s)] }),
    };
    for r in rows {
        let x = r.label.value.unwrap_or(0.0);
        let label = match (f.vary.get(1), r.label.value2) {
            (Some(v), Some(y)) => format!("{} = {y} {}", v.param, v.unit).trim_end().to_string(),
            _ => r.label.policy.clone(),
        };
        push(label, x, r);
    }
    for s in &mut series {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    Figure {
        title: f.title.clone(),
        x_label: f.vary[0].label.clone(),
        y_label: "team plan completion time (s)".into(),
        series,
        ..Default::default()
    }
}

/// The arguments of `auvsim merge`.
#[derive(clap::Args, Debug, Clone)]
pub struct MergeArgs {
    /// Shard out folders (each an experiment folder, or an `all` folder of them).
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Where the merged result goes.
    #[arg(long)]
    pub out: PathBuf,
}

/// `auvsim merge`: combines shards into exactly the unsharded outputs, in a
/// new or empty folder that is none of the shards, in none and holds none.
pub fn merge(args: &MergeArgs) -> Result<(), Failure> {
    check_merge_out(args)?;
    // experiment name -> the folders holding its shards
    let mut groups: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
    let mut nested = false;
    for d in &args.shards {
        if d.join("experiment.json").exists() {
            groups.entry(read_request(d)?.name).or_default().push(d.clone());
        } else {
            let entries = std::fs::read_dir(d).map_err(|e| bad_input(format!("{}: {e}", d.display())))?;
            let mut any = false;
            for e in entries.flatten() {
                if e.path().join("experiment.json").exists() {
                    groups.entry(read_request(&e.path())?.name).or_default().push(e.path());
                    any = true;
                    nested = true;
                }
            }
            if !any {
                return Err(bad_input(format!("{}: not an experiment folder (no experiment.json)", d.display())));
            }
        }
    }
    // Every group is checked before anything is written.
    let mut merged = Vec::new();
    for (name, dirs) in groups {
        let requests: Vec<Request> = dirs.iter().map(|d| read_request(d)).collect::<Result<_, _>>()?;
        let first = &requests[0];
        for (r, d) in requests.iter().zip(&dirs) {
            if (&r.id, r.runs, r.seed, r.cells, &r.config, &r.inputs, &r.federates)
                != (&first.id, first.runs, first.seed, first.cells, &first.config, &first.inputs, &first.federates)
            {
                return Err(bad_input(format!("{}: a shard of another run of {name} (settings differ)", d.display())));
            }
        }
        let file: auvsim_core::experiment::ExperimentFile =
            toml::from_str(&first.config).map_err(|e| failed(format!("{name}: stored config: {e}")))?;
        let exp = Experiment { file, dir: stored_dir(first), name: name.clone() };
        check_inputs(&exp, &first.inputs, "merge", &dirs[0])?;
        let full = exp.campaign(Some(first.runs), Some(first.seed)).map_err(|e| bad_input(e.to_string()))?;
        let mut cells: BTreeMap<u32, CellResult> = BTreeMap::new();
        for d in &dirs {
            for (i, c) in load_cells(d, &full).map_err(bad_input)? {
                if cells.insert(i, c).is_some() {
                    return Err(bad_input(format!("cell {i} of {name} is in more than one shard")));
                }
            }
        }
        let missing: Vec<u32> = (0..first.cells).filter(|i| !cells.contains_key(i)).collect();
        if !missing.is_empty() {
            return Err(bad_input(format!(
                "{name}: {} of {} cells missing (e.g. cell {}): not every shard is finished or given",
                missing.len(),
                first.cells,
                missing[0]
            )));
        }
        merged.push((exp, full, cells, Request { shard: None, ..first.clone() }));
    }
    let _lock = lock_new_or_own(&args.out)?;
    // Checked again under the lock: another merge may have written it meanwhile.
    check_merge_out(args)?;
    for (exp, full, cells, request) in merged {
        let out = if nested { args.out.join(&exp.name) } else { args.out.clone() };
        std::fs::create_dir_all(out.join("cells")).map_err(|e| failed(e.to_string()))?;
        write_atomic(&out.join("experiment.json"), &serde_json::to_vec_pretty(&request).expect("plain data"))
            .map_err(|e| failed(e.to_string()))?;
        for c in cells.values() {
            write_atomic(&out.join("cells").join(format!("{:05}.json", c.index)), &cell_bytes(c))
                .map_err(|e| failed(e.to_string()))?;
        }
        let written = write_outputs(&exp, &full, &out, cells.into_values().collect(), None, None)?;
        println!("{}", auvsim_core::shown::escaped(&written));
    }
    Ok(())
}

/// `merge --out` must be new or empty (but for its lock file), and neither
/// be, lie inside, nor contain a shard folder.
fn check_merge_out(args: &MergeArgs) -> Result<(), Failure> {
    let out = &args.out;
    let refuse = |why: String| {
        bad_input(format!("--out {}: {why}; merge writes only into a new or empty folder", out.display()))
    };
    let at = resolved(out);
    for shard in &args.shards {
        let s = resolved(shard);
        let relation = if at == s {
            "is"
        } else if at.starts_with(&s) {
            "is inside"
        } else if s.starts_with(&at) {
            "contains"
        } else {
            continue;
        };
        return Err(refuse(format!("{relation} the shard folder {}", shard.display())));
    }
    match std::fs::read_dir(out) {
        Ok(mut entries) => {
            if entries.any(|e| e.map_or(true, |e| e.file_name() != LOCK_FILE)) {
                return Err(refuse("the folder is not empty".into()));
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) if out.exists() => return Err(refuse(format!("cannot read it ({e})"))),
        Err(e) => return Err(refuse(e.to_string())),
    }
    Ok(())
}

/// `path` made absolute with symbolic links and `..` resolved, as far as it exists.
fn resolved(path: &Path) -> PathBuf {
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut rest = Vec::new();
    let mut base = abs.as_path();
    let real = loop {
        if let Ok(real) = base.canonicalize() {
            break real;
        }
        match (base.parent(), base.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                base = parent;
            }
            _ => break base.to_path_buf(),
        }
    };
    let mut out = real;
    for name in rest.into_iter().rev() {
        out.push(name);
    }
    // What does not exist yet can still say `..`.
    let mut clean = PathBuf::new();
    for c in out.components() {
        match c {
            std::path::Component::ParentDir => {
                clean.pop();
            }
            std::path::Component::CurDir => {}
            c => clean.push(c),
        }
    }
    clean
}

/// The whole campaign an experiment folder was asked to run, from its
/// `experiment.json` (cell indices as in `tracks.csv`).
pub fn stored_campaign(dir: &Path) -> Result<Campaign, Failure> {
    let request = read_request(dir)?;
    let file: auvsim_core::experiment::ExperimentFile = toml::from_str(&request.config)
        .map_err(|e| bad_input(format!("{}: stored config: {e}", dir.join("experiment.json").display())))?;
    let exp = Experiment { file, dir: stored_dir(&request), name: request.name.clone() };
    exp.campaign(Some(request.runs), Some(request.seed)).map_err(|e| bad_input(e.to_string()))
}

fn read_request(dir: &Path) -> Result<Request, Failure> {
    let p = dir.join("experiment.json");
    serde_json::from_slice(
        &auvsim_core::input::read(&p, auvsim_core::input::EXPERIMENT)
            .map_err(|e| bad_input(format!("{}: {e}", p.display())))?,
    )
    .map_err(|e| bad_input(format!("{}: {e}", p.display())))
}
