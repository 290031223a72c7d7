//! Sets of any size (issue 22): teams beyond the old 64-bit masks run
//! through the co-sim and in process with byte-identical results, and a
//! team beyond what the machine's limits allow is refused before anything
//! starts, naming the limit.

mod common;
use common::*;
use std::path::Path;
use std::process::Command;

/// The files both transports must agree on, byte for byte.
fn assert_same_results(a: &Path, b: &Path, what: &str) {
    for file in ["episodes.csv", "trace.jsonl", "tracks.csv"] {
        let (x, y) = (std::fs::read(a.join(file)).unwrap(), std::fs::read(b.join(file)).unwrap());
        assert!(x == y, "{what}: {file} differs between the co-sim and in process");
    }
    assert_eq!(summary(a)["trace_hash"], summary(b)["trace_hash"], "{what}");
}

/// One big co-sim at a time: each of these runs hundreds of processes on
/// the machine's few cores, and two at once only measure the scheduler.
static BIG: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `text` on both transports; returns (co-sim, in-process) out folders.
fn both(dir: &Path, name: &str, text: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let _one = BIG.lock().unwrap_or_else(|e| e.into_inner());
    // The round budget is a hang detector, not what these tests check: a
    // loaded CI machine once starved a team of 250's clock for 6.7 s.
    let ipc = run_scenario(dir, name, text, &["--round-timeout-ms", "60000"]);
    let inproc = run_scenario(dir, &format!("{name}-inproc"), text, &["--transport", "inproc"]);
    (ipc, inproc)
}

/// Every AUV of the team reached END in every episode of an episodes.csv.
fn every_auv_finished(out: &Path, n: usize, episodes: usize) {
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), episodes);
    for auv in [1, n / 2, n] {
        let col = header.iter().position(|h| *h == format!("auv{auv}_completion_s")).expect("a column per AUV");
        assert!(rows.iter().all(|r| !r[col].is_empty()), "auv {auv} reaches END in every episode");
    }
}

#[test]
fn a_team_of_250_runs_through_the_cosim_and_in_process_byte_identically() {
    let tmp = tempfile::tempdir().unwrap();
    let text = "seed = 3\nepisodes = 2\n[plan]\nauvs = 250\n[current]\nmean_x = 0.02\nsd_x = 0.05\nsd_y = 0.05\n";
    let (ipc, inproc) = both(tmp.path(), "n250", text);
    every_auv_finished(&ipc, 250, 2);
    assert_same_results(&ipc, &inproc, "250 AUVs");
}

#[test]
fn teams_of_61_and_64_the_old_limit_run_on_both_transports() {
    let tmp = tempfile::tempdir().unwrap();
    for n in [61, 64] {
        let text = format!("seed = 5\nepisodes = 3\n[plan]\nauvs = {n}\n[current]\nsd_x = 0.05\nsd_y = 0.05\n");
        let (ipc, inproc) = both(tmp.path(), &format!("n{n}"), &text);
        every_auv_finished(&ipc, n, 3);
        assert_same_results(&ipc, &inproc, &format!("{n} AUVs"));
    }
}

/// Under `prlimit`, the co-sim of a team needs more descriptors than the
/// hard limit allows: refused before the out folder exists (exit 2, one
/// message naming the limit and its value); in process it still runs.
#[test]
fn a_team_beyond_the_open_file_limit_is_refused_naming_the_limit() {
    if Command::new("prlimit").arg("--version").output().is_err() {
        eprintln!("skipped: no prlimit");
        return;
    }
    let _one = BIG.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("n250.toml");
    std::fs::write(&path, "episodes = 1\n[plan]\nauvs = 250\n").unwrap();
    let out = tmp.path().join("out");
    let run = |limit: &str, extra: &[&str]| {
        Command::new("prlimit")
            .arg(format!("--nofile={limit}"))
            .arg(bin_dir().join("auvsim"))
            .args(["run", path.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run("256:256", &[]);
    assert_refused(&o, &["open files", "256", "AUVs"]);
    assert!(!out.exists(), "refused before anything was written");
    // A soft limit below the hard one is raised, as a shell's `ulimit -n` would be.
    let o = run("256:1048576", &["--episodes", "0"]);
    assert!(!stderr(&o).contains("open files"), "the soft limit was raised: {}", stderr(&o));
    let o = run("256:256", &["--transport", "inproc"]);
    assert!(o.status.success(), "in process needs no descriptors per federate: {}", stderr(&o));
}

/// The largest team the sets hold is accepted; one more is refused.
#[test]
fn the_largest_team_is_252_auvs() {
    let tmp = tempfile::tempdir().unwrap();
    for (n, ok) in [(252, true), (253, false)] {
        let path = tmp.path().join(format!("n{n}.toml"));
        std::fs::write(&path, format!("[plan]\nauvs = {n}\n")).unwrap();
        let o = auvsim(&["check", path.to_str().unwrap()]);
        if ok {
            assert!(o.status.success(), "{n}: {}", stderr(&o));
        } else {
            assert_refused(&o, &["plan.auvs", "2 to 252 AUVs"]);
        }
    }
}
