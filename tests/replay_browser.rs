//! The replay page in a real headless browser (Debian's `chromium`): it
//! loads from disk with no network, draws the expected tracks and events,
//! logs no JavaScript error, puts the vehicles where `tracks.csv` says when
//! scrubbed, shows an event's details, and leaves a screenshot in
//! `target/test-artifacts/`.
//!
//! The page exposes test hooks: `?cell=C&episode=N&t=SECONDS&select=K` picks
//! an episode, scrubs to a simulated time and selects the K-th event, and the
//! page writes what it drew as JSON into `#test-summary`.
//!
//! Without chromium the test is skipped with a message, unless
//! `AUVSIM_REQUIRE_CHROMIUM=1` (set by `.ci/run`, which installs it).

mod common;
use auvsim_core::tracks::{self, TrackActivity, TrackEvent, TrackPoint};
use common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn chromium() -> Option<PathBuf> {
    let candidates = ["/usr/bin/chromium", "/usr/bin/chromium-browser", "/snap/bin/chromium"];
    candidates.iter().map(PathBuf::from).find(|p| p.exists())
}

/// Runs headless chromium on `url` with `mode` (`--dump-dom` or
/// `--screenshot=…`), a fresh profile, nothing from the network; returns stdout.
fn headless(browser: &Path, url: &str, mode: &str) -> String {
    let profile = tempfile::tempdir().unwrap();
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--window-size=1400,1000",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(mode)
        .arg(url)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start chromium");
    // Read stdout on a thread so a large DOM cannot block the browser.
    let mut stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut s).map(|_| s)
    });
    let started = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if started.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish within 120 s on {url}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    reader.join().unwrap().unwrap()
}

/// The page's `#test-summary` after loading `url`.
fn summary_of(browser: &Path, url: &str) -> serde_json::Value {
    let dom = headless(browser, url, "--dump-dom");
    let start = dom.find("<pre id=\"test-summary\">").unwrap_or_else(|| panic!("no #test-summary in the DOM of {url}"));
    let rest = &dom[start + "<pre id=\"test-summary\">".len()..];
    let json = &rest[..rest.find("</pre>").unwrap()];
    let json = json.replace("&quot;", "\"").replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&");
    serde_json::from_str(&json).unwrap_or_else(|e| panic!("#test-summary is not JSON ({e}): {json}"))
}

fn assert_position(s: &serde_json::Value, pts: &[TrackPoint], auv: u16, t_us: i64) {
    let (x, y) = tracks::position_at(pts, auv, t_us).expect("a position");
    let drawn = &s["positions"][auv.to_string()];
    let (dx, dy) = (drawn[0].as_f64().unwrap(), drawn[1].as_f64().unwrap());
    // tracks.csv holds 1e-9 km; the page has the full values.
    assert!(
        (dx - x).abs() < 1e-6 && (dy - y).abs() < 1e-6,
        "auv:{auv} at {t_us} µs: drawn ({dx}, {dy}), tracks.csv ({x}, {y})"
    );
}

#[test]
fn the_replay_page_works_in_headless_chromium() {
    let Some(browser) = chromium() else {
        if std::env::var("AUVSIM_REQUIRE_CHROMIUM").is_ok_and(|v| v == "1") {
            panic!("chromium is required (AUVSIM_REQUIRE_CHROMIUM=1) but not installed: apt-get install -y chromium");
        }
        eprintln!("SKIPPED the_replay_page_works_in_headless_chromium: chromium is not installed (apt-get install -y chromium)");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    // A small noisy run: AUVs replan with R-GOTO and call the satellite.
    let text = "name = \"replay-test\"\nseed = 5\nepisodes = 3\n[current]\nmean_x = 0.05\nsd_x = 0.08\nsd_y = 0.08\n\
                [replan]\npolicies = [\"R-GOTO\", \"R-SATELLITE\"]\n";
    let out = run_scenario(tmp.path(), "run", text, &["--transport", "inproc"]);
    let page = out.join("replay.html");
    let html = std::fs::read_to_string(&page).unwrap();
    // Self-contained: no file or address outside the page.
    for needle in ["http://", "https://", "<link", "src=", "@import", "url("] {
        assert!(!html.contains(needle), "replay.html refers to something outside itself: `{needle}`");
    }
    let csv = std::fs::read_to_string(out.join("tracks.csv")).unwrap();
    let episode = 1;
    let pts = tracks::read_csv_episode(&csv, 0, episode).unwrap();
    let vehicles: std::collections::BTreeSet<u16> = pts.iter().map(|p| p.track.auv).collect();
    let end_us = pts.iter().map(|p| p.t_us).max().unwrap();
    let url = |query: &str| format!("file://{}?{query}", page.display());

    // Loaded whole: every track and every event of the episode, no error.
    let s = summary_of(&browser, &url(&format!("episode={episode}")));
    assert_eq!(s["errors"], serde_json::json!([]), "JavaScript errors: {s}");
    assert_eq!(s["episodes"], 3, "{s}");
    assert_eq!((s["cell"].as_u64(), s["episode"].as_u64()), (Some(0), Some(episode as u64)), "{s}");
    assert_eq!(s["tracks"].as_u64(), Some(vehicles.len() as u64), "{s}");
    assert_eq!(s["points"].as_u64(), Some(pts.len() as u64), "{s}");
    assert_eq!(s["events"].as_u64(), Some(pts.len() as u64), "every event is drawn at the end: {s}");
    assert_eq!(s["t_us"].as_i64(), Some(end_us), "{s}");
    let marked = [
        TrackEvent::Surfaced,
        TrackEvent::Linked,
        TrackEvent::Satellite,
        TrackEvent::Policy,
        TrackEvent::RationaleFailed,
        TrackEvent::End,
        TrackEvent::Hold,
        TrackEvent::Rejoined,
    ];
    let markers = pts.iter().filter(|p| marked.contains(&p.track.event)).count();
    assert_eq!(s["markers"].as_u64(), Some(markers as u64), "{s}");
    for auv in &vehicles {
        assert_position(&s, &pts, *auv, end_us);
    }

    // Scrubbed into the middle of a dive, and of a surface transit (a policy's GOTO).
    let dive = pts.iter().find(|p| p.track.activity == TrackActivity::Diving).unwrap();
    let transit =
        pts.iter().find(|p| p.track.activity == TrackActivity::Transit).expect("the noise makes a vehicle GOTO P");
    for (at, what) in [(dive.t_us + 2_000_000_000, "dive"), (transit.t_us + 20_000_000, "transit")] {
        let t_s = at as f64 / 1e6;
        let s = summary_of(&browser, &url(&format!("episode={episode}&t={t_s}")));
        assert_eq!(s["errors"], serde_json::json!([]), "{what}: {s}");
        assert_eq!(s["t_us"].as_i64(), Some(at), "{what}: {s}");
        let shown = pts.iter().filter(|p| p.t_us <= at).count();
        assert_eq!(s["events"].as_u64(), Some(shown as u64), "{what}: the events up to t: {s}");
        for auv in &vehicles {
            assert_position(&s, &pts, *auv, at);
        }
    }

    // An event's details.
    let k = pts.iter().position(|p| p.track.event == TrackEvent::Policy).unwrap();
    let s = summary_of(&browser, &url(&format!("episode={episode}&select={k}")));
    assert_eq!(s["selected"].as_u64(), Some(k as u64), "{s}");
    let details = s["details"].as_str().unwrap();
    assert!(
        details.contains("policy") && details.contains("R-GOTO") && details.contains("trace at this instant"),
        "{details}"
    );

    // A screenshot, kept as a test artifact.
    let artifacts = bin_dir().parent().unwrap().join("test-artifacts");
    std::fs::create_dir_all(&artifacts).unwrap();
    let shot = artifacts.join("replay.png");
    let _ = std::fs::remove_file(&shot);
    let t_s = (transit.t_us + 20_000_000) as f64 / 1e6;
    headless(
        &browser,
        &url(&format!("episode={episode}&t={t_s}&select={k}")),
        &format!("--screenshot={}", shot.display()),
    );
    let bytes = std::fs::read(&shot).unwrap_or_else(|e| panic!("no screenshot at {}: {e}", shot.display()));
    assert_eq!(&bytes[1..4], b"PNG");
    assert!(bytes.len() > 20_000, "the screenshot is nearly empty ({} bytes)", bytes.len());
    eprintln!("screenshot: {}", shot.display());

    // A bad hook is reported by the page, not swallowed.
    let s = summary_of(&browser, &url("episode=99"));
    assert!(s["errors"][0].as_str().unwrap().contains("no episode 99"), "{s}");
}
