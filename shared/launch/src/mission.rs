//! What a traced run shows of its missions: `tracks.csv`, the mission map of
//! an episode (`map-episode-N.png` / `.svg`, `auvsim show`) and the replay
//! page (`replay.html`). The data comes from the model core
//! (`auvsim_core::tracks`); this module only writes and draws it.

use crate::files::AtomicWriter;
use auvsim_core::campaign::{Campaign, CellLabel};
use auvsim_core::federate::TraceEvent;
use auvsim_core::tracks::{self, PlannedMission, TrackPoint};
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The mission map's named drawing bounds (`auvsim_plots::mission_map`).
pub use auvsim_plots::mission_map::{MAX_DRAWN, MAX_LABELS, MAX_STRIP_INTERVALS};

/// Episodes in one replay page (the first ones traced, in campaign order):
/// about 20 KB each for Table I, so a page stays a few MB at most.
pub const REPLAY_MAX_EPISODES: usize = 200;

/// Track points and trace lines of one episode in the page at most (a
/// Table I episode has about 100 of each): a failed episode that ran to
/// `run.max_sim_time_s` has hundreds of thousands, and the page shows its
/// beginning. tracks.csv and trace.jsonl keep them all.
pub const REPLAY_MAX_EPISODE_ITEMS: usize = 20_000;

/// Track points in the whole page at most (about 100 bytes each): episodes
/// after the one that reaches it are left out, as after [`REPLAY_MAX_EPISODES`].
pub const REPLAY_MAX_POINTS: usize = 400_000;

/// The page, with `__TITLE__` and `__REPLAY_DATA__` to fill in.
const REPLAY_TEMPLATE: &str = include_str!("replay.html");

/// A writer that hashes what passes through it.
struct Hashing<W: Write> {
    inner: W,
    hasher: Sha256,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hasher.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Writes `tracks.csv` (merged points, streamed, atomically) and returns its SHA-256.
pub fn write_tracks(dir: &Path, points: &[TrackPoint]) -> std::io::Result<String> {
    let mut w = Hashing { inner: AtomicWriter::create(&dir.join("tracks.csv"))?, hasher: Sha256::new() };
    tracks::write_csv(points, &mut w)?;
    let hash = hex::encode(w.hasher.finalize());
    w.inner.commit()?;
    Ok(hash)
}

/// A cell's label in one line (empty for a plain run).
pub fn cell_title(l: &CellLabel) -> String {
    let mut parts = Vec::new();
    if let Some(v) = l.value {
        parts.push(format!("{} = {v}", l.param));
    }
    if let Some(v) = l.value2 {
        parts.push(format!("{} = {v}", l.param2));
    }
    if !l.policy.is_empty() {
        parts.push(l.policy.clone());
    }
    let rest = parts.join(", ");
    match (l.experiment.is_empty(), rest.is_empty()) {
        (true, _) => rest,
        (false, true) => l.experiment.clone(),
        (false, false) => format!("{} {rest}", l.experiment),
    }
}

/// The map's file stem: `map-episode-N`, with the cell for a campaign of many.
pub fn map_stem(campaign: &Campaign, cell: u32, episode: u32) -> String {
    if campaign.cells.len() == 1 {
        format!("map-episode-{episode}")
    } else {
        format!("map-cell-{cell}-episode-{episode}")
    }
}

/// Draws the mission map of one episode into `out_dir`; returns the PNG and SVG paths.
pub fn draw_map(
    out_dir: &Path,
    campaign: &Campaign,
    cell: u32,
    episode: u32,
    points: &[TrackPoint],
) -> anyhow::Result<(PathBuf, PathBuf)> {
    let c = campaign.cell(cell);
    let plan = PlannedMission::of(&c.scenario);
    let label = cell_title(&c.label);
    let title = if label.is_empty() {
        format!("Mission map: {}, episode {episode} (seed {})", c.scenario.name, c.scenario.seed)
    } else {
        format!("Mission map: {label}, episode {episode}")
    };
    let stem = map_stem(campaign, cell, episode);
    let (png, svg) = (out_dir.join(format!("{stem}.png")), out_dir.join(format!("{stem}.svg")));
    auvsim_plots::mission_map::render(
        &auvsim_plots::mission_map::MissionMap { title, plan: &plan, points },
        &png,
        &svg,
    )?;
    Ok((png, svg))
}

/// The points of one episode out of merged points.
pub fn episode_points(points: &[TrackPoint], cell: u32, episode: u32) -> &[TrackPoint] {
    let from = points.partition_point(|p| (p.cell, p.episode) < (cell, episode));
    let to = points.partition_point(|p| (p.cell, p.episode) <= (cell, episode));
    &points[from..to]
}

/// One point in the page: [auv, t_us, micro, event, activity, mode, x, y,
/// to_x, to_y, dx, dy, partner, until_us].
type PagePoint = (
    u16,
    i64,
    u32,
    &'static str,
    &'static str,
    &'static str,
    f64,
    f64,
    Option<f64>,
    Option<f64>,
    Option<f64>,
    Option<f64>,
    String,
    Option<i64>,
);

/// One trace line in the page: [t_us, micro, federate, event, detail].
type PageLine<'a> = (i64, u32, String, &'a str, &'a str);

#[derive(Serialize)]
struct PageCell {
    cell: u32,
    label: String,
    wifi_range_km: f64,
    /// (vehicle, [[x, y, submerged leg]]).
    paths: Vec<(u16, Vec<tracks::Waypoint>)>,
    /// (id, members, [x, y]).
    rendezvous: Vec<(u32, Vec<u16>, (f64, f64))>,
}

#[derive(Serialize)]
struct PageEpisode<'a> {
    cell: u32,
    episode: u32,
    end_us: i64,
    points: Vec<PagePoint>,
    trace: Vec<PageLine<'a>>,
}

#[derive(Serialize)]
struct PageData<'a> {
    title: String,
    note: String,
    cells: Vec<PageCell>,
    episodes: Vec<PageEpisode<'a>>,
    /// Served by `--live`: the page fetches its episodes from `/events`.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    live: bool,
}

/// Writes `replay.html`: one self-contained page (inline script, style and
/// data; nothing from the network) over the first [`REPLAY_MAX_EPISODES`]
/// traced episodes. `points` and `trace` are merged.
pub fn write_replay(
    dir: &Path,
    campaign: &Campaign,
    title: &str,
    points: &[TrackPoint],
    trace: &[TraceEvent],
) -> std::io::Result<()> {
    let html = replay_page(campaign, title, points, trace);
    crate::files::write_atomic(&dir.join("replay.html"), html.as_bytes())
}

/// The page's text (see [`write_replay`]).
pub fn replay_page(campaign: &Campaign, title: &str, points: &[TrackPoint], trace: &[TraceEvent]) -> String {
    let mut keys: Vec<(u32, u32)> = Vec::new();
    for p in points {
        if keys.last() != Some(&(p.cell, p.episode)) {
            keys.push((p.cell, p.episode));
        }
    }
    let total = keys.len();
    keys.truncate(REPLAY_MAX_EPISODES);
    // The page's whole budget of points, episode by episode.
    let mut budget = REPLAY_MAX_POINTS;
    let kept = keys
        .iter()
        .take_while(|&&(cell, episode)| {
            let n = episode_points(points, cell, episode).len().min(REPLAY_MAX_EPISODE_ITEMS);
            let fits = n <= budget;
            budget = budget.saturating_sub(n);
            fits
        })
        .count();
    keys.truncate(kept.max(1));
    let wanted: BTreeSet<(u32, u32)> = keys.iter().copied().collect();
    let mut lines: BTreeMap<(u32, u32), Vec<PageLine>> = BTreeMap::new();
    let mut cut = 0usize;
    for e in trace.iter().filter(|e| wanted.contains(&(e.cell, e.episode))) {
        let episode = lines.entry((e.cell, e.episode)).or_default();
        if episode.len() == REPLAY_MAX_EPISODE_ITEMS {
            continue;
        }
        episode.push((e.t_us, e.micro, e.fed.to_string(), e.event.as_str(), e.detail.as_str()));
    }
    let cells_used: BTreeSet<u32> = keys.iter().map(|k| k.0).collect();
    // Cells without an episode in the page carry no geometry.
    let cells = campaign.cells.iter().map(|c| page_cell(c, cells_used.contains(&c.index))).collect();
    let episodes = keys
        .iter()
        .map(|&(cell, episode)| {
            let all = episode_points(points, cell, episode);
            let pts = &all[..all.len().min(REPLAY_MAX_EPISODE_ITEMS)];
            if pts.len() < all.len() {
                cut += 1;
            }
            PageEpisode {
                cell,
                episode,
                end_us: pts.iter().map(|p| p.t_us).max().unwrap_or(0),
                points: pts.iter().map(page_point).collect(),
                trace: lines.remove(&(cell, episode)).unwrap_or_default(),
            }
        })
        .collect();
    let mut note = if total > keys.len() {
        format!(
            "This page holds the first {} of the run's {total} traced episodes; tracks.csv has them all.",
            keys.len()
        )
    } else {
        format!("{total} traced episode(s). Generated by auvsim; the data are those of tracks.csv and trace.jsonl.")
    };
    if cut > 0 {
        note.push_str(&format!(
            " {cut} episode(s) are cut after their first {REPLAY_MAX_EPISODE_ITEMS} track points and trace lines; tracks.csv and trace.jsonl have them all."
        ));
    }
    let data = PageData { title: title.to_string(), note, cells, episodes, live: false };
    fill_template(title, &data)
}

/// A cell as the page knows it: its label, and its planned geometry if `drawn`.
fn page_cell(c: &auvsim_core::campaign::Cell, drawn: bool) -> PageCell {
    let plan = if drawn { PlannedMission::of(&c.scenario) } else { PlannedMission::default() };
    PageCell {
        cell: c.index,
        label: cell_title(&c.label),
        wifi_range_km: c.scenario.params.wifi_range,
        paths: plan.paths,
        rendezvous: plan.rendezvous,
    }
}

fn fill_template(title: &str, data: &PageData) -> String {
    let json = serde_json::to_string(data).expect("plain data");
    // Nothing in the data can end the script element or open a tag.
    let json = json.replace('<', "\\u003c");
    REPLAY_TEMPLATE.replacen("__TITLE__", &html_escape(title), 1).replacen("__REPLAY_DATA__", &json, 1)
}

/// The page `--live` serves: every cell's geometry and no episode; the
/// page fetches the episodes from the launcher as the run makes them.
pub fn live_page(campaign: &Campaign, title: &str, note: &str) -> String {
    let cells = campaign.cells.iter().map(|c| page_cell(c, true)).collect();
    let data = PageData { title: title.to_string(), note: note.to_string(), cells, episodes: Vec::new(), live: true };
    fill_template(title, &data)
}

fn page_point(p: &TrackPoint) -> PagePoint {
    let t = &p.track;
    (
        t.auv,
        p.t_us,
        p.micro,
        t.event.name(),
        t.activity.name(),
        t.mode.name(),
        t.x,
        t.y,
        t.to.map(|v| v[0]),
        t.to.map(|v| v[1]),
        t.displaced.map(|v| v[0]),
        t.displaced.map(|v| v[1]),
        p.partners().to_string(),
        t.until_us,
    )
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
