//! A long episode's outputs never end (issue 21, class 11): a failed
//! episode that ran to `run.max_sim_time_s` has its mission map, strips and
//! replay page drawn at a cost bounded by what they show, and a SIGTERM
//! while the launcher writes the results stops it promptly with 143,
//! leaving no file half-written.

mod common;
use common::*;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A failed long episode: auv:2 is killed at 1 s and every satellite
/// session fails, so auv:1 repairs its first rendezvous with R-STAR-GOTO
/// and R-GOTO-SATELLITE over and over until the episode passes the
/// 10 000 000 s limit (about 2 000 s a round: some 100 000 track points).
const LONG_FAILED: &str = r#"
seed = 3
episodes = 1
[current]
sd_x = 0.05
sd_y = 0.05
[replan]
policies = ["R-STAR-GOTO", "R-GOTO-SATELLITE"]
[run]
on_vehicle_loss = "continue"
[[faults]]
target = "auv:2"
kind = "kill"
at = 1
episode = 0
[[faults]]
target = "satellite"
kind = "outage"
at = 0
until = 20000000
mode = "fail"
"#;

/// The largest number of drawn elements a map of two vehicles may have,
/// from the named bounds of `auvsim_plots::mission_map` (the map and up to
/// four insets, each layer thinned to at most `MAX_DRAWN` items of a few
/// elements each, the strips at most one span per pixel column), with the
/// fixed frame (axes, legend, labels) on top. Independent of simulated time.
fn map_element_bound() -> usize {
    use auvsim_launch::mission::{MAX_DRAWN, MAX_LABELS};
    let per_scene = 2 * MAX_DRAWN // flown legs, 2 vehicles
        + 2 * 4 * MAX_DRAWN // surfacings: arrow (2) and disc (2)
        + 2 * MAX_DRAWN // links: segment and ring
        + 2 * MAX_DRAWN // sessions
        + 3 * MAX_DRAWN // policies: disc (2) and ring
        + 3 * MAX_LABELS;
    let strips = 2 * 2 * 1300;
    5 * per_scene + strips + 2_000
}

/// Drawn elements of an SVG file (every element tag).
fn svg_elements(svg: &str) -> usize {
    svg.matches('<').count() - svg.matches("</").count()
}

fn write_scenario(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("long-failed.toml");
    std::fs::write(&path, LONG_FAILED).unwrap();
    path
}

/// Waits for `child` at most `limit`; kills it and fails the test if it
/// is still running then (a guard against a hang, not a timing claim).
fn wait_or_kill(child: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: the launcher was still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn launch(scenario: &Path, out: &Path) -> Child {
    Command::new(bin_dir().join("auvsim"))
        .args(["run", scenario.to_str().unwrap(), "--transport", "inproc", "--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn read_stderr(child: &mut Child) -> String {
    use std::io::Read;
    let mut s = String::new();
    child.stderr.take().unwrap().read_to_string(&mut s).unwrap();
    s
}

/// Temporary files of the atomic writer (`.NAME.XXXXXX.tmp`) left in `dir`.
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') && n.ends_with(".tmp"))
        .collect()
}

#[test]
fn a_failed_long_episode_has_its_map_and_page_drawn_within_named_bounds() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = write_scenario(tmp.path());
    let out = tmp.path().join("out");
    let mut child = launch(&scenario, &out);
    let status = wait_or_kill(&mut child, Duration::from_secs(900), "drawing a long episode");
    let err = read_stderr(&mut child);
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("passed the simulated time limit"), "{err}");
    // The episode is long: its tracks are far more than any bound below.
    let tracks = std::fs::read_to_string(out.join("tracks.csv")).unwrap();
    let points = tracks.lines().count() - 1;
    assert!(points > 50_000, "a long episode: {points} track points");
    // The map: every drawn element within the named bounds.
    let svg = std::fs::read_to_string(out.join("map-episode-0.svg")).unwrap();
    let elements = svg_elements(&svg);
    assert!(elements <= map_element_bound(), "{elements} elements drawn, bound {}", map_element_bound());
    assert!(out.join("map-episode-0.png").metadata().unwrap().len() > 10 * 1024);
    // The page: the episode's first points and trace lines, and it says so.
    let page = std::fs::read_to_string(out.join("replay.html")).unwrap();
    let max = auvsim_launch::mission::REPLAY_MAX_EPISODE_ITEMS;
    assert!(page.contains(&format!("cut after their first {max} track points")), "the page says it is cut");
    let start = page.find("\"points\":[").expect("the episode's points");
    let data = &page[start..];
    let rows = data[..data.find("],\"trace\"").unwrap()].matches("],[").count() + 1;
    assert_eq!(rows, max, "the page holds the first {max} points of the episode");
    assert!(temporaries(&out).is_empty(), "{:?}", temporaries(&out));
}

#[test]
fn a_sigterm_while_the_results_are_written_stops_the_launcher_with_143_and_nothing_half_written() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = write_scenario(tmp.path());
    let out = tmp.path().join("out");
    let mut child = launch(&scenario, &out);
    // The trace (tens of MB) is the first long file: its temporary file
    // appears when the launcher starts writing it.
    let start = Instant::now();
    let writing = loop {
        if out.is_dir() && temporaries(&out).iter().any(|n| n.starts_with(".trace.jsonl.")) {
            break true;
        }
        if child.try_wait().unwrap().is_some() || start.elapsed() > Duration::from_secs(600) {
            break false;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    assert!(writing, "the launcher never wrote trace.jsonl: {}", read_stderr(&mut child));
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    let status = wait_or_kill(&mut child, Duration::from_secs(60), "after SIGTERM while writing the results");
    let err = read_stderr(&mut child);
    assert_eq!(status.code(), Some(143), "{err}");
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(errors.len(), 1, "one message: {err}");
    assert!(errors[0].contains("SIGTERM") && errors[0].contains("writing the results"), "{err}");
    // Nothing half-written: no temporary file is left, and what was written is whole.
    assert!(temporaries(&out).is_empty(), "{:?}", temporaries(&out));
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    assert!(csv.starts_with("episode,"), "{csv}");
    assert!(!out.join("summary.json").exists(), "the summary comes last and was not written");
}

#[test]
fn a_sigterm_to_the_explorer_stops_its_co_sim_and_the_explorer_with_143() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = write_scenario(tmp.path());
    let mut child = Command::new(bin_dir().join("auvsim"))
        .args(["explore", "--replay", scenario.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Its co-sim launcher runs under the prefix `auvsimx_<explorer pid>_…`.
    let prefix = format!("auvsimx_{}_", child.id());
    let start = Instant::now();
    while processes_mentioning(&prefix).is_empty() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the explorer ended before its co-sim: {}",
            read_stderr(&mut child)
        );
        assert!(start.elapsed() < Duration::from_secs(600), "no co-sim started");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    let status = wait_or_kill(&mut child, Duration::from_secs(60), "the explorer after SIGTERM");
    let err = read_stderr(&mut child);
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(err.contains("SIGTERM"), "{err}");
    // The co-sim stopped with it, in order: no process of it is left.
    let left = Instant::now();
    while !processes_mentioning(&prefix).is_empty() && left.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(processes_mentioning(&prefix).is_empty(), "left: {:?}", processes_mentioning(&prefix));
}
