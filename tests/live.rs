//! `auvsim run --live`: the replay page served on 127.0.0.1 while the run
//! goes, fed by the live tap. It streams every track point and trace line
//! of the run, changes no result, ends with the run and leaves nothing; the
//! page follows the run in a real browser.
//!
//! Runs are the default scenario, 3 episodes, paced with `--rt-factor` so
//! that they last about 5 s.

mod common;

use auvsim_core::tracks::{self, TrackPoint};
use auvsim_ipc::cleanup::files_with_prefix;
use common::browser::{self, headless_with, summary_of_with};
use common::{assert_refused, auvsim, bin_dir, stderr, summary};
use serde_json::Value;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const EPISODES: &str = "3";
const RT_FACTOR: &str = "20000";

fn launch_live(out: &Path) -> Child {
    Command::new(bin_dir().join("auvsim"))
        .args(["run", "--episodes", EPISODES, "--rt-factor", RT_FACTOR, "--live", "--live-port", "0", "--quiet"])
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The file `name` in `out`, once the launcher has written it.
fn wait_for(out: &Path, name: &str) -> String {
    let start = Instant::now();
    loop {
        if let Ok(p) = std::fs::read_to_string(out.join(name)) {
            return p.trim().to_string();
        }
        assert!(start.elapsed() < Duration::from_secs(30), "no {}/{name}", out.display());
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A plain HTTP/1.0 GET: (status, body), or the connection's error.
fn get(url: &str) -> std::io::Result<(u16, String)> {
    let rest = url.strip_prefix("http://").expect("an http URL");
    let (host, path) = rest.split_once('/').map(|(h, p)| (h, format!("/{p}"))).unwrap_or((rest, "/".into()));
    let mut s = TcpStream::connect(host)?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    write!(s, "GET {path} HTTP/1.0\r\nHost: {host}\r\n\r\n")?;
    let mut text = String::new();
    s.read_to_string(&mut text)?;
    let status = text.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = text.split_once("\r\n\r\n").map(|(_, b)| b.to_string()).unwrap_or_default();
    Ok((status, body))
}

/// Polls `/events` until the run has ended; returns every item.
fn read_all(url: &str) -> Vec<Value> {
    let (mut from, mut items) = (0u64, Vec::new());
    let start = Instant::now();
    loop {
        assert!(start.elapsed() < Duration::from_secs(90), "the live view did not end");
        let (status, body) =
            get(&format!("{url}events?from={from}")).expect("the live view answers while the run goes");
        assert_eq!(status, 200, "{body}");
        let v: Value = serde_json::from_str(&body).unwrap_or_else(|e| panic!("/events is not JSON ({e}): {body}"));
        assert_eq!(v["first"], 0, "nothing was dropped from a small run's log");
        let got = v["items"].as_array().unwrap();
        items.extend(got.iter().cloned());
        from = v["next"].as_u64().unwrap();
        if let Some(why) = v["ended"].as_str() {
            assert_eq!(why, "the run ended");
            return items;
        }
        if got.is_empty() {
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

fn finish(mut launcher: Child) -> String {
    let start = Instant::now();
    while launcher.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(90) {
            let _ = launcher.kill();
            panic!("the run did not end within 90 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = launcher.wait_with_output().unwrap();
    assert!(o.status.success(), "the run failed: {}", stderr(&o));
    stderr(&o)
}

/// The same run without a viewer, in process: (episodes.csv, trace hash).
fn baseline(dir: &Path) -> (String, Value) {
    let out = dir.join("plain");
    let o =
        auvsim(&["run", "--episodes", EPISODES, "--transport", "inproc", "--quiet", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    (std::fs::read_to_string(out.join("episodes.csv")).unwrap(), summary(&out)["trace_hash"].clone())
}

/// A page point `[auv, t_us, micro, event, activity, mode, x, y, …]` against a row of tracks.csv.
fn same_point(item: &Value, p: &TrackPoint) -> bool {
    let close = |v: &Value, x: f64| v.as_f64().is_some_and(|v| (v - x).abs() < 1e-8);
    item[0].as_u64() == Some(p.track.auv as u64)
        && item[1].as_i64() == Some(p.t_us)
        && item[2].as_u64() == Some(p.micro as u64)
        && item[3].as_str() == Some(p.track.event.name())
        && item[4].as_str() == Some(p.track.activity.name())
        && item[5].as_str() == Some(p.track.mode.name())
        && close(&item[6], p.track.x)
        && close(&item[7], p.track.y)
}

#[test]
fn the_live_view_streams_the_whole_run_changes_nothing_and_ends_with_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("live");
    let launcher = launch_live(&out);
    let url = wait_for(&out, "live-url");
    let prefix = wait_for(&out, "prefix");
    assert!(url.starts_with("http://127.0.0.1:"), "{url}");
    let (status, page) = get(&url).unwrap();
    assert_eq!(status, 200);
    assert!(page.contains("id=\"replay-data\"") && page.contains("\"live\":true"), "the replay page, in live mode");
    assert_eq!(get(&format!("{url}nothing")).unwrap().0, 404);
    let items = read_all(&url);
    let err = finish(launcher);
    assert!(err.contains(&format!("live view: {url}")), "the launcher says where to look: {err}");

    // It ended with the run, and left nothing.
    assert!(get(&url).is_err(), "the server is gone after the run");
    assert!(!out.join("live-url").exists());
    assert_eq!(files_with_prefix(&prefix), Vec::<PathBuf>::new(), "nothing of the run is left");

    // Every track point, trace line and episode end of the run, in order per vehicle.
    let csv = std::fs::read_to_string(out.join("tracks.csv")).unwrap();
    let trace_lines = std::fs::read_to_string(out.join("trace.jsonl")).unwrap().lines().count();
    let kind = |k: &'static str| items.iter().filter(move |i| i[0] == k);
    assert_eq!(kind("l").count(), trace_lines, "every trace line");
    let ends: Vec<&Value> = kind("e").collect();
    assert_eq!(ends.len(), 3, "{ends:?}");
    assert!(ends.iter().all(|e| e[4] == "completed"), "{ends:?}");
    for episode in 0..3u32 {
        let rows = tracks::read_csv_episode(&csv, 0, episode).unwrap();
        for auv in [1u16, 2] {
            let want: Vec<&TrackPoint> = rows.iter().filter(|p| p.track.auv == auv).collect();
            let got: Vec<&Value> = kind("p").filter(|i| i[2] == episode && i[3][0] == auv).map(|i| &i[3]).collect();
            assert_eq!(got.len(), want.len(), "episode {episode} auv:{auv}: every point");
            for (g, w) in got.iter().zip(&want) {
                assert!(same_point(g, w), "episode {episode}: streamed {g} against tracks.csv {w:?}");
            }
        }
    }

    // A viewer changes no result.
    let (episodes, hash) = baseline(tmp.path());
    assert_eq!(std::fs::read_to_string(out.join("episodes.csv")).unwrap(), episodes);
    assert_eq!(summary(&out)["trace_hash"], hash);
}

#[test]
fn what_live_cannot_show_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let o = out.to_str().unwrap();
    assert_refused(
        &auvsim(&["run", "--episodes", "1", "--live", "--transport", "inproc", "--out", o]),
        &["--live", "iceoryx2"],
    );
    assert_refused(&auvsim(&["run", "--episodes", "1", "--live", "--no-trace", "--out", o]), &["--live", "trace"]);
    let o2 = auvsim(&["run", "--episodes", "1", "--live-port", "9", "--out", o]);
    assert_eq!(o2.status.code(), Some(2), "--live-port needs --live: {}", stderr(&o2));
    // A port that is taken fails the run, named, before any process starts.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let busy = tmp.path().join("busy");
    let prefix = format!("auvsimtest_live_busy_{}_", std::process::id());
    let busy_out = busy.to_str().unwrap();
    let r = auvsim(&[
        "run",
        "--episodes",
        "1",
        "--live",
        "--live-port",
        &port,
        "--quiet",
        "--out",
        busy_out,
        "--prefix",
        &prefix,
    ]);
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    assert!(stderr(&r).contains(&format!("cannot serve on 127.0.0.1:{port}")), "{}", stderr(&r));
    assert!(!busy.join("prefix").exists() && !busy.join("live-url").exists());
    // Each such run left the tap's two shared-memory files in /dev/shm.
    assert_eq!(auvsim_ipc::cleanup::files_with_prefix(&prefix), Vec::<std::path::PathBuf>::new(), "files left");
}

#[test]
fn the_live_page_follows_the_run_in_headless_chromium() {
    let Some(chromium) = browser::chromium_or_skip("the_live_page_follows_the_run_in_headless_chromium") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("live");
    let launcher = launch_live(&out);
    let url = wait_for(&out, "live-url");
    // Once the run has made its first points …
    let start = Instant::now();
    loop {
        let (_, body) = get(&format!("{url}events?from=0")).unwrap();
        let v: Value = serde_json::from_str(&body).unwrap();
        if v["items"].as_array().unwrap().iter().filter(|i| i[0] == "p").count() > 4 {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(30), "no track points streamed");
        std::thread::sleep(Duration::from_millis(50));
    }
    // … the page, given a few seconds of its own time, draws what came.
    let s = summary_of_with(&chromium, &url, &["--virtual-time-budget=3000"]);
    let artifacts = bin_dir().parent().unwrap().join("test-artifacts");
    std::fs::create_dir_all(&artifacts).unwrap();
    let shot = artifacts.join("live.png");
    let _ = std::fs::remove_file(&shot);
    // Headless chromium now and then exits without writing the screenshot
    // (seen once, in a .ci/run on 2026-12-22, after the checks above passed):
    // up to three tries, and no screenshot after them still fails the test.
    for _ in 0..3 {
        headless_with(&chromium, &url, &["--virtual-time-budget=3000", &format!("--screenshot={}", shot.display())]);
        if shot.exists() {
            break;
        }
    }
    finish(launcher);

    assert_eq!(s["errors"], serde_json::json!([]), "JavaScript errors: {s}");
    let live = &s["live"];
    assert!(live["polls"].as_u64().unwrap() >= 1 && live["items"].as_u64().unwrap() > 4, "{s}");
    assert_eq!(live["follow"], true, "{s}");
    assert!(s["tracks"].as_u64().unwrap() >= 1 && s["points"].as_u64().unwrap() >= 1, "{s}");
    // Following, it shows an episode at its latest instant, each vehicle at
    // a point tracks.csv has (the page draws nothing it has not been told).
    let (episode, t_us) = (s["episode"].as_u64().unwrap() as u32, s["t_us"].as_i64().unwrap());
    let csv = std::fs::read_to_string(out.join("tracks.csv")).unwrap();
    let rows = tracks::read_csv_episode(&csv, 0, episode).unwrap();
    let positions = s["positions"].as_object().unwrap();
    assert!(!positions.is_empty(), "{s}");
    for (auv, at) in positions {
        let (x, y) = (at[0].as_f64().unwrap(), at[1].as_f64().unwrap());
        let auv: u16 = auv.parse().unwrap();
        assert!(
            rows.iter().any(|p| p.track.auv == auv
                && p.t_us <= t_us
                && (p.track.x - x).abs() < 1e-6
                && (p.track.y - y).abs() < 1e-6),
            "episode {episode} at {t_us} µs: auv:{auv} drawn at ({x}, {y}), which no point of tracks.csv up to then has"
        );
    }
    let bytes = std::fs::read(&shot).unwrap_or_else(|e| panic!("no screenshot at {}: {e}", shot.display()));
    assert_eq!(&bytes[1..4], b"PNG");
    eprintln!("screenshot: {}", shot.display());
}
