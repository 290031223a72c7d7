//! The leftovers of issue 23 ("what a person sees"), at the binary: an
//! experiment's traced cells carry the lost-vehicle records a plain run
//! carries (one step of every run's output, not two copies), and the replay
//! page draws a vehicle's loss (map cross, strip mark, label) where and when
//! tracks.csv says.

mod common;
use auvsim_core::tracks::{self, TrackEvent};
use common::browser::{self, summary_of};
use common::*;
use std::path::{Path, PathBuf};

/// A one-cell experiment over the default mission whose fault plan kills
/// auv:2 at 12000 s of episode 0, with two runs (so episode 1 has lost it
/// from the start).
fn kill_experiment(dir: &Path) -> PathBuf {
    let plan = repo().join("configs/table1.plan");
    let text = format!(
        "id = \"K\"\nfigure = \"Fig. K\"\ntitle = \"a kill under an experiment\"\nruns = 2\nseed = 1\n\
         policies = [\"R-GOTO\"]\nfallback = \"R-SATELLITE\"\n\
         [base.plan]\nfile = {plan:?}\n\
         [base.current]\nmodel = \"gaussian\"\nsd_x = 0.05\nsd_y = 0.05\n\
         [base.run]\non_vehicle_loss = \"continue\"\n\
         [[base.faults]]\ntarget = \"auv:2\"\nkind = \"kill\"\nat = \"12000s\"\n\
         [[vary]]\nparam = \"S\"\nlabel = \"satellite cost S (s)\"\nunit = \"s\"\n\
         keys = [\"constants.satellite_cost_s\"]\nfrom = 600.0\nto = 600.0\nstep = 600.0\n"
    );
    let path = dir.join("kill-experiment.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn an_experiments_traced_cells_carry_the_lost_vehicle_on_both_transports() {
    let tmp = tempfile::tempdir().unwrap();
    let config = kill_experiment(tmp.path());
    let mut tracks_of = Vec::new();
    for transport in ["iceoryx2", "inproc"] {
        let out = tmp.path().join(transport);
        let o = auvsim(&[
            "experiment",
            config.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--tracks",
            "2",
            "--transport",
            transport,
            "--quiet",
        ]);
        assert!(o.status.success(), "{transport}: {}", stderr(&o));
        let csv = std::fs::read_to_string(out.join("tracks.csv")).unwrap();
        let mut lost = Vec::new();
        for episode in 0..2 {
            let pts = tracks::read_csv_episode(&csv, 0, episode).unwrap();
            lost.extend(
                pts.iter().filter(|p| p.track.event == TrackEvent::Lost).map(|p| (episode, p.track.auv, p.t_us)),
            );
        }
        assert_eq!(
            lost,
            vec![(0, 2, 12_000_000_000), (1, 2, 0)],
            "{transport}: tracks.csv's lost rows (episode, vehicle, t_us)"
        );
        // The page's trace lines hold the planner's `lost` event with its reason.
        let page = std::fs::read_to_string(out.join("replay.html")).unwrap();
        for reason in [
            "auv:2 is lost: killed by the fault plan at 12000 s",
            "auv:2 is lost: killed by the fault plan in episode 0; its process is gone",
        ] {
            assert!(page.contains(reason), "{transport}: replay.html has no trace line `{reason}`");
        }
        tracks_of.push(csv);
    }
    assert_eq!(tracks_of[0], tracks_of[1], "tracks.csv differs between the transports");
}

/// The kill-auv2 example on the in-process transport; its page, and its
/// episode's points from tracks.csv.
fn kill_run(dir: &Path) -> (PathBuf, String) {
    let config = repo().join("configs/faults/kill-auv2.toml");
    let out = dir.join("kill");
    let o =
        auvsim(&["run", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--transport", "inproc"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("tracks.csv")).unwrap();
    (out.join("replay.html"), csv)
}

fn inside(p: &serde_json::Value, b: &serde_json::Value) -> bool {
    let (x, y) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
    let b: Vec<f64> = b.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    x >= b[0] && x <= b[0] + b[2] && y >= b[1] && y <= b[1] + b[3]
}

#[test]
fn the_replay_page_draws_a_lost_vehicle_where_and_when_it_was_lost() {
    let Some(browser) = browser::chromium_or_skip("the_replay_page_draws_a_lost_vehicle_where_and_when_it_was_lost")
    else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let (page, csv) = kill_run(tmp.path());
    let url = |query: &str| format!("file://{}?{query}", page.display());
    for (episode, at_us) in [(0u32, 12_000_000_000i64), (1, 0)] {
        let pts = tracks::read_csv_episode(&csv, 0, episode).unwrap();
        let loss = pts.iter().find(|p| p.track.event == TrackEvent::Lost).expect("tracks.csv has the loss");
        assert_eq!((loss.track.auv, loss.t_us), (2, at_us));
        let end_us = pts.iter().map(|p| p.t_us).max().unwrap();

        // At the end of the episode: the cross on the map at the loss's
        // point, the mark on auv:2's strip at its time, a label naming it.
        let s = summary_of(&browser, &url(&format!("episode={episode}&t={}", end_us as f64 / 1e6)));
        assert_eq!(s["errors"], serde_json::json!([]), "episode {episode}: {s}");
        let lost = s["lost"].as_array().unwrap_or_else(|| panic!("episode {episode}: no `lost` in {s}"));
        assert_eq!(lost.len(), 1, "episode {episode}: {s}");
        let l = &lost[0];
        assert_eq!((l["auv"].as_u64(), l["t_us"].as_i64()), (Some(2), Some(at_us)), "episode {episode}: {l}");
        let (x, y) = (l["x_km"].as_f64().unwrap(), l["y_km"].as_f64().unwrap());
        assert!(
            (x - loss.track.x).abs() < 1e-6 && (y - loss.track.y).abs() < 1e-6,
            "episode {episode}: drawn at ({x}, {y}) km, tracks.csv says ({}, {})",
            loss.track.x,
            loss.track.y
        );
        assert_eq!(l["on_map"], true, "episode {episode}: the cross is on the map by the end: {l}");
        assert!(inside(&l["map_px"], &s["map_box"]), "episode {episode}: the cross {l} is outside the map {s}");
        assert!(inside(&l["strip_px"], &s["strip_box"]), "episode {episode}: the strip mark {l} is off the strips {s}");
        // The strip mark is at the loss's time: its x is t / end of the strip's width.
        let sb: Vec<f64> = s["strip_box"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let want = sb[0] + sb[2] * at_us as f64 / s["end_us"].as_f64().unwrap();
        let got = l["strip_px"][0].as_f64().unwrap();
        assert!((got - want).abs() < 0.5, "episode {episode}: the strip mark is at x {got}, the loss's time at {want}");
        let labels: Vec<&str> = s["labels"].as_array().unwrap().iter().map(|b| b["text"].as_str().unwrap()).collect();
        assert!(labels.contains(&"auv:2 lost"), "episode {episode}: no `auv:2 lost` label among {labels:?}");

        if at_us > 0 {
            // Before the loss: nothing on the map yet, the strip mark already.
            let s = summary_of(&browser, &url(&format!("episode={episode}&t={}", (at_us - 1_000_000) as f64 / 1e6)));
            let l = &s["lost"][0];
            assert_eq!(l["on_map"], false, "before the loss the map shows no cross: {s}");
            assert!(inside(&l["strip_px"], &s["strip_box"]), "{s}");
            let labels: Vec<&str> =
                s["labels"].as_array().unwrap().iter().map(|b| b["text"].as_str().unwrap()).collect();
            assert!(!labels.contains(&"auv:2 lost"), "a loss labelled before it happened: {labels:?}");
        }
    }
}

/// `recover` rebuilds a co-sim run's outputs from its part files, and the
/// loss records are part of that output too (a guard on the one step: the
/// records left `write_run` for `RunOutput::record_losses`, which `recover`
/// calls itself).
#[test]
fn a_recovered_run_keeps_its_lost_vehicle_records() {
    let tmp = tempfile::tempdir().unwrap();
    let config = repo().join("configs/faults/kill-auv2.toml");
    let out = tmp.path().join("kill");
    let o = auvsim(&["run", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |f: &str| std::fs::read(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    let (trace, tracks) = (read("trace.jsonl"), read("tracks.csv"));
    assert_eq!(String::from_utf8_lossy(&trace).matches("\"event\":\"lost\"").count(), 3);
    // The launcher "died" before its results: recover rebuilds them.
    for f in ["summary.json", "trace.jsonl", "tracks.csv"] {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    let o = auvsim(&["recover", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read("trace.jsonl"), trace, "the recovered trace.jsonl differs from the run's");
    assert_eq!(read("tracks.csv"), tracks, "the recovered tracks.csv differs from the run's");
}
