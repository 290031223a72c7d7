//! Issue 23, lost vehicles and the CLI, at the binary: a vehicle killed by
//! the fault plan shows in the trace, tracks.csv, summary.json, the printout,
//! the map and the page, identically on both transports; the example fault
//! scenarios run; `check` round-trips; `show` defaults; completions and man.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The launcher under test: `AUVSIM_TEST_BIN` (to run these tests against
/// another build, e.g. the branch's base) or this workspace's.
fn bin() -> PathBuf {
    match std::env::var_os("AUVSIM_TEST_BIN") {
        Some(p) => PathBuf::from(p),
        None => bin_dir().join("auvsim"),
    }
}

fn run(args: &[&str]) -> Output {
    Command::new(bin()).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().expect("run auvsim")
}

fn configs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs")
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn a_lost_vehicle_shows_in_every_output_identically_on_both_transports() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = configs().join("faults/kill-auv2.toml");
    let mut outs = Vec::new();
    for transport in ["iceoryx2", "inproc"] {
        let out = tmp.path().join(transport);
        let o = run(&["run", scenario.to_str().unwrap(), "--transport", transport, "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{transport}: {}", stderr(&o));
        let printed = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(
            printed.contains("lost vehicles    3: auv:2 in 3 of 3 episode(s), first in episode 0 at 12000 s"),
            "{transport}: {printed}"
        );
        outs.push((out, printed));
    }
    for f in ["episodes.csv", "trace.jsonl", "tracks.csv"] {
        assert_eq!(read(&outs[0].0.join(f)), read(&outs[1].0.join(f)), "{f} differs between the transports");
    }
    let out = &outs[0].0;
    // One trace event per lost vehicle and episode, with the reason.
    let trace = String::from_utf8(read(&out.join("trace.jsonl"))).unwrap();
    let lost: Vec<&str> = trace.lines().filter(|l| l.contains("\"event\":\"lost\"")).collect();
    assert_eq!(lost.len(), 3, "{lost:?}");
    assert!(lost[0].contains("\"episode\":0") && lost[0].contains("\"t_us\":12000000000"), "{}", lost[0]);
    assert!(
        lost[0].contains("\"federate\":\"planner\"") && lost[0].contains("auv:2 is lost: killed by the fault plan"),
        "{}",
        lost[0]
    );
    // The lost vehicle's own trace died with its process (tests/faults.rs).
    assert!(!trace.contains("\"federate\":\"auv:2\""));
    // One tracks.csv row each.
    let tracks = String::from_utf8(read(&out.join("tracks.csv"))).unwrap();
    let rows: Vec<&str> = tracks.lines().filter(|l| l.split(',').nth(6) == Some("lost")).collect();
    assert_eq!(rows.len(), 3, "{rows:?}");
    assert!(rows[0].starts_with("0,0,2,12000.000000,12000000000,"), "{}", rows[0]);
    // summary.json counts them, with why.
    let s = summary(out);
    let lv = s["lost_vehicles"].as_array().expect("lost_vehicles");
    assert_eq!(lv.len(), 3);
    assert_eq!(lv[0]["vehicle"], "auv:2");
    assert_eq!(lv[0]["t_s"], 12000.0);
    assert!(lv[0]["reason"].as_str().unwrap().contains("killed by the fault plan"));
    // The map says so, and the page carries the point and draws it.
    let svg = String::from_utf8_lossy(&read(&out.join("map-episode-0.svg"))).into_owned();
    assert!(svg.contains("auv:2 lost at 12000.0 s (fault plan)"), "the map names the loss");
    assert!(svg.lines().any(|l| l.trim() == "lost"), "the strip marks where auv:2's row ends");
    let page = String::from_utf8_lossy(&read(&out.join("replay.html"))).into_owned();
    assert!(page.contains("\"lost\"") && page.contains("e === \"lost\""), "the page has the loss and a marker for it");
}

#[test]
fn a_run_without_losses_says_nothing_of_them() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let text = "episodes = 2\n";
    let path = tmp.path().join("s.toml");
    std::fs::write(&path, text).unwrap();
    let o = run(&["run", path.to_str().unwrap(), "--transport", "inproc", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!String::from_utf8_lossy(&o.stdout).contains("lost vehicles"));
    assert!(summary(&out).get("lost_vehicles").is_none());
    assert!(!String::from_utf8(read(&out.join("trace.jsonl"))).unwrap().contains("\"event\":\"lost\""));
}

#[test]
fn every_example_fault_scenario_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let mut n = 0;
    for e in std::fs::read_dir(configs().join("faults")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let out = tmp.path().join(p.file_stem().unwrap());
        let o = run(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
        assert!(o.status.success(), "{}: {}", p.display(), stderr(&o));
        n += 1;
    }
    assert!(n >= 3, "a kill, a restart and an outage at least: {n}");
}

/// The TOML part of `check`'s output (its comments dropped).
fn resolved(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).lines().filter(|l| !l.starts_with('#')).collect::<Vec<_>>().join("\n")
}

#[test]
fn check_prints_toml_that_check_resolves_the_same() {
    let tmp = tempfile::tempdir().unwrap();
    let mut files: Vec<PathBuf> = Vec::new();
    for dir in [configs(), configs().join("faults")] {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(files.len() >= 5, "{files:?}");
    for (k, x) in files.iter().enumerate() {
        let first = run(&["check", x.to_str().unwrap()]);
        assert!(first.status.success(), "{}: {}", x.display(), stderr(&first));
        let head = String::from_utf8_lossy(&first.stdout).lines().next().unwrap_or_default().to_string();
        assert!(head.starts_with("# ") && head.contains(": ok"), "{}: {head}", x.display());
        let y = tmp.path().join(format!("y{k}.toml"));
        std::fs::write(&y, &first.stdout).unwrap();
        let again = run(&["check", y.to_str().unwrap()]);
        assert!(again.status.success(), "{} re-checked: {}", x.display(), stderr(&again));
        assert!(resolved(&first).contains("[constants]") || resolved(&first).contains("seed"), "{}", x.display());
        assert_eq!(resolved(&first), resolved(&again), "{} does not round-trip", x.display());
    }
}

#[test]
fn check_still_lists_every_command_a_scenario_would_run_as_comments() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("f.toml");
    std::fs::write(&path, "[federates]\nocean = \"/opt/ocean --fast\"\n").unwrap();
    let o = run(&["check", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out.lines().find(|l| l.contains("/opt/ocean --fast") && l.contains("would run")).expect("the command");
    assert!(line.starts_with('#') && line.contains("--allow-federates"), "{out}");
}

#[test]
fn show_defaults_to_episode_0_and_makes_its_out_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = run(&[
        "run",
        "configs/default.toml",
        "--episodes",
        "2",
        "--transport",
        "inproc",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let maps = tmp.path().join("maps/deeper");
    let o = run(&["show", out.to_str().unwrap(), "--out", maps.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(maps.join("map-episode-0.png").is_file() && maps.join("map-episode-0.svg").is_file());
}

#[test]
fn completions_and_the_man_page_come_from_the_cli() {
    for shell in ["bash", "zsh", "fish"] {
        let o = run(&["completions", shell]);
        assert!(o.status.success(), "{shell}: {}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains("auvsim") && text.contains("experiment") && text.contains("transport"), "{shell}");
    }
    let o = run(&["man"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = String::from_utf8_lossy(&o.stdout);
    assert!(page.starts_with(".ie") || page.contains(".TH auvsim"), "{page}");
    assert!(page.contains("completions") && page.contains("check"), "{page}");
    assert_refused(&run(&["completions", "cmd.exe"]), &["cmd.exe"]);
}

#[test]
fn a_failed_run_prints_no_negative_or_nan_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("abort.toml");
    std::fs::write(&path, "episodes = 2\n[[faults]]\ntarget = \"auv:2\"\nkind = \"kill\"\nat = \"12000s\"\n").unwrap();
    let out = tmp.path().join("out");
    let o = run(&["run", path.to_str().unwrap(), "--transport", "inproc", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let printed = String::from_utf8_lossy(&o.stdout);
    assert!(printed.contains("simulated/wall"), "{printed}");
    for bad in ["-0×", "NaN", "inf×", "-0.0"] {
        assert!(!printed.contains(bad), "`{bad}` in: {printed}");
    }
}
