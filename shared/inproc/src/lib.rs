//! The in-process transport: the same federates, hosts and scheduler as the
//! co-sim, driven in this process. Work is split into fixed chunks of
//! episodes run on a thread pool; results are put back in campaign order, so
//! they do not depend on the number of threads.

use auvsim_core::campaign::Campaign;
use auvsim_core::clock::{CampaignError, GrantKind, Scheduler};
use auvsim_core::host::{Applied, Finished, Mailbox, RoleHost};
use auvsim_core::ids::{FedId, Role};
use auvsim_core::results::EpisodeRecord;
use auvsim_core::run_output::{inbox_service, RunOutput};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;

/// In process, one clock round in this many is timed (timing.json).
pub const ROUND_SAMPLE: u64 = 16;

/// Episodes per unit of parallel work.
const CHUNK: u32 = 16;

/// Runs a whole campaign on `threads` threads; `on_episode` sees each record.
///
/// The work is streamed in waves of chunks, so memory for the work does not
/// grow with the number of episodes. When `stop` is set (a signal), every
/// chunk stops after its current round and no new one starts: the output
/// holds every episode that finished. On an error, the output holds the
/// episodes before the failed one in campaign order (whatever the number of
/// threads) and the failed episode's trace so far.
pub fn run_campaign(
    campaign: &Arc<Campaign>,
    threads: usize,
    stop: &std::sync::atomic::AtomicBool,
    on_episode: &(dyn Fn(&EpisodeRecord) + Sync),
) -> (RunOutput, Option<CampaignError>) {
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build() {
        Ok(pool) => pool,
        Err(e) => {
            return (RunOutput::default(), Some(CampaignError::Host(format!("cannot start {threads} threads: {e}"))))
        }
    };
    let wave = threads.max(1) * 8;
    let mut chunks = chunks(campaign).peekable();
    let mut out = RunOutput::default();
    while chunks.peek().is_some() && !stop.load(std::sync::atomic::Ordering::SeqCst) {
        let batch: Vec<(u32, std::ops::Range<u32>)> = chunks.by_ref().take(wave).collect();
        let parts: Vec<(RunOutput, Option<CampaignError>)> =
            pool.install(|| batch.into_par_iter().map(|c| run_work(campaign, vec![c], stop, on_episode)).collect());
        for (p, error) in parts {
            out.episodes.extend(p.episodes);
            out.trace.extend(p.trace);
            out.tracks.extend(p.tracks);
            out.traffic.add(&p.traffic);
            out.learned.add(p.learned);
            out.measured.round_histogram.merge(&p.measured.round_histogram);
            if error.is_some() {
                // Later chunks ran too, but a failed run keeps only what
                // precedes the failure, as the co-sim does.
                return (out, error);
            }
        }
    }
    (out, None)
}

/// The campaign's episodes as units of parallel work, in campaign order. A
/// cell with learned costs is one unit: its episodes learn from each other in order.
fn chunks(campaign: &Campaign) -> impl Iterator<Item = (u32, std::ops::Range<u32>)> + '_ {
    campaign.work().into_iter().flat_map(move |(cell, episodes)| {
        let step = if campaign.cell(cell).scenario.learning_batch(0).is_some() { u32::MAX } else { CHUNK };
        let end = episodes.end;
        episodes.step_by(step as usize).map(move |from| (cell, from..from.saturating_add(step).min(end)))
    })
}

/// Runs one scenario's episodes in this thread (a campaign of one cell).
pub fn run(scenario: &Arc<auvsim_core::scenario::Scenario>) -> Result<RunOutput, CampaignError> {
    let campaign = Arc::new(Campaign::single(scenario.clone()));
    let never = std::sync::atomic::AtomicBool::new(false);
    match run_work(&campaign, campaign.work(), &never, &|_| {}) {
        (out, None) => Ok(out),
        (_, Some(e)) => Err(e),
    }
}

/// Runs the given episodes one at a time through the scheduler, until done,
/// stopped or failed (see [`run_campaign`]).
fn run_work(
    campaign: &Arc<Campaign>,
    work: Vec<(u32, std::ops::Range<u32>)>,
    stop: &std::sync::atomic::AtomicBool,
    on_episode: &(dyn Fn(&EpisodeRecord) + Sync),
) -> (RunOutput, Option<CampaignError>) {
    let roles = Role::all(campaign.max_auvs());
    let cells = campaign.cells.iter().map(|c| c.scenario.clone()).collect();
    let mut scheduler = Scheduler::new(roles.len(), 1, work, cells);
    let mut hosts: Vec<RoleHost> = roles.iter().map(|r| RoleHost::new(*r, campaign.clone())).collect();
    let mut mailboxes: Vec<Mailbox> = roles.iter().map(|_| Mailbox::default()).collect();
    let mut finished: BTreeMap<(u32, u32), Vec<Finished>> = BTreeMap::new();
    let mut out = RunOutput::default();
    // Counted in plain integers: naming a service per message would cost
    // more than handling it.
    let mut inbox_counts = vec![0u64; roles.len()];
    let (mut grants, mut dones) = (0u64, 0u64);
    let mut sent = Vec::new();
    let mut failure = None;
    loop {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            break;
        }
        let round = match scheduler.next_round() {
            Ok(Some(round)) => round,
            Ok(None) => break,
            Err(e) => {
                // Hand the failed episode's trace over, then stop.
                if let Some(round) = scheduler.abandon() {
                    for (k, entries) in round.entries.iter().enumerate() {
                        for entry in entries {
                            if let Applied::Finished(f) = hosts[k].apply(entry, &[], &mut sent) {
                                out.trace.extend(f.trace);
                                out.tracks.extend(f.tracks);
                            }
                            sent.clear();
                        }
                    }
                }
                failure = Some(e);
                break;
            }
        };
        // A round here takes about a microsecond, so reading the clock for
        // every one would cost a good part of it: every 16th is timed.
        let t0 = scheduler.clock_rounds.is_multiple_of(ROUND_SAMPLE).then(std::time::Instant::now);
        for (k, entries) in round.entries.iter().enumerate() {
            let id = FedId(k as u16);
            for entry in entries {
                let inbound = match entry.kind {
                    GrantKind::Advance | GrantKind::Rejoin { .. } => mailboxes[k].take_due(entry.slot, entry.at),
                    _ => Vec::new(),
                };
                inbox_counts[k] += inbound.len() as u64;
                grants += 1;
                match hosts[k].apply(entry, &inbound, &mut sent) {
                    Applied::Reported(report) => {
                        dones += 1;
                        scheduler.report(id, &report);
                    }
                    Applied::Finished(f) => {
                        if let Err(what) = f.stats.check_finite() {
                            let (cell, episode) = (f.cell, f.episode);
                            failure.get_or_insert(CampaignError::BadStatistics { role: roles[k], cell, episode, what });
                        }
                        finished.entry((f.cell, f.episode)).or_default().push(f)
                    }
                }
                for m in sent.drain(..) {
                    mailboxes[m.to.index()].put(m);
                }
            }
        }
        if let Some(t0) = t0 {
            out.measured.round_histogram.add(t0.elapsed().as_secs_f64() * 1e6);
        }
        if failure.is_some() {
            break;
        }
        for key in round.finished {
            let parts = finished.remove(&key).unwrap_or_default();
            let cell = campaign.cell(key.0);
            let stats: Vec<_> = parts.iter().map(|f| f.stats.clone()).collect();
            let record = EpisodeRecord::from_stats(key.0, key.1, cell.scenario.seed, cell.scenario.n_auvs(), &stats);
            on_episode(&record);
            out.episodes.push(record);
            for f in parts {
                out.trace.extend(f.trace);
                out.tracks.extend(f.tracks);
            }
        }
    }
    for (r, n) in roles.iter().zip(&inbox_counts) {
        out.traffic.count(&inbox_service(r.id()), *n);
    }
    out.traffic.count("grant", grants);
    out.traffic.count("done", dones);
    out.traffic.instants_granted = scheduler.instants_granted;
    out.traffic.clock_rounds = scheduler.clock_rounds;
    for (role, host) in roles.iter().zip(&mut hosts) {
        if let Role::Auv(a) = role {
            out.learned.add_auv(*a, host.learned_tables());
        }
    }
    (out, failure)
}
