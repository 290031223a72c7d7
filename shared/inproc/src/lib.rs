//! The in-process transport: the same federates, hosts and scheduler as the
//! co-sim, driven in this process. Work is split into fixed chunks of
//! episodes run on a thread pool; results are put back in campaign order, so
//! they do not depend on the number of threads.

use auvsim_core::campaign::Campaign;
use auvsim_core::clock::{CampaignError, GrantKind, Scheduler};
use auvsim_core::host::{Applied, Finished, Mailbox, RoleHost};
use auvsim_core::ids::Role;
use auvsim_core::results::EpisodeRecord;
use auvsim_core::run_output::{inbox_service, RunOutput};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;

/// In process, one clock round in this many is timed (timing.json).
pub const ROUND_SAMPLE: u64 = 16;

/// Episodes per unit of parallel work: each unit builds its federates and
/// scheduler once, so larger units cost less; 64 still gives a wave of
/// work 32 units per thread to balance.
const CHUNK: u32 = 64;

/// What grants may cover (docs/PROTOCOL.md §3): the same as the co-sim
/// decides, so both transports count the same traffic.
#[derive(Clone, Copy, Debug)]
pub struct Chains {
    /// A lone federate goes on through its own timers below the bound.
    pub chains: bool,
    /// And hands slots over to its messages' receivers
    /// (`auvsim_core::chain::hand_overs`).
    pub hand_overs: bool,
}

impl Chains {
    /// Chains and hand-overs both on (results are the same as with
    /// [`Chains::NONE`]; only the traffic differs).
    pub const ALL: Chains = Chains { chains: true, hand_overs: true };
    /// One instant per grant (`--no-chains`, or a paced run).
    pub const NONE: Chains = Chains { chains: false, hand_overs: false };

    /// What a run with `--in-flight in_flight` (and `--no-chains`) does.
    pub fn for_run(campaign: &Campaign, in_flight: usize, no_chains: bool, paced: bool) -> Chains {
        match no_chains || paced {
            true => Chains::NONE,
            false => Chains { chains: true, hand_overs: auvsim_core::chain::hand_overs(campaign, in_flight, paced) },
        }
    }
}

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
    chains: Chains,
    stop: &std::sync::atomic::AtomicBool,
    on_episode: &(dyn Fn(&EpisodeRecord) + Sync),
) -> (RunOutput, Option<CampaignError>) {
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build() {
        Ok(pool) => pool,
        Err(e) => {
            return (RunOutput::default(), Some(CampaignError::Host(format!("cannot start {threads} threads: {e}"))))
        }
    };
    // Chunks of one wave run in parallel; the next wave starts when the
    // slowest chunk of this one is done, so a longer wave idles less.
    let wave = threads.max(1) * 32;
    let mut chunks = chunks(campaign).peekable();
    let mut out = RunOutput::default();
    let mut counts = Counts::new(Role::all(campaign.max_auvs()).len());
    let mut failure = None;
    while chunks.peek().is_some() && !stop.load(std::sync::atomic::Ordering::SeqCst) {
        let batch: Vec<(u32, std::ops::Range<u32>)> = chunks.by_ref().take(wave).collect();
        let parts: Vec<Chunk> = pool
            .install(|| batch.into_par_iter().map(|c| run_work(campaign, vec![c], chains, stop, on_episode)).collect());
        for p in parts {
            out.episodes.extend(p.episodes);
            out.trace.extend(p.trace);
            out.tracks.extend(p.tracks);
            out.learned.add(p.learned);
            counts.add(&p.counts);
            if p.failure.is_some() {
                // Later chunks ran too, but a failed run keeps only what
                // precedes the failure, as the co-sim does.
                failure = p.failure;
                break;
            }
        }
        if failure.is_some() {
            break;
        }
    }
    counts.into_output(campaign, &mut out);
    (out, failure)
}

/// What a chunk of work counted and timed, in plain integers and samples:
/// merged once per chunk, turned into service names and one latency record
/// once per run.
struct Counts {
    inbox: Vec<u64>,
    grants: u64,
    dones: u64,
    instants_granted: u64,
    clock_rounds: u64,
    handoffs: u64,
    /// Wall time of the timed rounds, µs.
    round_us: Vec<f64>,
}

impl Counts {
    fn new(n_feds: usize) -> Self {
        Counts {
            inbox: vec![0; n_feds],
            grants: 0,
            dones: 0,
            instants_granted: 0,
            clock_rounds: 0,
            handoffs: 0,
            round_us: Vec::new(),
        }
    }

    fn add(&mut self, other: &Counts) {
        self.inbox.iter_mut().zip(&other.inbox).for_each(|(a, b)| *a += b);
        self.grants += other.grants;
        self.dones += other.dones;
        self.instants_granted += other.instants_granted;
        self.clock_rounds += other.clock_rounds;
        self.handoffs += other.handoffs;
        self.round_us.extend_from_slice(&other.round_us);
    }

    fn into_output(self, campaign: &Campaign, out: &mut RunOutput) {
        for (r, n) in Role::all(campaign.max_auvs()).iter().zip(&self.inbox) {
            out.traffic.count(&inbox_service(r.id()), *n);
        }
        out.traffic.count("grant", self.grants);
        out.traffic.count("done", self.dones);
        out.traffic.count("handover", self.handoffs);
        out.traffic.instants_granted += self.instants_granted;
        out.traffic.clock_rounds += self.clock_rounds;
        self.round_us.iter().for_each(|us| out.measured.round_histogram.add(*us));
    }
}

/// One unit of parallel work's results, in campaign order.
struct Chunk {
    episodes: Vec<EpisodeRecord>,
    trace: Vec<auvsim_core::federate::TraceEvent>,
    tracks: Vec<auvsim_core::tracks::TrackPoint>,
    learned: auvsim_core::learning::LearnedFile,
    counts: Counts,
    failure: Option<CampaignError>,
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
    let c = run_work(&campaign, campaign.work(), Chains::ALL, &never, &|_| {});
    if let Some(e) = c.failure {
        return Err(e);
    }
    let mut out = RunOutput {
        episodes: c.episodes,
        trace: c.trace,
        tracks: c.tracks,
        learned: c.learned,
        ..RunOutput::default()
    };
    c.counts.into_output(&campaign, &mut out);
    Ok(out)
}

/// Runs the given episodes one at a time through the scheduler, until done,
/// stopped or failed (see [`run_campaign`]).
fn run_work(
    campaign: &Arc<Campaign>,
    work: Vec<(u32, std::ops::Range<u32>)>,
    chains: Chains,
    stop: &std::sync::atomic::AtomicBool,
    on_episode: &(dyn Fn(&EpisodeRecord) + Sync),
) -> Chunk {
    let mut worker = Worker::new(campaign);
    let cells = campaign.cells.iter().map(|c| c.scenario.clone()).collect();
    let mut scheduler = Scheduler::new(worker.roles.len(), 1, work, cells);
    if !chains.chains {
        scheduler = scheduler.without_chains();
    }
    if !chains.hand_overs {
        scheduler = scheduler.without_handovers();
    }
    // One round, reused: a round allocates nothing.
    let mut round = auvsim_core::clock::Round::default();
    loop {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            break;
        }
        match scheduler.next_round_into(&mut round) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => {
                worker.abandon(&mut scheduler);
                worker.failure = Some(e);
                break;
            }
        };
        // A round here takes about a microsecond, so reading the clock for
        // every one would cost a good part of it: every 16th is timed.
        let t0 = scheduler.clock_rounds.is_multiple_of(ROUND_SAMPLE).then(std::time::Instant::now);
        worker.round(&mut scheduler, &round);
        if let Some(t0) = t0 {
            worker.out.counts.round_us.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        if worker.failure.is_some() {
            break;
        }
        worker.episodes_finished(campaign, &mut round.finished, on_episode);
    }
    worker.into_chunk(&scheduler)
}

/// Every role's host and inbox in this thread, and what they have produced.
struct Worker {
    roles: Vec<Role>,
    hosts: Vec<RoleHost>,
    mailboxes: Vec<Mailbox>,
    /// Each federate's part of an episode, until the clock says it is finished.
    finished: BTreeMap<(u32, u32), Vec<Finished>>,
    out: Chunk,
    // Counted in plain integers: naming a service per message would cost
    // more than handling it.
    inbox_counts: Vec<u64>,
    grants: u64,
    dones: u64,
    /// Buffers reused by every entry: a round allocates nothing.
    sent: Vec<auvsim_core::msg::Envelope>,
    inbound: Vec<auvsim_core::msg::Envelope>,
    chained: Vec<(usize, auvsim_core::clock::GrantEntry)>,
    failure: Option<CampaignError>,
}

impl Worker {
    fn new(campaign: &Arc<Campaign>) -> Worker {
        let roles = Role::all(campaign.max_auvs());
        Worker {
            hosts: roles.iter().map(|r| RoleHost::new(*r, campaign.clone())).collect(),
            mailboxes: roles.iter().map(|_| Mailbox::default()).collect(),
            finished: BTreeMap::new(),
            out: Chunk {
                episodes: Vec::new(),
                trace: Vec::new(),
                tracks: Vec::new(),
                learned: Default::default(),
                counts: Counts::new(roles.len()),
                failure: None,
            },
            inbox_counts: vec![0u64; roles.len()],
            grants: 0,
            dones: 0,
            sent: Vec::new(),
            inbound: Vec::new(),
            chained: Vec::new(),
            failure: None,
            roles,
        }
    }

    /// After a failed round: the failed episode's trace handed over.
    fn abandon(&mut self, scheduler: &mut Scheduler) {
        if let Some(round) = scheduler.abandon() {
            for (k, entries) in round.entries.iter().enumerate() {
                for entry in entries {
                    if let Applied::Finished(f) = self.hosts[k].apply(entry, &[], &mut self.sent) {
                        self.out.trace.extend(f.trace);
                        self.out.tracks.extend(f.tracks);
                    }
                    self.sent.clear();
                }
            }
        }
    }

    /// The round's entries, then the entries handed over within the round
    /// (`chain.rs`), until none is left.
    fn round(&mut self, scheduler: &mut Scheduler, round: &auvsim_core::clock::Round) {
        self.chained.clear();
        let mut granted =
            round.woken.iter().flat_map(|id| round.entries[id.index()].iter().map(move |e| (id.index(), *e)));
        loop {
            let (k, entry) = match granted.next() {
                Some(granted) => {
                    // Counted as the clock counts them: a hand-over is no grant.
                    self.grants += 1;
                    granted
                }
                None => match self.chained.pop() {
                    Some(handed) => handed,
                    None => break,
                },
            };
            self.apply(scheduler, k, &entry);
        }
    }

    /// One entry applied to role `k`'s host with the messages due for it;
    /// what it sends goes into the receivers' inboxes.
    fn apply(&mut self, scheduler: &mut Scheduler, k: usize, entry: &auvsim_core::clock::GrantEntry) {
        match entry.kind {
            GrantKind::Advance | GrantKind::Rejoin { .. } => {
                self.mailboxes[k].take_due_into(entry.slot, entry.at, &mut self.inbound)
            }
            _ => self.inbound.clear(),
        }
        self.inbox_counts[k] += self.inbound.len() as u64;
        match self.hosts[k].apply(entry, &self.inbound, &mut self.sent) {
            Applied::Reported(report) => {
                self.dones += 1;
                scheduler.report(self.roles[k].id(), &report);
                self.chained.extend(auvsim_core::host::handoffs(&report).map(|(to, e)| (to.index(), e)));
            }
            Applied::Failed(why) => {
                self.failure.get_or_insert(CampaignError::Host(why));
            }
            Applied::Finished(f) => {
                if let Err(what) = f.stats.check_finite() {
                    let (role, cell, episode) = (self.roles[k], f.cell, f.episode);
                    self.failure.get_or_insert(CampaignError::BadStatistics { role, cell, episode, what });
                }
                self.finished.entry((f.cell, f.episode)).or_default().push(f)
            }
        }
        for m in self.sent.drain(..) {
            self.mailboxes[m.to.index()].put(m);
        }
    }

    /// The episodes the clock finished this round, as records (their trace
    /// and tracks in campaign order).
    fn episodes_finished(
        &mut self,
        campaign: &Campaign,
        finished: &mut Vec<(u32, u32)>,
        on_episode: &(dyn Fn(&EpisodeRecord) + Sync),
    ) {
        for key in finished.drain(..) {
            let parts = self.finished.remove(&key).unwrap_or_default();
            let cell = campaign.cell(key.0);
            let mut stats = Vec::with_capacity(parts.len());
            for f in parts {
                self.out.trace.extend(f.trace);
                self.out.tracks.extend(f.tracks);
                stats.push(f.stats);
            }
            let record = EpisodeRecord::from_stats(key.0, key.1, cell.scenario.seed, cell.scenario.n_auvs(), &stats);
            on_episode(&record);
            self.out.episodes.push(record);
        }
    }

    /// The chunk: its records, its counts and what its AUVs learned.
    fn into_chunk(mut self, scheduler: &Scheduler) -> Chunk {
        let counts = &mut self.out.counts;
        counts.inbox = self.inbox_counts;
        counts.grants = self.grants;
        counts.dones = self.dones;
        counts.instants_granted = scheduler.instants_granted;
        counts.clock_rounds = scheduler.clock_rounds;
        counts.handoffs = scheduler.handoffs;
        for (role, host) in self.roles.iter().zip(&mut self.hosts) {
            if let Role::Auv(a) = role {
                self.out.learned.add_auv(*a, host.learned_tables());
            }
        }
        self.out.failure = self.failure;
        self.out
    }
}
