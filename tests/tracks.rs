//! Vehicle tracks (`tracks.csv`), the mission map (`auvsim show`) and the
//! replay page as files: the same bytes on both transports, consistent with
//! the episode records and the trace, bounded to traced episodes, and the
//! refusals of `show`. The page in a real browser: tests/replay_browser.rs.

mod common;
use auvsim_core::tracks::{self, TrackActivity, TrackEvent, TrackPoint};
use common::*;
use std::path::Path;

/// The default scenario's trace hash: tracks never change trace.jsonl.
const DEFAULT_TRACE_HASH: &str = "ce17da6b02519e560566dced331490f0b8cfa7733e716669d57ee6587ea49ba1";

fn read(dir: &Path, file: &str) -> Vec<u8> {
    std::fs::read(dir.join(file)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(file).display()))
}

fn points(dir: &Path, episode: u32) -> Vec<TrackPoint> {
    let text = String::from_utf8(read(dir, "tracks.csv")).unwrap();
    tracks::read_csv_episode(&text, 0, episode).unwrap()
}

/// The columns of an episodes.csv row by name.
fn episode_row(dir: &Path, episode: usize) -> std::collections::BTreeMap<String, String> {
    let text = String::from_utf8(read(dir, "episodes.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines.nth(episode).unwrap().split(',').collect();
    header.iter().zip(row).map(|(h, v)| (h.to_string(), v.to_string())).collect()
}

#[test]
fn tracks_map_and_page_are_the_same_bytes_on_both_transports() {
    let tmp = tempfile::tempdir().unwrap();
    // Noise and every kind of policy activity: star points, satellite sessions,
    // holds and the planner's orders, and a restarted mission computer.
    let cases: [(&str, &str); 3] = [
        (
            "star",
            "seed = 7\nepisodes = 6\n[current]\nmean_x = 0.02\nsd_x = 0.08\nsd_y = 0.08\n\
             [replan]\npolicies = [\"R-STAR-GOTO\", \"R-SATELLITE\"]\n",
        ),
        // MODEL.md §8, T1 = 650 s: both report from P, one holds until released.
        ("satellite", &displaced(0.0, 650.0 * V, &["R-SATELLITE"])),
        (
            "restart",
            "episodes = 2\n[current]\nsd_x = 0.05\nsd_y = 0.05\n\
             [[faults]]\ntarget = \"auv:2\"\nat = 11300\nkind = \"restart\"\nepisode = 1\n",
        ),
    ];
    for (name, text) in cases {
        let ipc = run_scenario(tmp.path(), name, text, &[]);
        let inproc = run_scenario(tmp.path(), &format!("{name}-inproc"), text, &["--transport", "inproc"]);
        for file in
            ["episodes.csv", "trace.jsonl", "tracks.csv", "replay.html", "map-episode-0.svg", "map-episode-0.png"]
        {
            assert!(read(&ipc, file) == read(&inproc, file), "{name}: {file} differs between the transports");
        }
        let (a, b) = (summary(&ipc), summary(&inproc));
        assert_eq!(a["tracks_hash"], b["tracks_hash"], "{name}");
        assert_eq!(a["tracks_hash"].as_str().unwrap(), auvsim_core::results::sha256_hex(&read(&ipc, "tracks.csv")));
        let events: std::collections::BTreeSet<TrackEvent> =
            (0..2).flat_map(|e| points(&ipc, e)).map(|p| p.track.event).collect();
        match name {
            "star" => assert!(events.contains(&TrackEvent::Transit) && events.contains(&TrackEvent::Policy)),
            "satellite" => {
                let all = [
                    TrackEvent::Satellite,
                    TrackEvent::SessionEnd,
                    TrackEvent::Orders,
                    TrackEvent::Hold,
                    TrackEvent::Released,
                ];
                for e in all {
                    assert!(events.contains(&e), "{name}: no {e:?} in {events:?}");
                }
            }
            _ => assert!(events.contains(&TrackEvent::Rejoined), "{name}: {events:?}"),
        }
    }
}

#[test]
fn tracks_agree_with_the_episode_records_and_the_trace() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("default");
    let o = auvsim(&["run", "--transport", "inproc", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["trace_hash"], DEFAULT_TRACE_HASH, "tracks must not change trace.jsonl");
    assert_eq!(
        s["mission_files"],
        serde_json::json!(["tracks.csv", "map-episode-0.png", "map-episode-0.svg", "replay.html"])
    );
    // The printed summary names the map and the page.
    let printed = String::from_utf8_lossy(&o.stdout);
    assert!(printed.contains("map-episode-0.png") && printed.contains("replay.html"), "{printed}");
    assert!(printed.contains("tracks hash"), "{printed}");
    let trace = String::from_utf8(read(&out, "trace.jsonl")).unwrap();
    let scenario = auvsim_core::scenario::Scenario::load(&out.join("scenario.toml")).unwrap();
    for episode in 0..20u32 {
        let pts = points(&out, episode);
        let row = episode_row(&out, episode as usize);
        let count = |e: TrackEvent| pts.iter().filter(|p| p.track.event == e).count();
        // Every link is seen by both vehicles; every policy run and every replan is a point.
        assert_eq!(count(TrackEvent::Linked), 2 * row["wifi_links"].parse::<usize>().unwrap(), "episode {episode}");
        let runs: usize =
            row.iter().filter(|(k, _)| k.starts_with("runs_")).map(|(_, v)| v.parse::<usize>().unwrap()).sum();
        assert_eq!(count(TrackEvent::Policy), runs, "episode {episode}");
        for auv in 1..=2u16 {
            let mine: Vec<&TrackPoint> = pts.iter().filter(|p| p.track.auv == auv).collect();
            let (first, last) = (mine[0], mine[mine.len() - 1]);
            assert_eq!(first.track.event, TrackEvent::Start);
            let start = scenario.starts[auv as usize - 1];
            assert_eq!((first.t_us, first.track.x, first.track.y), (0, start.x, start.y));
            assert_eq!((last.track.event, last.track.activity), (TrackEvent::End, TrackActivity::Done));
            let completion: f64 = row[&format!("auv{auv}_completion_s")].parse().unwrap();
            assert!((last.t_us as f64 / 1e6 - completion).abs() < 1e-6, "episode {episode} auv:{auv}");
            // Surfaced positions are the trace's, and the displacement leads there from the leg's target.
            for w in mine.windows(2).filter(|w| w[1].track.event == TrackEvent::Surfaced) {
                let (target, p) = (w[0], w[1]);
                assert_eq!(target.track.event, TrackEvent::Surfacing);
                let d = p.track.displaced.unwrap();
                assert!((target.track.x + d[0] - p.track.x).abs() < 2e-9, "episode {episode}");
                let key = format!(
                    "\"episode\":{episode},\"t_s\":{},\"t_us\":{},\"micro\":{},\"federate\":\"auv:{auv}\",\"event\":\"surfaced\",\"detail\":\"at (",
                    serde_json::to_string(&auvsim_core::time::us_to_secs(p.t_us)).unwrap(),
                    p.t_us,
                    p.micro,
                );
                let line =
                    trace.lines().find(|l| l.contains(&key)).unwrap_or_else(|| panic!("not in the trace: {key}"));
                let at = line.split("at (").nth(1).unwrap().trim_end_matches(")\"}");
                let xy: Vec<f64> = at.split(", ").map(|v| v.parse().unwrap()).collect();
                assert!((xy[0] - p.track.x).abs() < 1e-6 && (xy[1] - p.track.y).abs() < 1e-6, "{line} vs {p:?}");
            }
            // Surface legs per vehicle: the km flown between points.
            let surfaced_km: f64 = mine
                .windows(2)
                .filter(|w| w[0].track.activity == TrackActivity::Transit)
                .map(|w| ((w[1].track.x - w[0].track.x).powi(2) + (w[1].track.y - w[0].track.y).powi(2)).sqrt())
                .sum();
            let recorded: f64 = row[&format!("auv{auv}_surfaced_km")].parse().unwrap();
            assert!((surfaced_km - recorded).abs() < 1e-6, "episode {episode} auv:{auv}: {surfaced_km} vs {recorded}");
        }
    }
}

#[test]
fn untraced_runs_have_no_tracks_and_trace_episodes_bounds_them() {
    let tmp = tempfile::tempdir().unwrap();
    let off = run_scenario(tmp.path(), "off", "episodes = 2\n", &["--transport", "inproc", "--no-trace"]);
    for file in ["trace.jsonl", "tracks.csv", "replay.html", "map-episode-0.png"] {
        assert!(!off.join(file).exists(), "{file} written without the trace");
    }
    assert!(summary(&off).get("tracks_hash").is_none());
    // Only the first two episodes traced; the results are those of a full trace.
    let text = "episodes = 5\n[current]\nsd_x = 0.05\nsd_y = 0.05\n";
    let all = run_scenario(tmp.path(), "all", text, &["--transport", "inproc"]);
    let two =
        run_scenario(tmp.path(), "two", &format!("{text}[run]\ntrace_episodes = 2\n"), &["--transport", "inproc"]);
    assert_eq!(read(&all, "episodes.csv"), read(&two, "episodes.csv"));
    let csv = String::from_utf8(read(&two, "tracks.csv")).unwrap();
    assert_eq!(tracks::csv_episodes(&csv), vec![(0, 0), (0, 1)]);
    let full = String::from_utf8(read(&all, "tracks.csv")).unwrap();
    assert!(full.starts_with(&csv), "the traced episodes' points are the same");
    let trace = String::from_utf8(read(&two, "trace.jsonl")).unwrap();
    assert!(trace.lines().all(|l| l.contains("\"episode\":0,") || l.contains("\"episode\":1,")));
    // The same over iceoryx2.
    let ipc = run_scenario(tmp.path(), "two-ipc", &format!("{text}[run]\ntrace_episodes = 2\n"), &[]);
    assert_eq!(read(&ipc, "tracks.csv"), read(&two, "tracks.csv"));
    assert_eq!(read(&ipc, "trace.jsonl"), read(&two, "trace.jsonl"));
    // A bad limit is refused.
    let path = tmp.path().join("zero.toml");
    std::fs::write(&path, "[run]\ntrace_episodes = 0\n").unwrap();
    refused(&["run", path.to_str().unwrap(), "--transport", "inproc"], "run.trace_episodes");
}

#[test]
fn show_draws_a_traced_episode_and_refuses_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let text = "episodes = 4\n[current]\nsd_x = 0.05\nsd_y = 0.05\n[run]\ntrace_episodes = 3\n";
    let out = run_scenario(tmp.path(), "run", text, &["--transport", "inproc"]);
    let d = out.to_str().unwrap();
    let o = auvsim(&["show", d, "--episode", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = out.join("map-episode-2.png");
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        format!("{}\n{}\n", png.display(), out.join("map-episode-2.svg").display())
    );
    assert_eq!(&read(&out, "map-episode-2.png")[1..4], b"PNG");
    let svg = String::from_utf8(read(&out, "map-episode-2.svg")).unwrap();
    assert!(svg.contains("Mission map") && svg.contains("activity over simulated time"));
    // Into another folder.
    let elsewhere = tmp.path().join("maps");
    std::fs::create_dir(&elsewhere).unwrap();
    let o = auvsim(&["show", d, "--episode", "1", "--out", elsewhere.to_str().unwrap()]);
    assert!(o.status.success() && elsewhere.join("map-episode-1.svg").exists(), "{}", stderr(&o));

    refused(&["show", tmp.path().join("nothing").to_str().unwrap(), "--episode", "0"], "no such folder");
    refused(&["show", d, "--episode", "4"], "--episode 4: out of range (the run has 4 episode(s), 0 to 3)");
    refused(&["show", d, "--episode", "3"], "--episode 3: not traced (the traced episodes are 0 to 2");
    refused(&["show", d, "--episode", "0", "--cell", "1"], "--cell 1: out of range");
    // issue 23: `show --out` makes a missing folder (as `run --out` does);
    // one it cannot make (a file is in the way) is still refused.
    let nope = tmp.path().join("nope");
    let o = auvsim(&["show", d, "--episode", "0", "--out", nope.to_str().unwrap()]);
    assert!(o.status.success() && nope.join("map-episode-0.svg").exists(), "{}", stderr(&o));
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    refused(&["show", d, "--episode", "0", "--out", file.to_str().unwrap()], "cannot create the folder");
    refused(&["show", tmp.path().to_str().unwrap(), "--episode", "0"], "not the folder of a run");
    let off = run_scenario(tmp.path(), "off", "episodes = 1\n", &["--transport", "inproc", "--no-trace"]);
    refused(&["show", off.to_str().unwrap(), "--episode", "0"], "no tracks.csv");
    // Nothing was written by a refusal.
    assert!(!out.join("map-episode-3.png").exists() && !out.join("map-episode-4.png").exists());
}

#[test]
fn experiment_tracks_are_off_by_default_and_change_no_result() {
    let tmp = tempfile::tempdir().unwrap();
    let config = format!("{}/configs/experiments/fig7-wifi-range.toml", env!("CARGO_MANIFEST_DIR"));
    let run = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut args = vec!["experiment", &config, "--runs", "3", "--transport", "inproc", "--quiet", "--out"];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        let o = auvsim(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    };
    let plain = run("plain", &[]);
    assert!(!plain.join("tracks.csv").exists() && !plain.join("replay.html").exists());
    let traced = run("traced", &["--tracks", "2"]);
    for file in ["summary.csv", "episodes.csv"] {
        assert_eq!(read(&plain, file), read(&traced, file), "{file}");
    }
    let csv = String::from_utf8(read(&traced, "tracks.csv")).unwrap();
    let cells = 16 * 5;
    let expected: Vec<(u32, u32)> = (0..cells).flat_map(|c| [(c, 0), (c, 1)]).collect();
    assert_eq!(tracks::csv_episodes(&csv), expected, "the first two episodes of every cell");
    assert!(read(&traced, "replay.html").len() > 10_000);
    // A map of one cell's episode.
    let o = auvsim(&["show", traced.to_str().unwrap(), "--cell", "17", "--episode", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(traced.join("map-cell-17-episode-1.png").exists());
    refused(&["show", traced.to_str().unwrap(), "--cell", "80", "--episode", "0"], "--cell 80: out of range");
    refused(&["show", traced.to_str().unwrap(), "--cell", "3", "--episode", "2"], "not traced");
    refused(&["experiment", &config, "--tracks", "0", "--transport", "inproc"], "--tracks");
    let resumed = tmp.path().join("resumed");
    refused(
        &[
            "experiment",
            &config,
            "--tracks",
            "1",
            "--resume",
            "--transport",
            "inproc",
            "--out",
            resumed.to_str().unwrap(),
        ],
        "--tracks cannot be combined with --resume",
    );
}
