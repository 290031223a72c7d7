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
use common::browser::{self, headless, summary_of};
use common::*;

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
    let Some(browser) = browser::chromium_or_skip("the_replay_page_works_in_headless_chromium") else { return };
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

    // Loaded whole and scrubbed to the end (the page opens at t = 0): every
    // track and every event of the episode, no error.
    let s = summary_of(&browser, &url(&format!("episode={episode}&t={}", end_us as f64 / 1e6)));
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

/// The label boxes of a summary, `(text, [x, y, w, h])`, after asserting that
/// each lies inside the map's plot box and that no two overlap.
fn assert_labels_placed(s: &serde_json::Value, what: &str) -> Vec<String> {
    let b = |v: &serde_json::Value| -> [f64; 4] {
        let a = v.as_array().unwrap_or_else(|| panic!("{what}: not a box: {v} in {s}"));
        [0, 1, 2, 3].map(|i| a[i].as_f64().unwrap())
    };
    let map = b(&s["map_box"]);
    let labels = s["labels"].as_array().unwrap_or_else(|| panic!("{what}: no label boxes in {s}"));
    let boxes: Vec<(String, [f64; 4])> =
        labels.iter().map(|l| (l["text"].as_str().unwrap().to_string(), b(&l["box"]))).collect();
    for (text, r) in &boxes {
        assert!(r[2] > 0.0 && r[3] > 0.0, "{what}: `{text}` has an empty box {r:?}");
        let inside =
            r[0] >= map[0] && r[1] >= map[1] && r[0] + r[2] <= map[0] + map[2] && r[1] + r[3] <= map[1] + map[3];
        assert!(inside, "{what}: `{text}` at {r:?} is not inside the map {map:?}");
    }
    for (i, (ta, a)) in boxes.iter().enumerate() {
        for (tb, c) in &boxes[i + 1..] {
            let apart = a[0] + a[2] <= c[0] || c[0] + c[2] <= a[0] || a[1] + a[3] <= c[1] || c[1] + c[3] <= a[1];
            assert!(apart, "{what}: `{ta}` at {a:?} overprints `{tb}` at {c:?}");
        }
    }
    assert_eq!(s["labels_hidden"], 0, "{what}: labels left out: {s}");
    boxes.into_iter().map(|(t, _)| t).collect()
}

/// Runs the default scenario (configs/default.toml) on the in-process transport.
fn default_run(dir: &std::path::Path) -> std::path::PathBuf {
    let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/default.toml");
    let out = dir.join("default-out");
    let o =
        auvsim(&["run", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--transport", "inproc"]);
    assert!(o.status.success(), "the default run failed: {}", stderr(&o));
    out
}

/// The page opens at t = 0, selecting an event moves time to it (and the
/// vehicles to where they were then), the header stays on screen when a
/// selection zooms in, and labels stay inside the map without overprinting.
#[test]
fn the_replay_page_opens_at_zero_follows_a_selection_and_places_labels() {
    let Some(browser) =
        browser::chromium_or_skip("the_replay_page_opens_at_zero_follows_a_selection_and_places_labels")
    else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let out = default_run(tmp.path());
    let page = out.join("replay.html");
    let csv = std::fs::read_to_string(out.join("tracks.csv")).unwrap();
    let pts = tracks::read_csv_episode(&csv, 0, 0).unwrap();
    let vehicles: std::collections::BTreeSet<u16> = pts.iter().map(|p| p.track.auv).collect();
    let end_us = pts.iter().map(|p| p.t_us).max().unwrap();
    let url = |query: &str| format!("file://{}?{query}", page.display());

    // Opened with no parameter: episode 0 at its start.
    let s = summary_of(&browser, &format!("file://{}", page.display()));
    assert_eq!(s["errors"], serde_json::json!([]), "{s}");
    assert_eq!((s["cell"].as_u64(), s["episode"].as_u64()), (Some(0), Some(0)), "{s}");
    assert_eq!(s["t_us"].as_i64(), Some(0), "the page opens at t = 0: {s}");
    for auv in &vehicles {
        assert_position(&s, &pts, *auv, 0);
    }
    assert_labels_placed(&s, "default scenario at t = 0");

    // At the end: every label inside the map and apart.
    let s = summary_of(&browser, &url(&format!("t={}", end_us as f64 / 1e6)));
    assert_eq!(s["t_us"].as_i64(), Some(end_us), "{s}");
    let texts = assert_labels_placed(&s, "default scenario at the end");
    for auv in &vehicles {
        assert!(texts.iter().any(|t| t.contains(&format!("auv:{auv}"))), "auv:{auv} has no label: {texts:?}");
    }

    // Selecting events moves time to each, and the vehicles with it.
    let picks = [
        pts.iter().position(|p| p.track.event == TrackEvent::Policy),
        pts.iter().position(|p| p.track.event == TrackEvent::Surfaced && p.t_us > 0),
        Some(pts.len() / 2),
    ];
    for k in picks.into_iter().flatten() {
        let at = pts[k].t_us;
        let s = summary_of(&browser, &url(&format!("select={k}")));
        assert_eq!(s["errors"], serde_json::json!([]), "{s}");
        assert_eq!(s["selected"].as_u64(), Some(k as u64), "{s}");
        assert_eq!(s["t_us"].as_i64(), Some(at), "select={k}: the drawn time is the event's: {s}");
        for auv in &vehicles {
            assert_position(&s, &pts, *auv, at);
        }
        assert_labels_placed(&s, &format!("select={k}"));

        // Zoomed to it: the header (episode, play, slider) is still on screen.
        let s = summary_of(&browser, &url(&format!("select={k}&zoom=1")));
        assert_eq!(s["t_us"].as_i64(), Some(at), "{s}");
        let h = &s["header"];
        let (top, bottom, height) =
            (h["top"].as_f64().unwrap(), h["bottom"].as_f64().unwrap(), h["viewport"].as_f64().unwrap());
        assert!(top >= 0.0 && bottom <= height && bottom > top, "select={k}&zoom=1: the header is off screen: {s}");
        assert_labels_placed(&s, &format!("select={k}&zoom=1"));
    }

    // A screenshot of a selection, kept as a test artifact.
    let artifacts = bin_dir().parent().unwrap().join("test-artifacts");
    std::fs::create_dir_all(&artifacts).unwrap();
    let shot = artifacts.join("replay-default-end.png");
    let _ = std::fs::remove_file(&shot);
    headless(&browser, &url(&format!("t={}", end_us as f64 / 1e6)), &format!("--screenshot={}", shot.display()));
    assert!(std::fs::metadata(&shot).is_ok_and(|m| m.len() > 20_000), "no screenshot at {}", shot.display());
}

/// A page whose vehicles all finish at one point and start their policies at
/// one point on the map's right edge (what used to clip "R-SATELLI" and print
/// "auv:1 done" over "auv:2 done"): every label is inside the map, apart from
/// the others, and every vehicle is still named.
#[test]
fn the_replay_page_keeps_coinciding_labels_apart_and_inside_the_map() {
    let Some(browser) = browser::chromium_or_skip("the_replay_page_keeps_coinciding_labels_apart_and_inside_the_map")
    else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let text = "name = \"labels\"\nseed = 5\nepisodes = 1\n[current]\nmean_x = 0.05\nsd_x = 0.08\nsd_y = 0.08\n[replan]\npolicies = [\"R-GOTO\", \"R-SATELLITE\"]\n";
    let out = run_scenario(tmp.path(), "labels", text, &["--transport", "inproc"]);
    let html = std::fs::read_to_string(out.join("replay.html")).unwrap();
    let open = "id=\"replay-data\">";
    let start = html.find(open).unwrap() + open.len();
    let len = html[start..].find("</script>").unwrap();
    let mut data: serde_json::Value = serde_json::from_str(&html[start..start + len]).unwrap();
    // Points are [auv, t_us, micro, event, activity, mode, x, y, …].
    let points = data["episodes"][0]["points"].as_array_mut().unwrap();
    let right = points.iter().map(|p| p[6].as_f64().unwrap()).fold(f64::MIN, f64::max);
    let (mut policies, mut vehicles) = (0, std::collections::BTreeSet::new());
    let last: std::collections::BTreeMap<u64, usize> =
        points.iter().enumerate().map(|(i, p)| (p[0].as_u64().unwrap(), i)).collect();
    for (i, p) in points.iter_mut().enumerate() {
        vehicles.insert(p[0].as_u64().unwrap());
        if p[3] == "policy" {
            // Two texts at one point, so they cannot merge and must be placed apart.
            if policies % 2 == 1 {
                p[5] = "R-SATELLITE".into();
            }
            (p[6], p[7], policies) = (right.into(), 3.0.into(), policies + 1);
        } else if last.values().any(|&l| l == i) {
            (p[6], p[7]) = (2.0.into(), 2.0.into());
        }
    }
    assert!(policies >= 2, "the noise makes several policies start: {policies}");
    assert!(vehicles.len() >= 2, "{vehicles:?}");
    let json = serde_json::to_string(&data).unwrap().replace('<', "\\u003c");
    let page = tmp.path().join("labels.html");
    std::fs::write(&page, format!("{}{json}{}", &html[..start], &html[start + len..])).unwrap();

    let s = summary_of(&browser, &format!("file://{}?t=1e9", page.display()));
    assert_eq!(s["errors"], serde_json::json!([]), "{s}");
    let texts = assert_labels_placed(&s, "coinciding labels");
    for auv in &vehicles {
        assert!(texts.iter().any(|t| t.contains(&format!("auv:{auv}"))), "auv:{auv} has no label: {texts:?}");
    }
    for mode in ["R-GOTO (", "R-SATELLITE ("] {
        assert!(texts.iter().any(|t| t.starts_with(mode)), "no `{mode}` label: {texts:?}");
    }
    let artifacts = bin_dir().parent().unwrap().join("test-artifacts");
    std::fs::create_dir_all(&artifacts).unwrap();
    let shot = artifacts.join("replay-labels.png");
    let _ = std::fs::remove_file(&shot);
    headless(&browser, &format!("file://{}?t=1e9", page.display()), &format!("--screenshot={}", shot.display()));
}
