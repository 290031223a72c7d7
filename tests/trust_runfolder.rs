//! Issue 21, classes 4, 5 and 10, through the binary as a user runs it:
//! a run folder reproduces its run (scenario.toml, `--resume`, checksummed
//! part and cell files), a file runs no code unasked (`--allow-federates`,
//! `check` lists commands), and refusals create nothing and print one clean line.

mod common;

use common::*;
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// An "outside" ocean that is the built-in federate behind a script which
/// leaves `marker` behind: proof that the command ran.
fn marker_ocean(dir: &Path, marker: &Path) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let script = dir.join("ocean.sh");
    let fed = bin_dir().join("auvsim-federate");
    std::fs::write(&script, format!("#!/bin/sh\ntouch '{}'\nexec '{}' \"$@\"\n", marker.display(), fed.display()))
        .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    script
}

/// A scenario file of 2 episodes whose `[federates]` names `command` as the ocean.
fn scenario_with_federate(dir: &Path, command: &Path) -> PathBuf {
    let path = dir.join("fed.toml");
    std::fs::write(&path, format!("episodes = 2\n[federates]\nocean = \"{}\"\n", command.display())).unwrap();
    path
}

/// A small experiment (6 cells × 5 runs) whose plan is the file `team.plan` beside it.
fn small_experiment(dir: &Path) -> PathBuf {
    std::fs::copy(repo().join("configs/table1.plan"), dir.join("team.plan")).unwrap();
    let path = dir.join("small.toml");
    std::fs::write(
        &path,
        r#"id = "T"
figure = "test"
title = "a small grid"
runs = 5
seed = 3
policies = ["R-GOTO", "R-STAR-GOTO"]
fallback = "R-SATELLITE"

[base.plan]
file = "team.plan"

[base.current]
model = "gaussian"
mean_x = 1.0
sd_x = 0.05

[base.run]
trace = false

[[vary]]
param = "S"
label = "S (s)"
keys = ["constants.satellite_cost_s"]
from = 0.0
to = 300.0
step = 150.0
"#,
    )
    .unwrap();
    path
}

fn experiment_ok(args: &[&str]) {
    let o = auvsim(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
}

// ---- class 4: a run folder reproduces its run ----

#[test]
fn a_run_folders_scenario_carries_the_outside_federates_of_the_command_line() {
    let tmp = tempfile::tempdir().unwrap();
    let marker = tmp.path().join("ran");
    let ocean = marker_ocean(tmp.path(), &marker);
    let out = tmp.path().join("out");
    let flag = format!("ocean={}", ocean.display());
    let o = auvsim(&["run", "--episodes", "2", "--out", s(&out), "--quiet", "--federate", &flag]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(marker.exists(), "the outside ocean ran");
    let written = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    assert!(written.contains("[federates]") && written.contains(&ocean.display().to_string()), "{written}");

    // Re-running the folder's scenario runs the same outside ocean (asked
    // for explicitly) and gives the same numbers.
    std::fs::remove_file(&marker).unwrap();
    let again = tmp.path().join("again");
    let o = auvsim(&["run", s(&out.join("scenario.toml")), "--out", s(&again), "--quiet", "--allow-federates"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(marker.exists(), "the re-run used the outside ocean again");
    assert_eq!(std::fs::read(out.join("episodes.csv")).unwrap(), std::fs::read(again.join("episodes.csv")).unwrap());
    assert!(summary(&again)["processes"].to_string().contains("ocean (outside: "));
}

#[test]
fn resume_refuses_a_plan_file_that_changed_since_the_run_began() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = small_experiment(tmp.path());
    let out = tmp.path().join("out");
    experiment_ok(&["experiment", s(&exp), "--out", s(&out), "--quiet", "--transport", "inproc"]);
    // As if it had been interrupted after the first cells.
    for f in ["summary.csv", "summary.json", "episodes.csv", "cells/00004.json", "cells/00005.json"] {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    let plan = tmp.path().join("team.plan");
    let edited = std::fs::read_to_string(&plan).unwrap().replacen("7", "6", 1);
    std::fs::write(&plan, edited).unwrap();
    let o = auvsim(&["experiment", s(&exp), "--out", s(&out), "--quiet", "--transport", "inproc", "--resume"]);
    assert_refused(&o, &["--resume", "team.plan", "changed"]);
    assert!(!out.join("summary.csv").exists(), "nothing was written from a mix of two plans");
}

#[test]
fn resume_with_unchanged_inputs_still_completes_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = small_experiment(tmp.path());
    let out = tmp.path().join("out");
    let args = ["experiment", s(&exp), "--out", s(&out), "--quiet", "--transport", "inproc"];
    experiment_ok(&args);
    let reference = std::fs::read(out.join("summary.csv")).unwrap();
    for f in ["summary.csv", "summary.json", "episodes.csv", "cells/00001.json"] {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    let mut resume = args.to_vec();
    resume.push("--resume");
    experiment_ok(&resume);
    assert_eq!(std::fs::read(out.join("summary.csv")).unwrap(), reference);
}

/// A co-sim run of 4 episodes whose launcher "died" before the results:
/// summary.json removed, so `recover` may rebuild it.
fn recoverable_run(dir: &Path) -> PathBuf {
    let out = run_scenario(dir, "rec", "episodes = 4\n[run]\ntrace = false\n", &[]);
    std::fs::remove_file(out.join("summary.json")).unwrap();
    out
}

#[test]
fn recover_refuses_a_part_file_with_an_edited_number() {
    let tmp = tempfile::tempdir().unwrap();
    let out = recoverable_run(tmp.path());
    let path = out.join("parts/auv-1.stats.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let at = lines[1].find("\"completion_us\":").expect("a completion field") + "\"completion_us\":".len();
    let mut edited = lines[1].to_string();
    edited.insert(at, '9');
    let mut all: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    all[1] = edited;
    std::fs::write(&path, all.join("\n") + "\n").unwrap();
    let o = auvsim(&["recover", s(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("auv-1.stats.jsonl line 2"), "{err}");
    assert_eq!(err.lines().filter(|l| l.starts_with("error")).count(), 1, "{err}");
    assert!(!out.join("summary.json").exists(), "no results from an edited part");
}

#[test]
fn recover_refuses_an_episode_outside_the_runs_range() {
    let tmp = tempfile::tempdir().unwrap();
    let out = recoverable_run(tmp.path());
    // Every process "reports" episode 99 999 of a 4-episode run.
    for e in std::fs::read_dir(out.join("parts")).unwrap().flatten() {
        let p = e.path();
        if !p.to_string_lossy().ends_with(".stats.jsonl") {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        let last = text.lines().last().unwrap().to_string();
        let forged = last.replacen("\"episode\":3", "\"episode\":99999", 1);
        assert_ne!(forged, last);
        std::fs::write(&p, format!("{text}{forged}\n")).unwrap();
    }
    let o = auvsim(&["recover", s(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("stats.jsonl line 5"), "{err}");
    assert!(!out.join("summary.json").exists());
}

#[test]
fn merge_refuses_a_cell_file_with_an_edited_number() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = small_experiment(tmp.path());
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for (dir, shard) in [(&a, "0/2"), (&b, "1/2")] {
        experiment_ok(&["experiment", s(&exp), "--out", s(dir), "--quiet", "--transport", "inproc", "--shard", shard]);
    }
    let cell = a.join("cells/00002.json");
    let text = std::fs::read_to_string(&cell).unwrap();
    let at = text.find("\"completion_us\":").unwrap() + "\"completion_us\":".len();
    let mut edited = text.clone();
    edited.insert(at, '9');
    std::fs::write(&cell, edited).unwrap();
    let merged = tmp.path().join("merged");
    let o = auvsim(&["merge", s(&a), s(&b), "--out", s(&merged)]);
    assert_refused(&o, &["00002.json", "checksum"]);
    assert!(!merged.join("summary.csv").exists());
}

// ---- class 5: files run no code unasked ----

#[test]
fn a_scenarios_federates_run_only_with_allow_federates() {
    let tmp = tempfile::tempdir().unwrap();
    let marker = tmp.path().join("ran");
    let ocean = marker_ocean(tmp.path(), &marker);
    let file = scenario_with_federate(tmp.path(), &ocean);
    let out = tmp.path().join("out");
    let o = auvsim(&["run", s(&file), "--out", s(&out), "--quiet"]);
    assert_refused(&o, &["federates.ocean", "--allow-federates"]);
    assert!(!marker.exists(), "the file's command ran unasked");
    assert!(!out.exists(), "a refusal creates no out folder");

    let o = auvsim(&["run", s(&file), "--out", s(&out), "--quiet", "--allow-federates"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(marker.exists(), "asked for, the command runs");
}

#[test]
fn explore_replay_runs_no_command_from_its_file_unasked() {
    let tmp = tempfile::tempdir().unwrap();
    let marker = tmp.path().join("ran");
    let ocean = marker_ocean(tmp.path(), &marker);
    let file = scenario_with_federate(tmp.path(), &ocean);
    let o = auvsim(&["explore", "--replay", s(&file), "--quiet"]);
    assert_refused(&o, &["federates.ocean", "--allow-federates"]);
    assert!(!marker.exists(), "explore --replay ran the file's command");
}

#[test]
fn an_experiments_federates_run_only_with_allow_federates() {
    let tmp = tempfile::tempdir().unwrap();
    let marker = tmp.path().join("ran");
    let ocean = marker_ocean(tmp.path(), &marker);
    let exp = small_experiment(tmp.path());
    let text = std::fs::read_to_string(&exp).unwrap();
    std::fs::write(&exp, format!("{text}\n[base.federates]\nocean = \"{}\"\n", ocean.display())).unwrap();
    let out = tmp.path().join("out");
    let o = auvsim(&["experiment", s(&exp), "--out", s(&out), "--quiet", "--runs", "1"]);
    assert_refused(&o, &["federates.ocean", "--allow-federates"]);
    assert!(!marker.exists());
    assert!(!out.exists(), "a refusal creates no out folder");
}

#[test]
fn check_lists_every_command_a_scenario_would_run() {
    let tmp = tempfile::tempdir().unwrap();
    let file = scenario_with_federate(tmp.path(), Path::new("/opt/some ocean/bin/ocean --fast"));
    let o = auvsim(&["check", s(&file)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("ocean") && out.contains("/opt/some ocean/bin/ocean --fast"), "{out}");
    assert!(out.contains("--allow-federates"), "{out}");
}

// ---- class 10: refusals and messages ----

#[test]
fn refusals_of_execution_flags_create_no_out_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let cases: [&[&str]; 4] = [
        &["--federate", "boat=x"],
        &["--live", "--no-trace"],
        &["--transport", "inproc", "--federate", "ocean=x"],
        &["--federate", "ocean"],
    ];
    for (k, extra) in cases.iter().enumerate() {
        let out = tmp.path().join(format!("run-{k}"));
        let mut args = vec!["run", "--episodes", "1", "--out", s(&out), "--quiet"];
        args.extend_from_slice(extra);
        let o = auvsim(&args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(!out.exists(), "{extra:?}: the refusal created {}", out.display());
    }
    let exp = small_experiment(tmp.path());
    for (k, extra) in cases.iter().enumerate() {
        let out = tmp.path().join(format!("exp-{k}"));
        let mut args = vec!["experiment", s(&exp), "--runs", "1", "--out", s(&out), "--quiet"];
        args.extend_from_slice(extra);
        if extra.contains(&"--no-trace") {
            // experiments make no trace without --tracks
            args.retain(|a| *a != "--no-trace");
        }
        let o = auvsim(&args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(!out.exists(), "{extra:?}: the refusal created {}", out.display());
    }
}

#[test]
fn an_invalid_prefix_is_refused_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let long = "p".repeat(300);
    for prefix in ["../../etc/", "", long.as_str(), "a b"] {
        let out = tmp.path().join("out");
        let o = auvsim(&["run", "--episodes", "1", "--out", s(&out), "--quiet", "--prefix", prefix]);
        assert_refused(&o, &["--prefix"]);
        assert!(!out.exists(), "`{prefix}`: the refusal created the out folder");
    }
}

#[test]
fn a_failed_run_prints_its_error_line_once() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = auvsim(&["run", "--episodes", "2", "--out", s(&out), "--quiet", "--federate", "ocean=exit 3"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().filter(|l| l.contains("error:")).count(), 1, "one error line: {err}");
    assert!(err.contains("ocean"), "{err}");
}

#[test]
fn control_characters_of_a_scenario_name_are_escaped() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("name.toml");
    std::fs::write(&file, "name = \"evil\\u001b[2J\\u0007bell\\rback\"\nepisodes = 1\n").unwrap();
    let out = tmp.path().join("out");
    let o = auvsim(&["run", s(&file), "--out", s(&out), "--transport", "inproc"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for stream in [&o.stdout, &o.stderr] {
        assert!(!stream.iter().any(|b| matches!(b, 0x1b | 0x07 | b'\r')), "{}", String::from_utf8_lossy(stream));
    }
    assert!(String::from_utf8_lossy(&o.stdout).contains("evil"));
}

#[test]
fn a_plan_error_echoes_no_huge_token_and_no_nul() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("plan.toml");
    let token = "x".repeat(5_000_000);
    std::fs::write(&file, format!("[plan]\ninline = \"\"\"\nAUV 1\nINITIAL\n{token}\\u0000 1 2\nEND\n\"\"\"\n"))
        .unwrap();
    let o = auvsim(&["check", s(&file)]);
    let err = stderr(&o);
    assert_refused(&o, &["plan"]);
    assert!(err.len() < 4000, "{} bytes of error", err.len());
    assert!(!o.stderr.contains(&0u8), "a NUL byte reached the terminal");
    assert!(err.contains('…'), "the long token is shown truncated: {err}");
}

#[test]
fn a_failing_clock_leaves_its_error_for_the_launcher_to_print_once() {
    // The launcher quotes parts/clock.error in its own `error:` line; the
    // clock printing it too made every such failure print it twice. (Here
    // the run folder has no campaign.json.)
    let tmp = tempfile::tempdir().unwrap();
    let o = std::process::Command::new(bin_dir().join("auvsim-clock"))
        .args(["--run-dir", s(tmp.path()), "--prefix", "auvsimtest_noclock_"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let written = std::fs::read_to_string(tmp.path().join("parts/clock.error"))
        .unwrap_or_else(|e| panic!("{e}: {} {}", o.status, stderr(&o)));
    assert!(!written.trim().is_empty(), "the reason is left for the launcher");
    assert!(!stderr(&o).contains("error:"), "the clock printed the error the launcher will print: {}", stderr(&o));
}

#[test]
fn recover_refuses_a_correctly_sealed_episode_outside_the_runs_range() {
    // Even with the checksum chain recomputed, a record outside the run is refused.
    let tmp = tempfile::tempdir().unwrap();
    let out = recoverable_run(tmp.path());
    for e in std::fs::read_dir(out.join("parts")).unwrap().flatten() {
        let p = e.path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if !name.ends_with(".stats.jsonl") {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        let mut jsons: Vec<String> = text.lines().map(|l| l.rsplit_once('\t').unwrap().0.to_string()).collect();
        let forged = jsons.last().unwrap().replacen("\"episode\":3", "\"episode\":99999", 1);
        jsons.push(forged);
        let refs: Vec<&str> = jsons.iter().map(String::as_str).collect();
        let campaign = auvsim_ipc::parts::campaign_sum(&out).unwrap();
        std::fs::write(&p, auvsim_ipc::parts::sealed(&name, &campaign, &refs)).unwrap();
    }
    let o = auvsim(&["recover", s(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("line 5") && err.contains("episode 99999") && err.contains("not in this run"), "{err}");
    assert!(!out.join("summary.json").exists());
}

#[test]
fn recover_refuses_a_run_folder_whose_scenario_or_campaign_was_edited() {
    let tmp = tempfile::tempdir().unwrap();
    let out = recoverable_run(tmp.path());
    // The seed of summary.json comes from scenario.toml: an edit there is refused.
    let path = out.join("scenario.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replacen("seed = 1\n", "seed = 2\n", 1)).unwrap();
    assert_refused(&auvsim(&["recover", s(&out)]), &["scenario.toml", "campaign.json"]);
    std::fs::write(&path, &text).unwrap();
    // campaign.json edited alike (here: only its bytes) no longer seals the parts.
    let campaign = out.join("campaign.json");
    let mut bytes = std::fs::read(&campaign).unwrap();
    bytes.push(b'\n');
    std::fs::write(&campaign, bytes).unwrap();
    let o = auvsim(&["recover", s(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("line 1") && err.contains("checksum"), "{err}");
    assert!(!out.join("summary.json").exists());
}
