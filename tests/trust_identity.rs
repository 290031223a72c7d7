//! Trust II (issue 21), classes 1–3: a federate cannot speak for another,
//! a message the protocol does not allow ends the run naming its sender,
//! and the first violation's process is the one named, everywhere.
//!
//! Each case is an outside ocean (tests/hostile/impostor_ocean.py, on the
//! Python SDK) that breaks the contract in one way. The Python tests need
//! the project's venv (`python/setup-venv.sh`); without it they say so and
//! pass, unless `AUVSIM_REQUIRE_PYTHON=1`.

mod common;

use auvsim_ipc::cleanup::files_with_prefix;
use common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Table I as configs/scripted-current.toml has it, with `episodes`
/// episodes and the current `current` (a TOML table body).
fn table1(dir: &Path, episodes: u32, current: &str) -> PathBuf {
    let plan = repo().join("configs/table1.plan");
    let text = format!(
        "name = \"trust-identity\"\nseed = 1\nepisodes = {episodes}\n\n[team]\nstart = [[1.0, 3.0], [1.0, 3.0]]\n\n\
         [plan]\nfile = \"{}\"\n\n[current]\n{current}\n",
        plan.display()
    );
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).unwrap();
    path
}

const SCRIPTED: &str = "model = \"scripted\"\n\n[[current.script]]\nauv = 1\nsurfacing = 1\ndx = 0.128\ndy = -0.031\n";

/// A run of `scenario` with the impostor ocean in `mode`; the output and the out folder.
fn impostor(py: &Path, dir: &Path, scenario: &Path, mode: &str, extra: &[&str]) -> (Output, PathBuf) {
    let out = dir.join(format!("out-{mode}"));
    let prefix = format!("auvsimtest_trust_{}_{}_", mode.replace('-', "_"), std::process::id());
    let ocean = format!("ocean={} tests/hostile/impostor_ocean.py --mode {mode}", py.display());
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--prefix",
        &prefix,
        "--federate",
        &ocean,
    ];
    args.extend_from_slice(extra);
    let o = Command::new(bin_dir().join("auvsim")).args(&args).current_dir(repo()).output().expect("run auvsim");
    assert_eq!(files_with_prefix(&prefix), Vec::<PathBuf>::new(), "{mode}: shared-memory files left");
    assert_eq!(processes_mentioning(&prefix), Vec::<u32>::new(), "{mode}: processes left");
    (o, out)
}

/// The run failed (exit 1); its final `error:` line and summary.json's
/// reason both contain every needle and none of `not`.
fn failed_naming(o: &Output, out: &Path, needles: &[&str], not: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let last = err.lines().rfind(|l| l.starts_with("error: ")).unwrap_or_default().to_string();
    let reason = summary(out)["reason"].as_str().unwrap_or_default().to_string();
    for text in [&last, &reason] {
        for n in needles {
            assert!(text.contains(n), "expected `{n}` in: {text}\n(stderr: {err})");
        }
        for n in not {
            assert!(!text.contains(n), "did not expect `{n}` in: {text}");
        }
    }
}

/// The case: an ocean that adds one LINKED message to its first
/// SURFACED reply made the run exit 0 with another team completion. Only
/// wifi may send LINKED: the run fails naming the ocean.
#[test]
fn an_ocean_that_sends_linked_fails_the_run_naming_the_ocean() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    for (k, current) in ["model = \"none\"", SCRIPTED].into_iter().enumerate() {
        let dir = tmp.path().join(k.to_string());
        std::fs::create_dir(&dir).unwrap();
        let scenario = table1(&dir, 3, current);
        let (o, out) = impostor(&py, &dir, &scenario, "linked", &[]);
        failed_naming(&o, &out, &["a malformed message from ocean", "linked", "only wifi sends it"], &[]);
    }
}

/// The same LINKED, every message of the sample claiming to come from
/// wifi: the sample came on the ocean process's publisher, so the ocean
/// is named, not wifi.
#[test]
fn an_ocean_posing_as_wifi_is_named() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let scenario = table1(tmp.path(), 3, SCRIPTED);
    let (o, out) = impostor(&py, tmp.path(), &scenario, "linked-as-wifi", &[]);
    failed_naming(&o, &out, &["protocol violation by ocean", "the ocean process", "in the name of wifi"], &[]);
}

/// A hello in the planner's name from another process named the planner
/// ("planner answered round …"); now the impostor is named.
#[test]
fn a_hello_in_the_planners_name_names_the_impostor() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let scenario = table1(tmp.path(), 3, SCRIPTED);
    let (o, out) = impostor(&py, tmp.path(), &scenario, "hello-planner", &[]);
    failed_naming(&o, &out, &["protocol violation by ocean", "in the name of planner"], &["planner answered"]);
}

/// A done sample in the planner's name, from the ocean's publisher in a
/// later round, is refused naming the ocean.
#[test]
fn a_done_sample_in_the_planners_name_is_refused() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let scenario = table1(tmp.path(), 3, SCRIPTED);
    let (o, out) = impostor(&py, tmp.path(), &scenario, "done-planner", &[]);
    failed_naming(&o, &out, &["protocol violation by ocean", "in the name of planner"], &["planner answered"]);
}

/// 1 000 000 SURFACED messages in one round gave exit 0 and hundreds of
/// MB of `unexpected` trace lines. The protocol bounds the messages of one
/// slot in one sample: the run fails naming the ocean, and writes little.
#[test]
fn a_flood_of_messages_fails_the_run_and_writes_little() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let scenario = table1(tmp.path(), 3, SCRIPTED);
    // A long round budget: the Python ocean itself takes seconds to build the flood.
    let (o, out) = impostor(&py, tmp.path(), &scenario, "flood", &["--round-timeout-ms", "60000"]);
    failed_naming(&o, &out, &["protocol violation by ocean", "more than 24 messages for episode slot"], &[]);
    let written: u64 = walk(&out).iter().map(|p| p.metadata().unwrap().len()).sum();
    assert!(written < 5_000_000, "the failed run wrote {written} bytes");
}

/// When the clock rejects the ocean's bad `sent_to` at the first round,
/// an AUV still sending to a peer the clock had shut down was named
/// ("auv:1: messages to wifi were not delivered") in 4 of 4 runs. The
/// first violation's process is the one named, in every run.
#[test]
fn the_clock_names_the_ocean_for_its_bad_sent_to_not_a_peer() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let scenario = table1(tmp.path(), 64, SCRIPTED);
    for k in 0..3 {
        let dir = tmp.path().join(k.to_string());
        std::fs::create_dir(&dir).unwrap();
        let (o, out) = impostor(&py, &dir, &scenario, "sent-to", &[]);
        failed_naming(&o, &out, &["clock: ocean: a report: field `sent_to`"], &["auv:", "not delivered"]);
        let errors: Vec<_> = walk(&out.join("parts"))
            .into_iter()
            .filter(|p| p.extension().is_some_and(|e| e == "error") && !p.ends_with("clock.error"))
            .collect();
        assert!(errors.is_empty(), "run {k}: other processes blamed themselves: {errors:?}");
    }
}

/// Every file below `dir`.
fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            files.extend(walk(&p));
        } else {
            files.push(p);
        }
    }
    files
}
