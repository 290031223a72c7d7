//! A campaign: the cells a launch runs, each a scenario and a number of runs.
//!
//! A plain run is a campaign of one cell; a paper experiment is a grid of
//! cells. The co-sim keeps many episodes of a campaign in flight at once, so
//! every process knows every cell (`campaign.json` in the run folder) and
//! builds the federate of a cell when an episode of it begins.

use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// What a cell is in its experiment's grid (empty for a plain run).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CellLabel {
    /// The experiment's id (its paper section, e.g. `V-B`).
    pub experiment: String,
    /// The parameter varied along the grid's first axis.
    pub param: String,
    /// Its value in this cell.
    pub value: Option<f64>,
    /// The parameter varied along the second axis (empty if none).
    pub param2: String,
    /// Its value in this cell.
    pub value2: Option<f64>,
    /// The policy column: a policy's name, or `predicted` or `learned`.
    pub policy: String,
}

/// One cell: a scenario run `runs` times (episodes `0..runs`).
#[derive(Clone, Debug)]
pub struct Cell {
    /// Position in the campaign, from 0.
    pub index: u32,
    /// Where it sits in its experiment's grid.
    pub label: CellLabel,
    /// The scenario every episode of the cell runs.
    pub scenario: Arc<Scenario>,
}

impl Cell {
    /// Episodes of this cell (the scenario's `episodes`).
    pub fn runs(&self) -> u32 {
        self.scenario.episodes()
    }
}

/// The file of a run folder that holds its campaign (every process reads it).
pub const FILE: &str = "campaign.json";

/// The cells a launch runs, in order.
#[derive(Clone, Debug, Default)]
pub struct Campaign {
    /// The cells, each at its `index`.
    pub cells: Vec<Cell>,
}

/// The file form: each cell's scenario as self-contained TOML.
#[derive(Serialize, Deserialize)]
struct CellFile {
    index: u32,
    label: CellLabel,
    scenario: String,
}

impl Campaign {
    /// A plain run of one scenario.
    pub fn single(scenario: Arc<Scenario>) -> Campaign {
        Campaign { cells: vec![Cell { index: 0, label: CellLabel::default(), scenario }] }
    }

    /// Episodes over all cells.
    pub fn episodes(&self) -> u64 {
        self.cells.iter().map(|c| c.runs() as u64).sum()
    }

    /// Every cell's episodes in campaign order (the order episodes are
    /// started), as ranges: nothing here grows with the number of episodes.
    pub fn work(&self) -> Vec<(u32, std::ops::Range<u32>)> {
        self.cells.iter().map(|c| (c.index, 0..c.runs())).collect()
    }

    /// The largest team over all cells (service sizes depend on it).
    pub fn max_auvs(&self) -> usize {
        self.cells.iter().map(|c| c.scenario.n_auvs()).max().unwrap_or(0)
    }

    /// The cell at `index`.
    pub fn cell(&self, index: u32) -> &Cell {
        &self.cells[index as usize]
    }

    /// Whether any cell traces.
    pub fn tracing(&self) -> bool {
        self.cells.iter().any(|c| c.scenario.trace)
    }

    /// Episodes traced over all cells (their trace and tracks are held in memory).
    pub fn traced_episodes(&self) -> u64 {
        self.cells.iter().map(|c| c.scenario.traced_episodes() as u64).sum()
    }

    /// The file form (`campaign.json`, which every process reads); the
    /// launcher writes it (the core writes no files).
    pub fn to_json(&self) -> Vec<u8> {
        let cells: Vec<CellFile> = self
            .cells
            .iter()
            .map(|c| CellFile { index: c.index, label: c.label.clone(), scenario: c.scenario.to_toml() })
            .collect();
        serde_json::to_vec(&cells).expect("plain data")
    }

    /// Reads `campaign.json`.
    pub fn load(path: &Path) -> Result<Campaign, CampaignError> {
        let bytes = crate::input::read(path, crate::input::CAMPAIGN).map_err(CampaignError::Read)?;
        let cells: Vec<CellFile> = serde_json::from_slice(&bytes).map_err(CampaignError::Json)?;
        let mut out = Vec::with_capacity(cells.len());
        for (k, c) in cells.into_iter().enumerate() {
            if c.index as usize != k {
                return Err(CampaignError::OutOfOrder { at: k, index: c.index });
            }
            let scenario = Scenario::from_toml(&c.scenario, Path::new("."))
                .map_err(|e| CampaignError::Cell { cell: k, why: e.0 })?;
            out.push(Cell { index: c.index, label: c.label, scenario: Arc::new(scenario) });
        }
        Ok(Campaign { cells: out })
    }
}

/// Why a `campaign.json` cannot be loaded.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The file could not be read.
    #[error("{0}")]
    Read(std::io::Error),
    /// The file is not a campaign's JSON.
    #[error("not a campaign: {0}")]
    Json(serde_json::Error),
    /// A cell's index is not its position.
    #[error("campaign cells out of order: cell {at} has index {index}")]
    OutOfOrder {
        /// The position, from 0.
        at: usize,
        /// The index the cell holds.
        index: u32,
    },
    /// A cell's scenario does not parse.
    #[error("campaign cell {cell}: {why}")]
    Cell {
        /// The cell's position, from 0.
        cell: usize,
        /// What the scenario parser said.
        why: String,
    },
}
