//! Running one schedule and checking the invariants after it.

pub use super::invariant::Invariant;
use super::schedule::{self, Schedule};
use auvsim_core::campaign::Campaign;
use auvsim_core::clock::CampaignError;
use auvsim_core::current::CurrentModel;
use auvsim_core::federate::TraceEvent;
use auvsim_core::ids::Role;
use auvsim_core::msg::OrderKind;
use auvsim_core::plan::Partners;
use auvsim_core::results::{episodes_csv, merge_trace, sha256_hex, write_trace, EpisodeRecord};
use auvsim_core::scenario::FaultKind;
use auvsim_core::scenario::{OnVehicleLoss, Scenario};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// One violated invariant.
#[derive(Clone, Debug, Serialize)]
pub struct Violation {
    /// Which invariant broke.
    pub invariant: Invariant,
    /// What was seen, in words.
    pub detail: String,
    /// For a divergence: the first trace line that differs (line number, ours, theirs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_diverging_line: Option<(usize, String, String)>,
}

impl Violation {
    /// A violation with no diverging line.
    pub fn new(invariant: Invariant, detail: impl Into<String>) -> Self {
        Violation { invariant, detail: detail.into(), first_diverging_line: None }
    }
}

/// What one in-process run produced, as bytes.
pub struct Ran {
    /// `episodes.csv` as the run would write it (empty after a panic).
    pub csv: Vec<u8>,
    /// `trace.jsonl` as the run would write it (empty after a panic).
    pub trace: Vec<u8>,
    /// The episodes that finished.
    pub records: Vec<EpisodeRecord>,
    /// The merged trace events.
    pub events: Vec<TraceEvent>,
    /// Why the campaign stopped early, if it did.
    pub error: Option<CampaignError>,
    /// The panic's message, if the run panicked.
    pub panic: Option<String>,
}

impl Ran {
    /// SHA-256 of the CSV and of the trace, as a run's summary names them.
    pub fn hashes(&self) -> (String, String) {
        (sha256_hex(&self.csv), sha256_hex(&self.trace))
    }
}

/// Runs a scenario in process on `threads` threads, catching a panic.
pub fn run_inproc(s: &Arc<Scenario>, threads: usize) -> Ran {
    let campaign = Arc::new(Campaign::single(s.clone()));
    let never = AtomicBool::new(false);
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        auvsim_inproc::run_campaign(&campaign, threads, auvsim_inproc::Chains::ALL, &never, &|_| {})
    }));
    match result {
        Ok((mut out, error)) => {
            // The same last step as every run's output, so that the trace
            // compares with the co-sim's trace.jsonl.
            out.record_losses(&campaign);
            merge_trace(&mut out.trace);
            let mut trace = Vec::new();
            write_trace(&out.trace, &mut trace).expect("in memory");
            let csv = episodes_csv(&out.episodes, s.n_auvs(), None);
            Ran { csv, trace, records: out.episodes, events: out.trace, error, panic: None }
        }
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "a panic without a message".into());
            Ran {
                csv: Vec::new(),
                trace: Vec::new(),
                records: Vec::new(),
                events: Vec::new(),
                error: None,
                panic: Some(msg),
            }
        }
    }
}

/// The first line where two traces differ (1-based), with both lines.
pub fn first_diverging_line(a: &[u8], b: &[u8]) -> Option<(usize, String, String)> {
    let (a, b) = (String::from_utf8_lossy(a), String::from_utf8_lossy(b));
    let (mut la, mut lb) = (a.lines(), b.lines());
    let mut n = 0;
    loop {
        n += 1;
        match (la.next(), lb.next()) {
            (None, None) => return None,
            (x, y) if x == y => continue,
            (x, y) => {
                let show = |l: Option<&str>| l.map_or("(end of trace)".to_string(), str::to_string);
                return Some((n, show(x), show(y)));
            }
        }
    }
}

/// The fault-free per-AUV completions of the base scenario (µs), per episode.
pub type Baseline = Vec<Vec<Option<i64>>>;

/// Every invariant of one in-process run of `schedule` (determinism
/// included: it is run twice). `baseline`: the fault-free completions, for
/// the zero-current bound.
pub fn check_inproc(base: &Scenario, schedule: &Schedule, baseline: &Baseline) -> (Vec<Violation>, Option<Ran>) {
    let scenario = match schedule::to_scenario(base, schedule) {
        Ok(s) => Arc::new(s),
        Err(e) => return (vec![Violation::new(Invariant::ValidSchedule, e)], None),
    };
    let ran = run_inproc(&scenario, 1);
    let mut v = Vec::new();
    if let Some(p) = &ran.panic {
        v.push(Violation::new(Invariant::NoPanic, format!("panicked: {p}")));
        return (v, Some(ran));
    }
    outcome(&scenario, &ran, &mut v);
    counters(&scenario, &ran, &mut v);
    release_safe(&scenario, &ran, &mut v);
    unexpected(&ran, &mut v);
    if scenario.current == CurrentModel::None {
        zero_current_bound(&scenario, &ran, baseline, &mut v);
    }
    let again = run_inproc(&scenario, 2);
    if again.panic.is_some() || again.hashes() != ran.hashes() {
        let mut x = Violation::new(
            Invariant::Deterministic,
            format!(
                "a second run (2 threads) gave episodes.csv {} and trace {}, the first {} and {}",
                sha256_hex(&again.csv),
                sha256_hex(&again.trace),
                sha256_hex(&ran.csv),
                sha256_hex(&ran.trace)
            ),
        );
        x.first_diverging_line = first_diverging_line(&ran.trace, &again.trace);
        v.push(x);
    }
    (v, Some(ran))
}

/// The episode's kills (fault plan) that have taken effect by its start or in it.
fn killed(s: &Scenario, episode: u32, auv: u16) -> bool {
    s.losses.iter().any(|l| l.auv == auv && l.episode <= episode)
}

fn outcome(s: &Scenario, ran: &Ran, v: &mut Vec<Violation>) {
    for r in &ran.records {
        for (k, a) in r.auvs.iter().enumerate() {
            let auv = k as u16 + 1;
            if a.lost && !killed(s, r.episode, auv) {
                v.push(Violation::new(
                    Invariant::LossExplained,
                    format!("episode {}: auv:{auv} is lost, but no kill of it comes by then", r.episode),
                ));
            }
            if !a.lost && a.completion_us.is_none() {
                v.push(Violation::new(
                    Invariant::ReachesEnd,
                    format!("episode {}: auv:{auv} is not lost and never reached END", r.episode),
                ));
            }
        }
    }
    let Some(e) = &ran.error else {
        if ran.records.len() as u32 != s.episodes() {
            v.push(Violation::new(
                Invariant::ReachesEnd,
                format!("{} of {} episodes finished, without an error", ran.records.len(), s.episodes()),
            ));
        }
        return;
    };
    match e {
        CampaignError::Exceeded { .. } => v.push(Violation::new(Invariant::NoLivelock, e.to_string())),
        CampaignError::VehicleLost { fed, episode, .. } => {
            let ok = s.on_vehicle_loss == OnVehicleLoss::Abort
                && matches!(Role::of(*fed), Role::Auv(a) if killed(s, *episode, a));
            if !ok {
                v.push(Violation::new(Invariant::NamedFailure, format!("not explained by the fault plan: {e}")));
            }
        }
        CampaignError::TeamLost { episode, .. } => {
            let all = (1..=s.n_auvs() as u16).all(|a| killed(s, *episode, a));
            if !all {
                v.push(Violation::new(Invariant::NamedFailure, format!("not every vehicle is killed by then: {e}")));
            }
        }
        other => v.push(Violation::new(Invariant::NamedFailure, format!("an unexplained failure: {other}"))),
    }
    if let Some((_, episode)) = e.episode() {
        if ran.records.len() as u32 != episode {
            v.push(Violation::new(
                Invariant::NamedFailure,
                format!("the run failed in episode {episode} but kept {} episodes", ran.records.len()),
            ));
        }
    }
}

/// Counts of trace events per (episode, federate, event).
fn event_counts(events: &[TraceEvent]) -> BTreeMap<(u32, String, String), u32> {
    let mut m = BTreeMap::new();
    for e in events {
        *m.entry((e.episode, e.fed.to_string(), e.event.clone())).or_insert(0) += 1;
    }
    m
}

fn counters(s: &Scenario, ran: &Ran, v: &mut Vec<Violation>) {
    let counts = event_counts(&ran.events);
    let n = |ep: u32, fed: &str, ev: &str| counts.get(&(ep, fed.to_string(), ev.to_string())).copied().unwrap_or(0);
    let restarted = |ep: u32, role: &str| {
        s.fault_files
            .iter()
            .any(|f| f.kind() == Some(FaultKind::Restart) && f.target == role && f.episode.unwrap_or(0) == ep)
    };
    for r in &ran.records {
        let ep = r.episode;
        let mut bad = |what: String| v.push(Violation::new(Invariant::Counters, format!("episode {ep}: {what}")));
        // Wifi links: the gate's `link` events, each a group of m AUVs = m(m-1)/2 pairs.
        if !restarted(ep, "wifi") {
            let pairs: u32 = ran
                .events
                .iter()
                .filter(|e| e.episode == ep && e.fed == Role::Wifi.id() && e.event == "link")
                .map(|e| {
                    let m = e.facts.vehicles.iter().count() as u32;
                    m * (m.saturating_sub(1)) / 2
                })
                .sum();
            if pairs != r.wifi.links {
                bad(format!("wifi_links = {} but the trace shows {pairs} linked pairs", r.wifi.links));
            }
            if n(ep, "wifi", "dropped") != r.wifi.dropped {
                bad(format!("{} dropped links counted, {} in the trace", r.wifi.dropped, n(ep, "wifi", "dropped")));
            }
        }
        // Every AUV's trace is whole (no kill, no restart of an AUV in the episode).
        let whole = (1..=s.n_auvs() as u16).all(|a| !killed(s, ep, a) && !restarted(ep, &format!("auv:{a}")));
        if whole && !restarted(ep, "satellite") {
            let calls: u32 = (1..=s.n_auvs())
                .map(|a| n(ep, &format!("auv:{a}"), "satellite") + n(ep, &format!("auv:{a}"), "rejoin"))
                .sum();
            if calls != r.sat.calls {
                bad(format!("sat_calls = {} but the AUVs made {calls} calls", r.sat.calls));
            }
        }
        for (k, a) in r.auvs.iter().enumerate() {
            let name = format!("auv:{}", k + 1);
            if a.lost || restarted(ep, &name) {
                continue;
            }
            if n(ep, &name, "algorithm1") != a.replans {
                bad(format!("{name}: replans = {} but {} algorithm1 events", a.replans, n(ep, &name, "algorithm1")));
            }
            let runs: u32 = a.policy_runs.iter().sum();
            if n(ep, &name, "policy") != runs {
                bad(format!("{name}: {runs} policy runs but {} policy events", n(ep, &name, "policy")));
            }
        }
        if !restarted(ep, "planner") {
            let proceeds = ran
                .events
                .iter()
                .filter(|e| e.episode == ep && e.fed == Role::Planner.id() && e.event == "reply")
                .filter(|e| e.facts.order == Some(OrderKind::ProceedAt))
                .count() as u32;
            if proceeds != r.planner.proceeds {
                bad(format!("the planner counted {} releases, the trace shows {proceeds}", r.planner.proceeds));
            }
        }
    }
}

/// An AUV's listen in the trace: when, where it was, the partners it named.
type Listen = (i64, [f64; 2], Partners);

/// `release-safe`: from the trace alone (its values, `Facts`). A listen
/// (`connect`) names where the AUV was and its partners. A `proceed` reply to auv:a at t must find every
/// partner of a's latest listen either lost by t or with a listen naming a,
/// at most 2 R from a's, at or before t. Episodes where an AUV restarted are
/// skipped, and so are partners killed in the episode (the trace of a
/// process that died went with it).
fn release_safe(s: &Scenario, ran: &Ran, v: &mut Vec<Violation>) {
    let radius = 2.0 * s.params.report_radius() + 1e-6;
    for r in &ran.records {
        let ep = r.episode;
        if s.restarts.iter().any(|x| x.episode == ep) {
            continue;
        }
        let dist = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
        // Per AUV: its listens (t, position, partners).
        let mut listens: Vec<Vec<Listen>> = vec![Vec::new(); s.n_auvs()];
        for e in ran.events.iter().filter(|e| e.episode == ep) {
            match Role::of(e.fed) {
                Role::Auv(a) if e.event == "connect" => {
                    if let Some(here) = e.facts.point {
                        listens[a as usize - 1].push((e.t_us, here, e.facts.vehicles));
                    }
                }
                Role::Planner if e.event == "reply" && e.facts.order == Some(OrderKind::ProceedAt) => {
                    let Some(a) = e.facts.vehicles.iter().next() else { continue };
                    let Some((_, here, partners)) = listens.get(a as usize - 1).and_then(|l| l.last()).cloned() else {
                        continue;
                    };
                    for m in partners.iter() {
                        // A partner killed in this episode, before or after: lost
                        // in time, or its trace (which died with its process)
                        // cannot show where it was.
                        let lost = s.lost_at(ep, m).is_some();
                        let came = listens.get(m as usize - 1).is_some_and(|l| {
                            l.iter().any(|(t, p, with)| *t <= e.t_us && with.contains(a) && dist(*p, here) <= radius)
                        });
                        if !lost && !came {
                            v.push(Violation::new(
                                Invariant::ReleaseSafe,
                                format!(
                                    "episode {ep} t = {} µs: the planner released auv:{a} at ({:.3}, {:.3}), but auv:{m} \
                                     is not lost and has not listened there",
                                    e.t_us, here[0], here[1]
                                ),
                            ));
                        }
                    }
                }
                _ => {}
            }
        }
    }
}

fn unexpected(ran: &Ran, v: &mut Vec<Violation>) {
    if let Some(e) = ran.events.iter().find(|e| e.event == "unexpected") {
        let count = ran.events.iter().filter(|e| e.event == "unexpected").count();
        v.push(Violation::new(
            Invariant::NoUnexpected,
            format!("{count} event(s), the first: episode {} t = {} µs {}: {}", e.episode, e.t_us, e.fed, e.detail),
        ));
    }
}

fn zero_current_bound(s: &Scenario, ran: &Ran, baseline: &Baseline, v: &mut Vec<Violation>) {
    for r in &ran.records {
        let Some(base) = baseline.get(r.episode as usize).or(baseline.first()) else { continue };
        for (k, a) in r.auvs.iter().enumerate() {
            if let (Some(t), Some(Some(b))) = (a.completion_us, base.get(k)) {
                if t < *b {
                    v.push(Violation::new(
                        Invariant::ZeroCurrentBound,
                        format!(
                            "episode {}: auv:{} finished at {} µs, before its fault-free {} µs",
                            r.episode,
                            k + 1,
                            t,
                            b
                        ),
                    ));
                }
            }
        }
    }
    let _ = s;
}

/// Runs the schedule's scenario file through the iceoryx2 co-sim (the
/// launcher binary) and compares it with the in-process bytes.
pub fn check_cosim(exe: &Path, file: &Path, dir: &Path, ran: &Ran, timeout_ms: u64) -> Vec<Violation> {
    let mut v = Vec::new();
    let prefix = format!("auvsimx_{}_{}_", std::process::id(), super::nonce());
    let out = dir.join("cosim");
    let status = std::process::Command::new(exe)
        .arg("run")
        .arg(file)
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .arg("--prefix")
        .arg(&prefix)
        .arg("--round-timeout-ms")
        .arg(timeout_ms.to_string())
        // The explorer refused a scenario naming commands unless it was allowed to run them.
        .arg("--allow-federates")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn();
    let o = match status.and_then(wait_passing_stops) {
        Ok(o) => o,
        Err(e) => {
            return vec![Violation::new(Invariant::CosimIdentical, format!("cannot start {}: {e}", exe.display()))]
        }
    };
    let expected = if ran.error.is_some() { 1 } else { 0 };
    let code = o.status.code();
    if code != Some(expected) {
        let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
        v.push(Violation::new(
            Invariant::CosimIdentical,
            format!("the co-sim exited with {code:?}, in process {expected}: {err}"),
        ));
    }
    let csv = auvsim_core::input::read(&out.join("episodes.csv"), auvsim_core::input::PART).unwrap_or_default();
    if csv != ran.csv {
        v.push(Violation::new(
            Invariant::CosimIdentical,
            format!("episodes.csv differs: co-sim {}, in process {}", sha256_hex(&csv), sha256_hex(&ran.csv)),
        ));
    }
    let trace = auvsim_core::input::read(&out.join("trace.jsonl"), auvsim_core::input::PART).unwrap_or_default();
    if trace != ran.trace {
        let mut x = Violation::new(
            Invariant::CosimIdentical,
            format!("trace.jsonl differs: co-sim {}, in process {}", sha256_hex(&trace), sha256_hex(&ran.trace)),
        );
        x.first_diverging_line = first_diverging_line(&ran.trace, &trace);
        v.push(x);
    }
    let files = auvsim_ipc::cleanup::files_with_prefix(&prefix);
    let procs = processes_mentioning(&prefix);
    if !files.is_empty() || !procs.is_empty() {
        v.push(Violation::new(
            Invariant::CosimClean,
            format!("left behind: {} shared-memory file(s), processes {procs:?}", files.len()),
        ));
    }
    v
}

/// Waits for the co-sim launcher, passing on a stopping signal that this
/// explorer receives (SIGTERM from `kill` reaches this process only): the
/// child then stops in order, its outputs promptly, and so does the
/// explorer. Its stderr is read on a thread, so a full pipe never blocks it.
fn wait_passing_stops(mut child: std::process::Child) -> std::io::Result<std::process::Output> {
    use std::io::Read;
    let mut pipe = child.stderr.take();
    let reader = std::thread::spawn(move || {
        let mut bytes = Vec::new();
        if let Some(p) = pipe.as_mut() {
            let _ = p.read_to_end(&mut bytes);
        }
        bytes
    });
    let mut passed = false;
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if let (false, Some(stop)) = (passed, crate::signals::received()) {
            crate::signals::pass_on(stop, child.id());
            passed = true;
        }
        // The child's exit is looked at every 50 ms (the idle check of the run's own processes).
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let stderr = reader.join().unwrap_or_default();
    Ok(std::process::Output { status, stdout: Vec::new(), stderr })
}

/// Processes whose command line holds `needle` (other than this one).
fn processes_mentioning(needle: &str) -> Vec<u32> {
    let mut pids = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else { return pids };
    for e in dir.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            if String::from_utf8_lossy(&cmd).contains(needle) && pid != std::process::id() {
                pids.push(pid);
            }
        }
    }
    pids
}
