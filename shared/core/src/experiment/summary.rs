//! One row per cell: the statistics the paper's figures show.

use crate::campaign::CellLabel;
use crate::results::EpisodeRecord;
use serde::{Deserialize, Serialize};

/// The header of every experiment's `summary.csv`.
pub const HEADER: [&str; 12] = [
    "experiment",
    "param",
    "value",
    "param2",
    "value2",
    "policy",
    "runs",
    "mean_s",
    "sd_s",
    "sat_calls_mean",
    "wifi_links_mean",
    "replans_mean",
];

/// One row of `summary.csv`: one cell's episodes summed up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// The cell's place in the grid.
    pub label: CellLabel,
    /// Episodes summed up.
    pub runs: u32,
    /// Mean team completion time, s.
    pub mean_s: f64,
    /// Sample standard deviation (n − 1) of team completion time.
    pub sd_s: f64,
    /// Mean satellite sessions per episode.
    pub sat_calls_mean: f64,
    /// Mean wifi links per episode.
    pub wifi_links_mean: f64,
    /// Mean Algorithm 1 invocations per episode.
    pub replans_mean: f64,
}

impl SummaryRow {
    /// The row of one cell from its episodes.
    pub fn of(label: &CellLabel, episodes: &[EpisodeRecord]) -> SummaryRow {
        let n = episodes.len() as f64;
        let mean = |f: &dyn Fn(&EpisodeRecord) -> f64| episodes.iter().map(f).sum::<f64>() / n.max(1.0);
        let mean_s = mean(&|r| r.team_completion_s());
        let var = if episodes.len() > 1 {
            episodes.iter().map(|r| (r.team_completion_s() - mean_s).powi(2)).sum::<f64>() / (n - 1.0)
        } else {
            0.0
        };
        SummaryRow {
            label: label.clone(),
            runs: episodes.len() as u32,
            mean_s,
            sd_s: var.sqrt(),
            sat_calls_mean: mean(&|r| r.sat.calls as f64),
            wifi_links_mean: mean(&|r| r.wifi.links as f64),
            replans_mean: mean(&|r| r.replans() as f64),
        }
    }

    /// The row's fields, in the order of [`HEADER`].
    pub(crate) fn fields(&self) -> Vec<String> {
        // The label columns as in episodes.csv, without the cell index.
        let mut f: Vec<String> = crate::results::cell_fields(0, &self.label).split_off(1);
        f.extend([
            self.runs.to_string(),
            format!("{:.3}", self.mean_s),
            format!("{:.3}", self.sd_s),
            format!("{:.4}", self.sat_calls_mean),
            format!("{:.4}", self.wifi_links_mean),
            format!("{:.4}", self.replans_mean),
        ]);
        f
    }
}

/// `summary.csv` as bytes, rows in the order given.
pub fn csv(rows: &[SummaryRow]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(HEADER).expect("in memory");
    for r in rows {
        w.write_record(r.fields()).expect("in memory");
    }
    w.into_inner().expect("in memory")
}
