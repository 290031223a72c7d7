//! `auvsim show DIR --episode N`: the mission map of one episode of a
//! finished run or experiment, drawn from its `tracks.csv` (the map itself
//! is `mission::draw_map`).

use crate::failed;
use crate::mission::draw_map;
use crate::{bad_input, Failure};
use auvsim_core::campaign::Campaign;
use auvsim_core::tracks;
use std::path::{Path, PathBuf};

/// `auvsim show`'s arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct ShowArgs {
    /// A run's out folder (or an experiment folder run with --tracks).
    pub dir: PathBuf,
    /// The episode to draw (default 0).
    #[arg(long, default_value_t = 0)]
    pub episode: u32,
    /// The experiment cell (default 0; a plain run has only cell 0).
    #[arg(long, default_value_t = 0)]
    pub cell: u32,
    /// Where to write the map (default: the run's folder).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The campaign a folder ran: a plain run's `scenario.toml`, or an
/// experiment's `experiment.json`.
fn folder_campaign(dir: &Path) -> Result<Campaign, Failure> {
    let refuse = |why: String| bad_input(format!("show {}: {why}", dir.display()));
    if dir.join("experiment.json").exists() {
        return crate::experiment::stored_campaign(dir).map_err(|e| refuse(e.message));
    }
    let path = dir.join("scenario.toml");
    if !path.exists() {
        return Err(refuse("no scenario.toml: not the folder of a run".into()));
    }
    let s = auvsim_core::scenario::Scenario::load(&path).map_err(|e| refuse(e.0))?;
    Ok(Campaign::single(std::sync::Arc::new(s)))
}

/// `auvsim show DIR --episode N`: draws that episode's mission map.
pub fn show(args: &ShowArgs) -> Result<(PathBuf, PathBuf), Failure> {
    let dir = &args.dir;
    let refuse = |why: String| bad_input(format!("show {}: {why}", dir.display()));
    if !dir.is_dir() {
        return Err(refuse("no such folder".into()));
    }
    let campaign = folder_campaign(dir)?;
    let (cell, episode) = (args.cell, args.episode);
    let Some(c) = campaign.cells.get(cell as usize) else {
        return Err(refuse(format!("--cell {cell}: out of range (the run has {} cell(s))", campaign.cells.len())));
    };
    if episode >= c.runs() {
        let of = if campaign.cells.len() > 1 { format!(" in cell {cell}") } else { String::new() };
        return Err(refuse(format!(
            "--episode {episode}: out of range (the run has {} episode(s){of}, 0 to {})",
            c.runs(),
            c.runs() - 1
        )));
    }
    let path = dir.join("tracks.csv");
    let text = match auvsim_core::input::read_text(&path, auvsim_core::input::TRACKS) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(refuse(
                "no tracks.csv: the run was made without the trace (`--no-trace`, `[run] trace = false`, or an experiment without --tracks)"
                    .into(),
            ))
        }
        Err(e) => return Err(failed(format!("show: cannot read {}: {e}", path.display()))),
    };
    let points = tracks::read_csv_episode(&text, cell, episode).map_err(|e| refuse(format!("tracks.csv {e}")))?;
    if points.is_empty() {
        let traced: Vec<(u32, u32)> = tracks::csv_episodes(&text).into_iter().filter(|k| k.0 == cell).collect();
        let which = match (traced.first(), traced.last()) {
            (Some(a), Some(b)) => format!("the traced episodes are {} to {}", a.1, b.1),
            _ => "no episode of it is traced".into(),
        };
        return Err(refuse(format!("--episode {episode}: not traced ({which}; see [run] trace_episodes)")));
    }
    let out = args.out.clone().unwrap_or_else(|| dir.clone());
    // Made if missing, as `run --out` makes its folder.
    if let Err(e) = std::fs::create_dir_all(&out) {
        return Err(bad_input(format!("--out {}: cannot create the folder: {e}", out.display())));
    }
    draw_map(&out, &campaign, cell, episode, &points).map_err(|e| failed(format!("show: cannot draw the map: {e:#}")))
}
