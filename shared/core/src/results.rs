//! Results: the per-episode record, and the files of a run's out folder
//! (`episodes.csv`, `trace.jsonl`, `summary.json`).

use crate::campaign::{Campaign, CellLabel};
use crate::federate::TraceEvent;
use crate::policy::PolicyKind;
use crate::stats::{AuvStats, FedStats, PlannerStats, SatelliteStats, WifiStats};
use crate::time::us_to_secs;
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::io::Write;

/// One episode, as one row of `episodes.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct EpisodeRecord {
    /// The campaign cell (0 for a plain run).
    pub cell: u32,
    /// The episode within its cell.
    pub episode: u32,
    /// The scenario's seed (the same for every episode of the cell).
    pub seed: u64,
    /// Team plan completion time: the latest END over all AUVs, µs (0 if none reached END).
    pub team_completion_us: i64,
    /// The satellite's statistics.
    pub sat: SatelliteStats,
    /// The wifi channel's statistics.
    pub wifi: WifiStats,
    /// The central planner's statistics.
    pub planner: PlannerStats,
    /// Each AUV's statistics, AUV i at index i-1 (a lost AUV's: `lost` only).
    pub auvs: Vec<AuvStats>,
}

impl EpisodeRecord {
    /// Combines the statistics every federate reported for one episode.
    pub fn from_stats(cell: u32, episode: u32, seed: u64, n_auvs: usize, stats: &[FedStats]) -> EpisodeRecord {
        let mut r = EpisodeRecord {
            cell,
            episode,
            seed,
            team_completion_us: 0,
            sat: SatelliteStats::default(),
            wifi: WifiStats::default(),
            planner: PlannerStats::default(),
            // An AUV that reported nothing was lost (fault plan).
            auvs: vec![AuvStats { lost: true, ..AuvStats::default() }; n_auvs],
        };
        for s in stats {
            match s {
                FedStats::Auv { id, stats } => r.auvs[*id as usize - 1] = stats.clone(),
                FedStats::Wifi(w) => r.wifi = w.clone(),
                FedStats::Satellite(sat) => r.sat = sat.clone(),
                FedStats::Planner(p) => r.planner = p.clone(),
                FedStats::Ocean(_) | FedStats::Idle => {}
            }
        }
        // Team plan completion time: the latest END over all AUVs.
        r.team_completion_us = r.auvs.iter().filter_map(|a| a.completion_us).max().unwrap_or(0);
        r
    }

    /// Team plan completion time, s.
    pub fn team_completion_s(&self) -> f64 {
        us_to_secs(self.team_completion_us)
    }

    /// Algorithm 1 invocations over the team.
    pub fn replans(&self) -> u32 {
        self.auvs.iter().map(|a| a.replans).sum()
    }

    /// AUVs lost to the fault plan.
    pub fn lost_auvs(&self) -> u32 {
        self.auvs.iter().filter(|a| a.lost).count() as u32
    }

    /// Runs of policy `kind` over the team.
    pub fn policy_runs(&self, kind: PolicyKind) -> u32 {
        self.auvs.iter().map(|a| a.policy_runs[kind.index()]).sum()
    }

    /// The columns of `episodes.csv` for a team of `n_auvs` AUVs.
    pub(crate) fn csv_header(n_auvs: usize) -> Vec<String> {
        let mut h: Vec<String> = [
            "episode",
            "seed",
            "team_completion_s",
            "sat_calls",
            "sat_seconds",
            "wifi_links",
            "wifi_attempts",
            "replans",
            "lost_auvs",
        ]
        .map(String::from)
        .to_vec();
        h.extend(PolicyKind::ALL.iter().map(|p| format!("runs_{}", p.name())));
        for i in 1..=n_auvs {
            h.push(format!("auv{i}_completion_s"));
            h.push(format!("auv{i}_surfaced_km"));
            h.push(format!("auv{i}_submerged_km"));
        }
        h
    }

    /// The row's fields as strings, in the order of the `episodes.csv` columns.
    pub fn csv_row(&self) -> Vec<String> {
        let mut row = Vec::new();
        self.csv_fields(&mut String::new(), &mut |f| row.push(f.to_string()));
        row
    }

    /// The row's fields, one call of `field` each, formatted in `buf` (one
    /// buffer for the whole file: `episodes.csv` allocates nothing per field).
    pub fn csv_fields(&self, buf: &mut String, field: &mut dyn FnMut(&str)) {
        use std::fmt::Write as _;
        let mut put = |buf: &mut String, args: std::fmt::Arguments| {
            buf.clear();
            buf.write_fmt(args).expect("in memory");
            field(buf);
        };
        put(buf, format_args!("{}", self.episode));
        put(buf, format_args!("{}", self.seed));
        put(buf, format_args!("{:.6}", self.team_completion_s()));
        put(buf, format_args!("{}", self.sat.calls));
        put(buf, format_args!("{:.6}", us_to_secs(self.sat.busy_us)));
        put(buf, format_args!("{}", self.wifi.links));
        put(buf, format_args!("{}", self.wifi.attempts));
        put(buf, format_args!("{}", self.replans()));
        put(buf, format_args!("{}", self.lost_auvs()));
        for p in PolicyKind::ALL.iter() {
            put(buf, format_args!("{}", self.policy_runs(*p)));
        }
        for a in &self.auvs {
            match a.completion_us {
                Some(t) => put(buf, format_args!("{:.6}", us_to_secs(t))),
                None => put(buf, format_args!("")),
            }
            put(buf, format_args!("{:.9}", a.surfaced_km));
            put(buf, format_args!("{:.9}", a.submerged_km));
        }
    }
}

/// Columns naming an experiment cell, in front of the episode columns.
pub const CELL_COLUMNS: [&str; 7] = ["cell", "experiment", "param", "value", "param2", "value2", "policy"];

/// A cell's label as CSV fields.
pub fn cell_fields(index: u32, l: &CellLabel) -> Vec<String> {
    let num = |v: Option<f64>| v.map(|v| format!("{v}")).unwrap_or_default();
    vec![
        index.to_string(),
        l.experiment.clone(),
        l.param.clone(),
        num(l.value),
        l.param2.clone(),
        num(l.value2),
        l.policy.clone(),
    ]
}

/// `episodes.csv` as bytes; with `cells`, each row starts with its cell's label.
pub fn episodes_csv<'a>(
    records: impl IntoIterator<Item = &'a EpisodeRecord>,
    n_auvs: usize,
    cells: Option<&Campaign>,
) -> Vec<u8> {
    let mut out = episodes_csv_header(n_auvs, cells.is_some());
    out.extend(episodes_csv_rows(records, cells));
    out
}

/// The header line of `episodes.csv` ([`episodes_csv`]).
pub fn episodes_csv_header(n_auvs: usize, with_cells: bool) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = Vec::new();
    if with_cells {
        header.extend(CELL_COLUMNS.map(String::from));
    }
    header.extend(EpisodeRecord::csv_header(n_auvs));
    w.write_record(header).expect("in memory");
    w.into_inner().expect("in memory")
}

/// The rows of `episodes.csv` for `records`, without the header: a row's
/// bytes depend on its record alone, so rows made in parallel parts and
/// joined in order are the file [`episodes_csv`] makes.
pub fn episodes_csv_rows<'a>(
    records: impl IntoIterator<Item = &'a EpisodeRecord>,
    cells: Option<&Campaign>,
) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    // A cell's label fields, made once per run of rows of that cell.
    let mut label: Option<(u32, Vec<String>)> = None;
    let mut buf = String::new();
    let mut failed = None;
    for r in records {
        if let Some(c) = cells {
            if label.as_ref().is_none_or(|(cell, _)| *cell != r.cell) {
                label = Some((r.cell, cell_fields(r.cell, &c.cell(r.cell).label)));
            }
            for f in &label.as_ref().expect("just made").1 {
                w.write_field(f).expect("in memory");
            }
        }
        r.csv_fields(&mut buf, &mut |f| {
            if let Err(e) = w.write_field(f) {
                failed.get_or_insert(e);
            }
        });
        // An empty record ends the row.
        w.write_record(None::<&[u8]>).expect("in memory");
    }
    assert!(failed.is_none(), "writing to memory cannot fail");
    w.into_inner().expect("in memory")
}

/// One trace line, human-readable JSON.
#[derive(Serialize)]
struct TraceLine<'a> {
    cell: u32,
    episode: u32,
    t_s: f64,
    t_us: i64,
    micro: u32,
    federate: String,
    event: &'a str,
    detail: &'a str,
}

/// Sorts traces from all federates into one causal order.
pub fn merge_trace(events: &mut [TraceEvent]) {
    events.sort_by_key(|e| e.order_key());
}

/// Writes `trace.jsonl` (already merged) and returns its SHA-256.
pub fn write_trace(events: &[TraceEvent], mut w: impl Write) -> std::io::Result<String> {
    let mut hasher = Sha256::new();
    for e in events {
        let line = serde_json::to_string(&TraceLine {
            cell: e.cell,
            episode: e.episode,
            t_s: us_to_secs(e.t_us),
            t_us: e.t_us,
            micro: e.micro,
            federate: e.fed.to_string(),
            event: &e.event,
            detail: &e.detail,
        })
        .expect("plain data");
        hasher.update(line.as_bytes());
        hasher.update(b"\n");
        w.write_all(line.as_bytes())?;
        w.write_all(b"\n")?;
    }
    Ok(hex::encode(hasher.finalize()))
}

/// SHA-256 of `bytes`, lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex::encode(Sha256::digest(bytes))
}
