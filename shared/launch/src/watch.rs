//! `auvsim watch`: prints a running co-sim's live tap, one line per event.
//!
//! The reader is an iceoryx2 subscriber of `auvsim/tap` (`auvsim-ipc`
//! [`TapReader`]); the publishers never wait for it, so watching cannot slow
//! or change a run. It finds the run by its out folder, where the launcher
//! keeps the run's iceoryx2 prefix in [`crate::files::PREFIX_FILE`] while the co-sim runs,
//! or by `--prefix`. It polls (a few ms of sleep between empty polls), and
//! ends when the run ends (the tap's publishers are gone, no node of the run
//! lives, or the folder's prefix file is removed), after `--for SECONDS`, or
//! on SIGINT/SIGTERM/SIGHUP (exit 128 + the signal).

use super::{bad_input, signals::Stop, Failure};
use crate::failed;
use auvsim_core::ids::FedId;
use auvsim_ipc::tap::{tap_kind, TapEvent, TapOpenError, TapReader};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// Sleep between two empty polls of the tap.
const POLL: Duration = Duration::from_millis(5);
/// How often the watcher checks whether the run has ended.
const END_CHECK: Duration = Duration::from_millis(100);
/// How long a run that is starting may take to open its tap.
const STARTUP: Duration = Duration::from_secs(20);

/// The arguments of `auvsim watch`.
#[derive(clap::Args, Debug, Clone)]
pub struct WatchArgs {
    /// The out folder of a running co-sim (`auvsim run --out DIR`; an
    /// experiment's folder also works).
    #[arg(required_unless_present = "prefix", conflicts_with = "prefix")]
    pub dir: Option<PathBuf>,
    /// The run's iceoryx2 prefix instead of its folder (the launcher prints it at start).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Stop after this many wall seconds.
    #[arg(long = "for", value_name = "SECONDS")]
    pub for_s: Option<f64>,
    /// One JSON object per line instead of text.
    #[arg(long)]
    pub json: bool,
    /// Also print the vehicles' track points (the rows of tracks.csv, kind `track`).
    #[arg(long)]
    pub tracks: bool,
}

/// Writes the run's prefix into its out folder for as long as it lives.
pub struct PrefixFile;

impl PrefixFile {
    /// Writes `prefix` to the folder's prefix file, removed when the result
    /// is dropped.
    pub fn write(dir: &Path, prefix: &str) -> std::io::Result<crate::files::RemovedOnDrop> {
        crate::files::RemovedOnDrop::write(&dir.join(crate::files::PREFIX_FILE), &format!("{prefix}\n"))
    }
}

/// Where a watched run is.
struct Target {
    prefix: String,
    /// The out folder's prefix file, when the run was named by its folder.
    prefix_file: Option<PathBuf>,
    /// The lock file of the folder (its holder is the launcher).
    lock_file: Option<PathBuf>,
}

impl Target {
    fn name(&self) -> String {
        match &self.prefix_file {
            Some(f) => format!("{} (iceoryx2 prefix {})", f.parent().unwrap_or(Path::new(".")).display(), self.prefix),
            None => format!("iceoryx2 prefix {}", self.prefix),
        }
    }

    /// Whether the launcher of the run still says it runs (folder mode only).
    fn launcher_says_live(&self) -> Option<bool> {
        let file = self.prefix_file.as_ref()?;
        if !file.exists() {
            return Some(false);
        }
        Some(self.lock_file.as_deref().is_some_and(holder_alive))
    }
}

/// Whether the pid a lock file holds is a live process.
fn holder_alive(lock: &Path) -> bool {
    let pid =
        auvsim_core::input::read_text(lock, auvsim_core::input::SMALL).ok().and_then(|s| s.trim().parse::<u32>().ok());
    pid.is_some_and(|p| Path::new(&format!("/proc/{p}")).exists())
}

fn resolve(args: &WatchArgs, interrupted: &AtomicBool) -> Result<Target, Failure> {
    if let Some(prefix) = &args.prefix {
        return Ok(Target { prefix: prefix.clone(), prefix_file: None, lock_file: None });
    }
    let dir = args.dir.as_ref().expect("clap requires a folder or --prefix");
    let refuse = |why: &str| bad_input(format!("watch {}: {why}", dir.display()));
    if !dir.is_dir() {
        return Err(refuse("no such folder"));
    }
    // A run writes its prefix into its folder; an experiment into its
    // `work/`. A launcher that holds the folder is starting its run: wait.
    let started = Instant::now();
    let run_dir = loop {
        if let Some(d) =
            [dir.clone(), dir.join("work")].into_iter().find(|d| d.join(crate::files::PREFIX_FILE).exists())
        {
            break d;
        }
        if dir.join("summary.json").exists() {
            return Err(refuse("the run has ended (summary.json is written); nothing to watch"));
        }
        if let Some(stop) = Stop::received(interrupted) {
            return Err(Failure::stopped(stop));
        }
        let starting = holder_alive(&dir.join(crate::files::LOCK_FILE));
        if !starting {
            return Err(refuse("no co-sim is running there (no `prefix` file: not started, or ended)"));
        }
        if started.elapsed() > STARTUP {
            return Err(refuse("a run is going there, but not through iceoryx2 (--transport inproc has no tap)"));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let prefix = auvsim_core::input::read_text(&run_dir.join(crate::files::PREFIX_FILE), auvsim_core::input::SMALL)
        .map_err(|e| refuse(&format!("cannot read {}: {e}", crate::files::PREFIX_FILE)))?
        .trim()
        .to_string();
    if let Ok(c) = auvsim_core::campaign::Campaign::load(&run_dir.join(auvsim_core::campaign::FILE)) {
        if !c.tracing() {
            return Err(refuse(
                "the run does not trace (--no-trace or [run] trace = false), and the tap carries the trace",
            ));
        }
    }
    // The launcher's lock: in the run's folder, or the experiment's above `work/`.
    let lock_file =
        [run_dir.clone(), run_dir.join("..")].into_iter().map(|d| d.join(crate::files::LOCK_FILE)).find(|l| l.exists());
    let target = Target { prefix, prefix_file: Some(run_dir.join(crate::files::PREFIX_FILE)), lock_file };
    if target.launcher_says_live() == Some(false) {
        return Err(refuse(
            "no co-sim is running there (its launcher is gone: a stale `prefix` file; `auvsim recover` rebuilds the results)",
        ));
    }
    Ok(target)
}

/// One event as a line of text: episode, simulated time, federate, event,
/// position (if the event names one), detail.
pub fn text_line(e: &TapEvent) -> String {
    let at = if e.x.is_finite() && e.y.is_finite() { format!("({:.4}, {:.4})", e.x, e.y) } else { "-".into() };
    format!(
        "e{:<4} {:>14.6} s  {:<10} {:<18} {:<20} {}",
        e.episode,
        e.t_us as f64 / 1e6,
        FedId(e.fed).to_string(),
        e.event_str(),
        at,
        e.detail_str()
    )
}

/// One event as a JSON object (the trace's field names; `x`, `y` null
/// without a position).
pub fn json_line(e: &TapEvent) -> String {
    let num = |v: f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
    serde_json::json!({
        "cell": e.cell,
        "episode": e.episode,
        "t_s": e.t_us as f64 / 1e6,
        "t_us": e.t_us,
        "micro": e.t_micro,
        "federate": FedId(e.fed).to_string(),
        "kind": kind_name(e.kind),
        "event": e.event_str(),
        "x": num(e.x),
        "y": num(e.y),
        "detail": e.detail_str(),
    })
    .to_string()
}

/// A tap record's kind as the JSON lines name it.
pub fn kind_name(kind: u16) -> &'static str {
    match kind {
        tap_kind::EPISODE_END => "episode_end",
        tap_kind::TRACK => "track",
        _ => "trace",
    }
}

/// Why the watch loop ended.
enum End {
    RunEnded,
    TimeUp,
    Stopped(Stop),
    /// Nobody reads stdout any more (`auvsim watch … | head`).
    Closed,
}

/// `auvsim watch`.
pub fn watch(args: &WatchArgs, interrupted: &AtomicBool) -> Result<(), Failure> {
    if let Some(s) = args.for_s {
        if !(s.is_finite() && s > 0.0) {
            return Err(bad_input(format!("--for: a positive number of seconds, got {s}")));
        }
    }
    let target = resolve(args, interrupted)?;
    let started = Instant::now();
    let limit = args.for_s.and_then(|s| Duration::try_from_secs_f64(s).ok());
    let time_up = || limit.is_some_and(|l| started.elapsed() >= l);
    let gone = || bad_input(format!("watch: no co-sim is running with {}", target.name()));

    // Attach: the run may still be starting (the tap is opened by its federates).
    let mut reader = loop {
        match TapReader::open(&target.prefix) {
            Ok(r) => break r,
            Err(TapOpenError::Missing) => {}
            Err(TapOpenError::Full) => {
                return Err(failed(format!("watch: the tap of {} already has its readers", target.name())))
            }
            Err(TapOpenError::Other(e)) => return Err(failed(format!("watch {}: {e:#}", target.name()))),
        }
        if let Some(stop) = Stop::received(interrupted) {
            return Err(Failure::stopped(stop));
        }
        if time_up() {
            return Ok(());
        }
        let live = match target.launcher_says_live() {
            Some(l) => l,
            None => auvsim_ipc::tap::live_nodes(&target.prefix, None).map_err(|e| failed(format!("{e:#}")))? > 0,
        };
        if !live {
            return Err(gone());
        }
        if started.elapsed() > STARTUP {
            return Err(failed(format!(
                "watch: {} has no tap after {} s (a run that does not trace has none)",
                target.name(),
                STARTUP.as_secs()
            )));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    if !args.json {
        eprintln!("watching {}; Ctrl-C stops", target.name());
    }

    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let (mut events, mut ends) = (0u64, 0u64);
    let mut batch = Vec::new();
    let mut last_check = Instant::now();
    let mut print = |batch: &mut Vec<TapEvent>| -> std::io::Result<()> {
        // Publishers are read in no particular order: sort what came together.
        batch.sort_by_key(|e| (e.cell, e.episode, e.t_us, e.t_micro, e.fed));
        for e in batch.iter().filter(|e| args.tracks || e.kind != tap_kind::TRACK) {
            events += 1;
            ends += u64::from(e.kind == tap_kind::EPISODE_END);
            writeln!(out, "{}", if args.json { json_line(e) } else { text_line(e) })?;
        }
        batch.clear();
        out.flush()
    };
    let end = loop {
        let got = reader.drain(&mut batch).map_err(|e| failed(format!("watch: {e:#}")))?;
        if got > 0 && print(&mut batch).is_err() {
            break End::Closed;
        }
        if let Some(stop) = Stop::received(interrupted) {
            break End::Stopped(stop);
        }
        if time_up() {
            break End::TimeUp;
        }
        if last_check.elapsed() >= END_CHECK {
            last_check = Instant::now();
            let ended = target.launcher_says_live() == Some(false)
                || reader.run_ended().map_err(|e| failed(format!("watch: {e:#}")))?;
            if ended {
                // What was queued before the end is still there.
                let _ = reader.drain(&mut batch);
                if print(&mut batch).is_err() {
                    break End::Closed;
                }
                break End::RunEnded;
            }
        }
        if got == 0 {
            std::thread::sleep(POLL);
        }
    };
    drop(reader);
    let what = match end {
        End::RunEnded => "the run ended",
        End::TimeUp => "--for elapsed",
        End::Stopped(_) => "stopped",
        End::Closed => "output closed",
    };
    eprintln!("watch: {events} events, {ends} episode ends; {what}");
    match end {
        End::Stopped(stop) => Err(Failure::stopped(stop)),
        _ => Ok(()),
    }
}
