//! The in-process transport: the same federates and the same clock, driven in
//! one thread. Used for speed, for debugging, and as the reference the
//! iceoryx2 co-sim must match byte for byte.

use crate::clock::{ids_of, mask_of, TimeKeeper};
use crate::federate::{Federate, Outbox, TraceEvent};
use crate::federates;
use crate::ids::{FedId, Role};
use crate::msg::Envelope;
use crate::results::EpisodeRecord;
use crate::scenario::Scenario;
use crate::stats::FedStats;
use crate::time::Instant;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Counters every transport keeps the same way.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Traffic {
    /// Clock rounds (grants of a simulated instant).
    pub rounds: u64,
    /// Messages per service: `inbox/<federate>`, `grant`, `done`.
    pub messages: BTreeMap<String, u64>,
}

impl Traffic {
    pub fn count(&mut self, service: &str, n: u64) {
        *self.messages.entry(service.to_string()).or_default() += n;
    }
}

/// An episode that could not finish.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("episode {episode} passed the simulated time limit of {limit_s} s (at {at}) without finishing")]
    TimeLimit {
        episode: u32,
        limit_s: f64,
        at: Instant,
    },
}

/// Everything a run produces, whatever the transport.
#[derive(Debug, Default)]
pub struct RunOutput {
    pub episodes: Vec<EpisodeRecord>,
    pub trace: Vec<TraceEvent>,
    pub traffic: Traffic,
}

/// Name of a federate's inbox service.
pub fn inbox_service(id: FedId) -> String {
    format!("inbox/{id}")
}

/// Runs `episodes` of `scenario` in this thread; `on_episode` sees each record.
pub fn run(
    scenario: &Arc<Scenario>,
    episodes: std::ops::Range<u32>,
    mut on_episode: impl FnMut(&EpisodeRecord),
) -> Result<RunOutput, SimError> {
    let roles = Role::all(scenario.n_auvs());
    let mut feds: Vec<Box<dyn Federate>> = roles
        .iter()
        .map(|r| federates::build(*r, scenario.clone()))
        .collect();
    let mut outboxes: Vec<Outbox> = roles
        .iter()
        .map(|r| Outbox::new(r.id(), scenario.trace))
        .collect();
    let mut mailboxes: Vec<Vec<Envelope>> = vec![Vec::new(); roles.len()];
    let mut tk = TimeKeeper::new(roles.len());
    let mut out = RunOutput::default();
    let n = roles.len() as u64;
    for r in &roles {
        out.traffic.count(&inbox_service(r.id()), 0);
    }

    for episode in episodes {
        tk.reset();
        out.traffic.count("grant", n);
        out.traffic.count("done", n);
        for (k, f) in feds.iter_mut().enumerate() {
            let ob = &mut outboxes[k];
            ob.begin_episode(episode);
            f.begin_episode(episode, ob);
            let sent = deliver(ob, &mut mailboxes, &mut out);
            tk.report(FedId(k as u16), Instant::ZERO, f.next_event(), sent);
        }
        while let Some(grant) = tk.next_grant() {
            if grant.at.us > scenario.max_sim_time_us {
                return Err(SimError::TimeLimit {
                    episode,
                    limit_s: crate::time::us_to_secs(scenario.max_sim_time_us),
                    at: grant.at,
                });
            }
            for id in ids_of(grant.woken) {
                let k = id.index();
                let mut inbox = std::mem::take(&mut mailboxes[k]);
                inbox.sort_by_key(Envelope::order_key);
                out.traffic.count(&inbox_service(id), inbox.len() as u64);
                let ob = &mut outboxes[k];
                ob.now = grant.at;
                feds[k].advance(&inbox, ob);
                let sent = deliver(ob, &mut mailboxes, &mut out);
                tk.report(id, grant.at, feds[k].next_event(), sent);
                out.traffic.count("grant", 1);
                out.traffic.count("done", 1);
            }
        }
        out.traffic.count("grant", n);
        out.traffic.count("done", n);
        let stats: Vec<FedStats> = feds.iter().map(|f| f.episode_stats()).collect();
        let record = EpisodeRecord::from_stats(episode, scenario.seed, scenario.n_auvs(), &stats);
        on_episode(&record);
        out.episodes.push(record);
    }
    out.traffic.rounds = tk.rounds;
    Ok(out)
}

/// Moves an outbox's messages to their mailboxes and its trace to the output;
/// returns who was sent something.
fn deliver(ob: &mut Outbox, mailboxes: &mut [Vec<Envelope>], out: &mut RunOutput) -> u64 {
    let sent = mask_of(ob.messages.iter().map(|m| m.to));
    for m in ob.messages.drain(..) {
        mailboxes[m.to.index()].push(m);
    }
    out.trace.append(&mut ob.trace);
    sent
}
