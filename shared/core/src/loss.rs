//! A lost vehicle, as a record. A vehicle killed by the fault plan takes its
//! own trace and track points of the episode with its process, on both
//! transports alike; so the loss itself is written for it from what every
//! transport agrees on: the episode records (`lost`) and the scenario's fault
//! plan. One `lost` trace event (the planner's) and one `lost` track point
//! (the vehicle's) per lost vehicle
//! and traced episode, the same bytes on both transports. A run without
//! losses gets nothing, so its trace and tracks are unchanged.

use crate::federate::{Facts, TraceEvent};
use crate::ids::Role;
use crate::plan::Partners;
use crate::results::EpisodeRecord;
use crate::scenario::Scenario;
use crate::time::us_to_secs;
use crate::tracks::{Mode, Track, TrackActivity, TrackEvent, TrackPoint};
use serde::{Deserialize, Serialize};

/// One vehicle lost in one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Loss {
    /// The campaign cell.
    pub cell: u32,
    /// The episode within the cell.
    pub episode: u32,
    /// `auv:N`.
    pub vehicle: String,
    /// The AUV's id, 1-based.
    pub auv: u16,
    /// Simulated time of the loss (0: lost from the start of the episode).
    pub t_s: f64,
    /// Simulated time of the loss, µs.
    pub t_us: i64,
    /// Why, in words.
    pub reason: String,
}

/// Why `auv` is lost in `episode`, and from when.
fn why(scenario: &Scenario, episode: u32, auv: u16) -> (i64, String) {
    let kill = scenario.losses.iter().filter(|l| l.auv == auv && l.episode <= episode).min_by_key(|l| l.episode);
    match kill {
        Some(k) if k.episode == episode => (k.at_us, format!("killed by the fault plan at {} s", us_to_secs(k.at_us))),
        Some(k) => (0, format!("killed by the fault plan in episode {}; its process is gone", k.episode)),
        // A vehicle that reported nothing but no kill names: say so, do not guess.
        None => (0, "reported no statistics (its process was lost)".to_string()),
    }
}

/// The losses of `episodes` (any order), in campaign order.
pub fn losses(scenario_of: &dyn Fn(u32) -> Option<std::sync::Arc<Scenario>>, episodes: &[EpisodeRecord]) -> Vec<Loss> {
    let mut out = Vec::new();
    for r in episodes {
        let Some(sc) = scenario_of(r.cell) else { continue };
        for (i, a) in r.auvs.iter().enumerate() {
            if !a.lost {
                continue;
            }
            let auv = i as u16 + 1;
            let (t_us, reason) = why(&sc, r.episode, auv);
            out.push(Loss {
                cell: r.cell,
                episode: r.episode,
                vehicle: Role::Auv(auv).to_string(),
                auv,
                t_s: us_to_secs(t_us),
                t_us,
                reason,
            });
        }
    }
    out.sort_by_key(|l| (l.cell, l.episode, l.auv));
    out
}

/// The trace event of a loss.
pub fn trace_event(l: &Loss) -> TraceEvent {
    TraceEvent {
        cell: l.cell,
        episode: l.episode,
        t_us: l.t_us,
        micro: 0,
        // Written as the planner's: it keeps the team's log and is the one
        // that releases the survivors; the lost vehicle's own trace of the
        // episode died with its process.
        fed: Role::Planner.id(),
        seq: 0,
        event: "lost".to_string(),
        detail: format!("auv:{} is lost: {}", l.auv, l.reason),
        facts: Facts::naming(Partners::one(l.auv)),
    }
}

/// The track point of a loss, at the vehicle's last known position: its last
/// point of the episode at or before the loss, else its start.
pub fn track_point(l: &Loss, scenario: &Scenario, tracks: &[TrackPoint]) -> TrackPoint {
    let last = tracks
        .iter()
        .filter(|p| p.cell == l.cell && p.episode == l.episode && p.track.auv == l.auv && p.t_us <= l.t_us)
        .max_by_key(|p| p.order_key());
    let (pos, mode) = match last {
        Some(p) => (glam::DVec2::new(p.track.x, p.track.y), p.track.mode),
        None => (scenario.starts.get(l.auv as usize - 1).copied().unwrap_or_default(), Mode::Plan),
    };
    TrackPoint {
        cell: l.cell,
        episode: l.episode,
        t_us: l.t_us,
        micro: 0,
        seq: u32::MAX,
        track: Track::at(l.auv, TrackEvent::Lost, TrackActivity::Done, mode, pos),
    }
}

/// Adds the trace event and track point of every loss in a traced episode.
pub fn record(
    scenario_of: &dyn Fn(u32) -> Option<std::sync::Arc<Scenario>>,
    episodes: &[EpisodeRecord],
    trace: &mut Vec<TraceEvent>,
    tracks: &mut Vec<TrackPoint>,
) {
    let mut points = Vec::new();
    for l in losses(scenario_of, episodes) {
        let Some(sc) = scenario_of(l.cell) else { continue };
        if !sc.traces(l.episode) {
            continue;
        }
        trace.push(trace_event(&l));
        points.push(track_point(&l, &sc, tracks));
    }
    tracks.extend(points);
}
