//! What a run produces, whatever the transport: its episodes, trace,
//! counters, learned tables and what the transport measured.

use crate::federate::TraceEvent;
use crate::ids::FedId;
use crate::results::EpisodeRecord;
use std::collections::BTreeMap;

/// Counters every transport keeps the same way.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Traffic {
    /// Grants of a simulated instant, summed over episodes (independent of
    /// the transport and of how many episodes are in flight).
    pub instants_granted: u64,
    /// Clock rounds actually made (one round serves every episode in flight).
    pub clock_rounds: u64,
    /// Messages per service: `inbox/<federate>` (messages received), `grant`
    /// (grant entries) and `done` (reports).
    pub messages: BTreeMap<String, u64>,
}

impl Traffic {
    /// Adds `n` messages to `service`'s count.
    pub fn count(&mut self, service: &str, n: u64) {
        // No allocation for a service already counted (the clock counts every round).
        match self.messages.get_mut(service) {
            Some(v) => *v += n,
            None => {
                self.messages.insert(service.to_string(), n);
            }
        }
    }

    /// Adds another process's counters to these.
    pub fn add(&mut self, other: &Traffic) {
        self.instants_granted += other.instants_granted;
        self.clock_rounds += other.clock_rounds;
        for (k, v) in &other.messages {
            self.count(k, *v);
        }
    }
}

/// Everything a run produces, whatever the transport.
#[derive(Debug, Default)]
pub struct RunOutput {
    /// One record per finished episode.
    pub episodes: Vec<EpisodeRecord>,
    /// Trace events of the traced episodes.
    pub trace: Vec<TraceEvent>,
    /// Vehicle track points of the traced episodes (`tracks.csv`).
    pub tracks: Vec<crate::tracks::TrackPoint>,
    /// Counters every transport keeps the same way.
    pub traffic: Traffic,
    /// The learned tables of cells with `learned` costs (empty otherwise).
    pub learned: crate::learning::LearnedFile,
    /// Wall time, as the transport measured it (never part of a result).
    pub measured: crate::timing::Measured,
}

impl RunOutput {
    /// The last step of every run's output, whatever the transport and
    /// whatever the command (`run`, `experiment`, `recover`, `explore`):
    /// the trace event and track point of every vehicle lost in a traced
    /// episode (`loss.rs`). A killed vehicle's own records die with its
    /// process, so they are written here, once, from what both transports
    /// agree on; a run without losses is left as it is. Call it once, with
    /// the campaign the output was made from (cell indices as in `episodes`).
    pub fn record_losses(&mut self, campaign: &crate::campaign::Campaign) {
        let scenario_of = |cell: u32| campaign.cells.get(cell as usize).map(|c| c.scenario.clone());
        crate::loss::record(&scenario_of, &self.episodes, &mut self.trace, &mut self.tracks);
    }
}

/// Name of a federate's inbox service.
pub fn inbox_service(id: FedId) -> String {
    format!("inbox/{id}")
}
