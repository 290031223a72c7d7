//! Nothing lost, nothing silently wrong: graceful stops by any signal, a
//! watched clock, no leftovers after a SIGKILLed launcher, strict merges,
//! limits on what a launch may ask for, and one fault semantics on both
//! transports (issue 10).

mod common;
use auvsim_ipc::cleanup::files_with_prefix;
use common::*;
use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn kill(pid: u32, sig: &str) {
    assert!(Command::new("kill").args([sig, &pid.to_string()]).status().unwrap().success());
}

fn stats_lines(out: &Path, stem: &str) -> usize {
    std::fs::read_to_string(out.join(format!("parts/{stem}.stats.jsonl"))).map(|s| s.lines().count()).unwrap_or(0)
}

/// The (cell, episode) keys every process of the run wrote a stats line for.
fn finished_by_every_process(out: &Path) -> BTreeSet<(u64, u64)> {
    let mut common: Option<BTreeSet<(u64, u64)>> = None;
    for e in std::fs::read_dir(out.join("parts")).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.ends_with(".stats.jsonl") {
            continue;
        }
        let keys: BTreeSet<(u64, u64)> = std::fs::read_to_string(e.path())
            .unwrap()
            .lines()
            .map(|l| {
                // `JSON<TAB>checksum` (shared/ipc/src/parts.rs)
                let json = l.rsplit_once('\t').expect("every stats line is sealed").0;
                let v: serde_json::Value = serde_json::from_str(json).expect("every stats line is whole");
                (v["cell"].as_u64().unwrap(), v["episode"].as_u64().unwrap())
            })
            .collect();
        common = Some(match common {
            None => keys,
            Some(c) => c.intersection(&keys).copied().collect(),
        });
    }
    common.unwrap_or_default()
}

#[test]
fn every_stopping_signal_ends_the_run_in_order_and_keeps_every_finished_episode() {
    for (sig, code, words) in [("-INT", 130, "SIGINT"), ("-TERM", 143, "SIGTERM"), ("-HUP", 129, "SIGHUP")] {
        let mut run = LongRun::start(&format!("sig{}", &sig[1..]), &[]);
        run.wait_for_episodes(5);
        kill(run.launcher_pid(), sig);
        let (status, err) = run.finish_within(Duration::from_secs(10));
        assert_eq!(status, Some(code), "{sig}: {err}");
        assert!(err.contains(words), "{sig}: the message names the signal: {err}");
        assert_eq!(err.lines().filter(|l| l.starts_with("error")).count(), 1, "{sig}: one message: {err}");
        run.assert_nothing_left();
        let s = summary(&run.out);
        assert_eq!(s["complete"], false);
        // Every federate flushed every episode it finished, and all of
        // them (not one fewer, not one more) are kept.
        let every = finished_by_every_process(&run.out);
        assert!(every.len() >= 5, "{sig}: {} episodes", every.len());
        assert_eq!(s["episodes"].as_u64().unwrap() as usize, every.len(), "{sig}");
        for stem in ["auv-1", "auv-2", "ocean", "planner", "wifi", "satellite"] {
            assert_eq!(stats_lines(&run.out, stem), every.len(), "{sig}: {stem} finished more than it kept");
        }
        let csv = std::fs::read_to_string(run.out.join("episodes.csv")).unwrap();
        assert_eq!(csv.lines().count() - 1, every.len());
    }
}

#[test]
fn a_stopped_clock_is_named_by_the_launchers_watchdog() {
    let mut run = LongRun::start("clockstop", &["--round-timeout-ms", "500"]);
    run.wait_for_episodes(3);
    let clock = run.pid_of("clock");
    let stopped = Instant::now();
    kill(clock, "-STOP");
    let (status, err) = run.finish_within(Duration::from_secs(10));
    assert!(stopped.elapsed() < DETECTION, "detection took {:?}", stopped.elapsed());
    assert_eq!(status, Some(1), "{err}");
    assert!(err.contains("the clock") && err.contains("did not finish a round within 500 ms"), "{err}");
    run.assert_nothing_left();
    assert_eq!(summary(&run.out)["complete"], false);
}

#[test]
fn a_sigkilled_launcher_leaves_no_process_and_no_shared_memory_file() {
    let run = LongRun::start("launcherkill", &[]);
    run.wait_for_episodes(3);
    kill(run.launcher_pid(), "-KILL");
    // The children notice and end the run in order by themselves.
    let start = Instant::now();
    while !processes_mentioning(&run.prefix).is_empty() || !files_with_prefix(&run.prefix).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "left behind: {:?} {:?}",
            processes_mentioning(&run.prefix),
            files_with_prefix(&run.prefix)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // What every federate finished is on disk.
    assert!(finished_by_every_process(&run.out).len() >= 3);
}

#[test]
fn a_part_line_that_cannot_be_read_fails_the_merge_unless_it_is_a_torn_last_line() {
    let tmp = tempfile::tempdir().unwrap();
    let out = run_scenario(tmp.path(), "parts", "episodes = 4\n", &[]);
    let campaign = auvsim_core::campaign::Campaign::load(&out.join("campaign.json")).unwrap();
    let path = out.join("parts/auv-1.stats.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(auvsim_ipc::parts::collect(&out, &campaign).unwrap().episodes.len(), 4);

    // A torn last line (a process killed mid-write): that episode is not kept.
    let torn = text.trim_end_matches('\n');
    let torn = &torn[..torn.len() - 10];
    std::fs::write(&path, torn).unwrap();
    assert_eq!(auvsim_ipc::parts::collect(&out, &campaign).unwrap().episodes.len(), 3);

    // Anything else that cannot be read is an error naming file and line,
    // never an episode silently dropped (a `null` where a number belongs).
    let lines: Vec<&str> = text.lines().collect();
    let nulled = lines[1].replacen("\"surfaced_km\":0.0", "\"surfaced_km\":null", 1);
    assert_ne!(nulled, lines[1], "the test edits a real field");
    let broken = format!("{}\n{}\n{}\n{}\n", lines[0], nulled, lines[2], lines[3]);
    std::fs::write(&path, broken).unwrap();
    let err = auvsim_ipc::parts::collect(&out, &campaign).unwrap_err().to_string();
    assert!(err.contains("auv-1.stats.jsonl line 2"), "{err}");
}

#[test]
fn statistics_that_are_not_finite_are_refused_not_written_as_null() {
    use auvsim_core::stats::{AuvStats, FedStats};
    let bad = FedStats::Auv { id: 2, stats: AuvStats { surfaced_km: f64::INFINITY, ..Default::default() } };
    let err = bad.check_finite().unwrap_err().to_string();
    assert!(err.contains("AUV 2") && err.contains("surfaced_km"), "{err}");
    assert!(FedStats::Auv { id: 1, stats: AuvStats::default() }.check_finite().is_ok());
}

/// Refused at once, not after running.
fn refused_fast(args: &[&str], needle: &str) {
    let start = Instant::now();
    refused(args, needle);
    assert!(start.elapsed() < Duration::from_secs(10), "{args:?}: refusing took {:?}", start.elapsed());
}

#[test]
fn launches_sized_beyond_the_machine_are_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let out = out.to_str().unwrap();
    refused_fast(&["run", "--episodes", "4000000000", "--out", out], "episodes: 4000000000 asked for");
    refused_fast(&["run", "--episodes", "300000", "--out", out], "with the trace on");
    refused_fast(&["run", "--episodes", "20000000", "--no-trace", "--out", out], "at most 10000000");
    refused_fast(&["run", "--threads", "100000", "--transport", "inproc", "--out", out], "--threads");
    refused_fast(&["run", "--threads", "0", "--transport", "inproc", "--out", out], "--threads");
    refused_fast(&["run", "--in-flight", "0", "--out", out], "--in-flight");
    refused_fast(&["run", "--in-flight", "70000", "--out", out], "--in-flight");
    refused_fast(&["run", "--round-timeout-ms", "0", "--out", out], "--round-timeout-ms");
    refused_fast(&["run", "--rt-factor", "1e-300", "--out", out], "--rt-factor");
    refused_fast(&["run", "--rt-factor", "inf", "--out", out], "--rt-factor");
    assert!(!Path::new(out).exists(), "nothing is written for a refused launch");
}

/// Runs a scenario on both transports (exit status, summary, episodes.csv).
fn both(dir: &Path, name: &str, text: &str) -> [(Option<i32>, serde_json::Value, String); 2] {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    ["iceoryx2", "inproc"].map(|t| {
        let out = dir.join(format!("{name}-{t}"));
        let o = auvsim(&["run", path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--transport", t]);
        let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
        (o.status.code(), summary(&out), csv)
    })
}

fn assert_same(runs: &[(Option<i32>, serde_json::Value, String); 2], name: &str) {
    let [(c1, s1, csv1), (c2, s2, csv2)] = runs;
    assert_eq!(c1, c2, "{name}: exit status");
    assert_eq!(csv1, csv2, "{name}: episodes.csv");
    for key in ["episodes", "trace_hash", "episodes_csv_hash", "complete"] {
        assert_eq!(s1[key], s2[key], "{name}: {key}");
    }
}

/// AUV 1 is done after the first rendezvous; AUV 2 flies on for hours.
const EARLY_FINISHER: &str = "[plan]\ninline = \"\"\"\nAUV 1\nINITIAL\nCONNECT 2\nEND\n\
AUV 2\nINITIAL\nCONNECT 1\nYOYO 8 4\nEND\n\"\"\"\n";

#[test]
fn faults_mean_the_same_on_both_transports() {
    let tmp = tempfile::tempdir().unwrap();

    // A kill after the vehicle reached END does not count in that episode.
    let text = format!("{EARLY_FINISHER}[run]\non_vehicle_loss = \"abort\"\n[[faults]]\ntarget = \"auv:1\"\nkind = \"kill\"\nat = 1000\n");
    let runs = both(tmp.path(), "after_end", &text);
    assert_same(&runs, "after_end");
    assert_eq!(runs[0].0, Some(0), "a loss after END is no loss: {}", runs[0].1["reason"]);
    let row: Vec<&str> = runs[0].2.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(row[8], "0", "lost_auvs: {:?}", row);

    // A kill after the whole team finished: the episode is whole, and later
    // episodes run without the vehicle.
    let text = "episodes = 2\n[run]\non_vehicle_loss = \"continue\"\n[[faults]]\ntarget = \"auv:1\"\nkind = \"kill\"\nat = 40000\n";
    let runs = both(tmp.path(), "after_team", text);
    assert_same(&runs, "after_team");
    let lost: Vec<&str> = runs[0].2.lines().skip(1).map(|l| l.split(',').nth(8).unwrap()).collect();
    assert_eq!(lost, ["0", "1"]);

    // Every vehicle lost: no completed mission, on both transports.
    let text = "episodes = 2\n[run]\non_vehicle_loss = \"continue\"\n\
        [[faults]]\ntarget = \"auv:1\"\nkind = \"kill\"\nat = 1000\n\
        [[faults]]\ntarget = \"auv:2\"\nkind = \"kill\"\nat = 2000\n";
    let runs = both(tmp.path(), "all_lost", text);
    assert_same(&runs, "all_lost");
    assert_eq!(runs[0].0, Some(1));
    assert_eq!(runs[0].1["complete"], false);
    assert_eq!(runs[0].1["episodes"], 0);
    assert!(runs[0].1["reason"].as_str().unwrap().contains("every vehicle of cell 0 episode 0 was lost"));

    // Abort in episode 1 keeps episode 0 on both.
    let text = "episodes = 3\n[[faults]]\ntarget = \"auv:1\"\nkind = \"kill\"\nat = 1000\nepisode = 1\n";
    let runs = both(tmp.path(), "abort", text);
    assert_same(&runs, "abort");
    assert_eq!(runs[0].0, Some(1));
    assert_eq!(runs[0].1["episodes"], 1);
}

#[test]
fn a_run_that_hits_the_time_limit_keeps_the_trace_of_that_episode() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = both(tmp.path(), "limit", "episodes = 2\n[run]\nmax_sim_time_s = 10000\n");
    assert_same(&runs, "limit");
    assert_eq!(runs[0].0, Some(1));
    assert!(runs[0].1["reason"].as_str().unwrap().contains("time limit"));
    for t in ["iceoryx2", "inproc"] {
        let trace = std::fs::read_to_string(tmp.path().join(format!("limit-{t}/trace.jsonl"))).unwrap();
        let events: Vec<serde_json::Value> = trace.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert!(events.len() > 5, "{t}: the failed episode's trace so far is kept");
        assert!(events.iter().all(|e| e["episode"] == 0), "{t}");
        assert!(events.iter().any(|e| e["federate"] == "auv:1") && events.iter().any(|e| e["federate"] == "wifi"));
    }
}
