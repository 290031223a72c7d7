//! The live tap (`auvsim watch`, `auvsim_fed.tap`): readers see the run as
//! it goes, and neither a reader nor a stuck one changes or stops it.
//!
//! Every run here is the default scenario, 3 episodes, paced with
//! `--rt-factor` so that it lasts about 5 s and a reader can attach.

mod common;

use auvsim_ipc::cleanup::files_with_prefix;
use auvsim_ipc::tap::{TapOpenError, TapReader};
use common::{assert_refused, auvsim, bin_dir, stderr, summary, LongRun};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const EPISODES: &str = "3";
/// 3 episodes of about 33 800 simulated s each: about 5 s of wall time.
const RT_FACTOR: &str = "20000";

fn launch(out: &Path) -> Child {
    Command::new(bin_dir().join("auvsim"))
        .args(["run", "--episodes", EPISODES, "--rt-factor", RT_FACTOR, "--quiet", "--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for a launcher; it must succeed within a minute.
fn finish(mut launcher: Child) {
    let start = Instant::now();
    while launcher.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(60) {
            let _ = launcher.kill();
            panic!("the run did not end within 60 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = launcher.wait_with_output().unwrap();
    assert!(o.status.success(), "the run failed: {}", stderr(&o));
}

/// The run's iceoryx2 prefix, once the launcher has written it.
fn prefix_of(out: &Path) -> String {
    let start = Instant::now();
    loop {
        if let Ok(p) = std::fs::read_to_string(out.join("prefix")) {
            return p.trim().to_string();
        }
        assert!(start.elapsed() < Duration::from_secs(30), "no {}/prefix", out.display());
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn watch(args: &[&str]) -> Child {
    Command::new(bin_dir().join("auvsim"))
        .arg("watch")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A reader's whole output, once it has exited by itself (within `limit`).
fn collect(mut child: Child, limit: Duration) -> (Option<i32>, String, String) {
    // Read stdout as it comes, so the reader never blocks on a full pipe.
    let mut out = child.stdout.take().unwrap();
    let reading = std::thread::spawn(move || {
        let mut s = String::new();
        out.read_to_string(&mut s).unwrap();
        s
    });
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("the reader did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = child.wait().unwrap();
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    (status.code(), reading.join().unwrap(), err)
}

/// What a run must give, reader or not: its trace hash and episodes.csv.
fn results(out: &Path) -> (String, Vec<u8>) {
    let s = summary(out);
    assert_eq!(s["complete"], true);
    (s["trace_hash"].as_str().unwrap().to_string(), std::fs::read(out.join("episodes.csv")).unwrap())
}

/// The same run without any reader (run once, shared by the tests).
fn baseline() -> &'static (String, Vec<u8>) {
    static BASE: OnceLock<(PathBuf, (String, Vec<u8>))> = OnceLock::new();
    &BASE
        .get_or_init(|| {
            let dir = tempfile::tempdir().unwrap().keep();
            let out = dir.join("baseline");
            finish(launch(&out));
            (dir, results(&out))
        })
        .1
}

/// The tap's JSON lines, parsed; `(trace events, episode ends)`.
fn tap_lines(stdout: &str) -> (Vec<serde_json::Value>, usize) {
    let lines: Vec<serde_json::Value> =
        stdout.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}"))).collect();
    let ends = lines.iter().filter(|l| l["kind"] == "episode_end").count();
    let trace = lines.into_iter().filter(|l| l["kind"] == "trace").collect();
    (trace, ends)
}

/// Every trace event the tap carried is a line of the run's trace.jsonl.
fn assert_in_trace(out: &Path, tapped: &[serde_json::Value]) {
    let key = |v: &serde_json::Value| {
        format!("{} {} {} {} {} {}", v["episode"], v["t_us"], v["micro"], v["federate"], v["event"], v["detail"])
    };
    let trace: std::collections::BTreeSet<String> = std::fs::read_to_string(out.join("trace.jsonl"))
        .unwrap()
        .lines()
        .map(|l| key(&serde_json::from_str(l).unwrap()))
        .collect();
    for t in tapped {
        assert!(trace.contains(&key(t)), "a tap event that is not in trace.jsonl: {t}");
    }
}

#[test]
fn readers_see_the_run_live_and_change_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("watched");
    let launcher = launch(&out);
    let dir = out.to_str().unwrap();
    let _ = prefix_of(&out);
    let json = watch(&[dir, "--json"]);
    let text = watch(&[dir]);
    let base = baseline();
    finish(launcher);
    let (code, stdout, err) = collect(json, Duration::from_secs(20));
    assert_eq!(code, Some(0), "the reader ends with the run: {err}");
    let (trace, ends) = tap_lines(&stdout);
    println!("json reader: {} trace events, {ends} episode ends", trace.len());
    assert!(!trace.is_empty(), "the reader saw events: {err}");
    assert_eq!(ends, 3, "one episode-end record per episode: {err}");
    assert_in_trace(&out, &trace);
    assert!(trace.iter().any(|t| t["event"] == "surfaced" && t["x"].is_f64()), "positions travel");
    let (code, stdout, err) = collect(text, Duration::from_secs(20));
    assert_eq!(code, Some(0), "{err}");
    assert!(stdout.lines().count() > 0 && stdout.contains(" s  auv:1 "), "{stdout}");
    assert!(err.contains("the run ended"), "{err}");
    assert_eq!(&results(&out), base, "a reader changes nothing");
    assert!(!out.join("prefix").exists(), "the prefix file goes with the run");
}

#[test]
fn a_stuck_reader_neither_stops_nor_changes_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("stuck");
    let launcher = launch(&out);
    let dir = out.to_str().unwrap();
    let prefix = prefix_of(&out);
    // A watcher stopped (SIGSTOP) once it has printed its first line …
    let mut stopped = watch(&[dir, "--json"]);
    let mut lines = BufReader::new(stopped.stdout.take().unwrap());
    let mut first = String::new();
    lines.read_line(&mut first).unwrap();
    assert!(first.starts_with('{'), "{first}");
    LongRun::signal(stopped.id(), "-STOP");
    // … and a subscriber that never reads.
    let start = Instant::now();
    let never_read = loop {
        match TapReader::open(&prefix) {
            Ok(r) => break r,
            Err(TapOpenError::Missing) if start.elapsed() < Duration::from_secs(20) => {
                std::thread::sleep(Duration::from_millis(10))
            }
            Err(e) => panic!("cannot open the tap: {e}"),
        }
    };
    // Ctrl-C and --for end a watcher on the spot.
    let interrupted = watch(&[dir]);
    let limited = watch(&[dir, "--for", "1"]);
    std::thread::sleep(Duration::from_millis(500));
    LongRun::signal(interrupted.id(), "-INT");
    let (code, _, err) = collect(interrupted, Duration::from_secs(10));
    assert_eq!(code, Some(130), "{err}");
    let (code, _, err) = collect(limited, Duration::from_secs(10));
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("--for elapsed"), "{err}");

    let base = baseline();
    finish(launcher);
    assert_eq!(&results(&out), base, "stuck readers change nothing");
    // Continued after the run, the stopped watcher notices the end by itself.
    LongRun::signal(stopped.id(), "-CONT");
    stopped.stdout = Some(lines.into_inner());
    let (code, _, err) = collect(stopped, Duration::from_secs(20));
    assert_eq!(code, Some(0), "{err}");
    drop(never_read);
    assert_eq!(files_with_prefix(&prefix), Vec::<PathBuf>::new(), "nothing of the run is left");
}

#[test]
fn the_python_reader_reads_a_run() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = match std::env::var("AUVSIM_PYTHON") {
        Ok(p) => PathBuf::from(p),
        Err(_) => root.join(".venv/bin/python"),
    };
    let usable = Command::new(&python)
        .args(["-c", "import auvsim_fed.tap"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !usable {
        println!(
            "skipped: no Python with the SDK ({} cannot import auvsim_fed.tap; set AUVSIM_PYTHON or make .venv)",
            python.display()
        );
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("py");
    let launcher = launch(&out);
    let _ = prefix_of(&out);
    let reader = Command::new(&python)
        .arg(root.join("examples/python/watch.py"))
        .args([out.to_str().unwrap(), "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let base = baseline();
    finish(launcher);
    let (code, stdout, err) = collect(reader, Duration::from_secs(20));
    assert_eq!(code, Some(0), "{err}");
    let (trace, ends) = tap_lines(&stdout);
    println!("python reader: {} trace events, {ends} episode ends", trace.len());
    assert!(!trace.is_empty(), "{err}");
    assert_eq!(ends, 3, "{err}");
    assert_in_trace(&out, &trace);
    assert_eq!(&results(&out), base);
}

#[test]
fn watching_what_is_not_a_live_traced_run_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("missing");
    assert_refused(&auvsim(&["watch", missing.to_str().unwrap()]), &["no such folder"]);
    assert_refused(&auvsim(&["watch", tmp.path().to_str().unwrap()]), &["no co-sim is running there"]);
    assert_refused(&auvsim(&["watch", "--prefix", "auvsimtest_no_such_run_"]), &["no co-sim is running"]);
    let done = tmp.path().join("done");
    let o = auvsim(&["run", "--episodes", "1", "--quiet", "--out", done.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_refused(&auvsim(&["watch", done.to_str().unwrap()]), &["the run has ended"]);
    // The tap carries the trace: a run without one has nothing to watch.
    let run = LongRun::start("tapnotrace", &[]);
    let _ = prefix_of(&run.out);
    assert_refused(&auvsim(&["watch", run.out.to_str().unwrap()]), &["does not trace"]);
}
