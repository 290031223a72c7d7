//! The paper's experiments: identical summaries whatever the transport, the
//! threads, the episodes in flight and the sharding; resume after Ctrl-C;
//! zero-spread cells at the deterministic value; the figures drawn.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const FIG7: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/experiments/fig7-wifi-range.toml");
const FIG5: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/experiments/fig5-ocean-spread.toml");
const FIG4: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/experiments/fig4-satellite-cost.toml");

fn experiment(config: &str, out: &Path, extra: &[&str]) {
    let mut args = vec!["experiment", config, "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = auvsim(&args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
}

fn summary_csv(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("summary.csv")).unwrap()
}

#[test]
fn a_small_grid_is_identical_across_transports_threads_batching_and_shards() {
    let tmp = tempfile::tempdir().unwrap();
    let d = |n: &str| -> PathBuf { tmp.path().join(n) };
    let runs = ["--runs", "4"];
    experiment(FIG7, &d("t1"), &[&runs[..], &["--transport", "inproc", "--threads", "1"]].concat());
    experiment(FIG7, &d("t2"), &[&runs[..], &["--transport", "inproc", "--threads", "2"]].concat());
    experiment(FIG7, &d("k1"), &[&runs[..], &["--in-flight", "1"]].concat());
    experiment(FIG7, &d("k16"), &[&runs[..], &["--in-flight", "16"]].concat());
    experiment(FIG7, &d("s0"), &[&runs[..], &["--shard", "0/2"]].concat());
    experiment(FIG7, &d("s1"), &[&runs[..], &["--shard", "1/2", "--transport", "inproc"]].concat());
    let m = auvsim(&[
        "merge",
        d("s0").to_str().unwrap(),
        d("s1").to_str().unwrap(),
        "--out",
        d("merged").to_str().unwrap(),
    ]);
    assert!(m.status.success(), "{}", stderr(&m));

    let reference = summary_csv(&d("t1"));
    let header = reference.lines().next().unwrap();
    assert_eq!(
        header,
        "experiment,param,value,param2,value2,policy,runs,mean_s,sd_s,sat_calls_mean,wifi_links_mean,replans_mean"
    );
    assert_eq!(reference.lines().count(), 1 + 16 * 5, "16 wifi ranges × 5 policies");
    for other in ["t2", "k1", "k16", "merged"] {
        assert_eq!(summary_csv(&d(other)), reference, "{other}");
    }
    // A shard alone holds its half of the cells.
    assert_eq!(summary_csv(&d("s0")).lines().count(), 1 + 40);
    assert_eq!(
        std::fs::read(d("merged").join("episodes.csv")).unwrap(),
        std::fs::read(d("t1").join("episodes.csv")).unwrap()
    );
    // Merging an incomplete set of shards is refused.
    let bad = auvsim(&["merge", d("s0").to_str().unwrap(), "--out", d("bad").to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("cells missing"), "{}", stderr(&bad));
}

#[test]
fn zero_spread_cells_are_the_deterministic_mission() {
    let tmp = tempfile::tempdir().unwrap();
    experiment(FIG5, tmp.path(), &["--runs", "3", "--transport", "inproc"]);
    let text = summary_csv(tmp.path());
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    let zero: Vec<&Vec<&str>> = rows.iter().filter(|r| r[2] == "0").collect();
    assert_eq!(zero.len(), 5, "one sd = 0 cell per policy");
    for r in zero {
        assert_eq!(r[7], "33166.630", "{r:?}");
        assert_eq!(r[8], "0.000", "{r:?}");
        assert_eq!(r[11], "0.0000", "no replans without current: {r:?}");
    }
}

#[test]
fn an_interrupted_experiment_resumes_to_the_same_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let reference = tmp.path().join("reference");
    experiment(FIG4, &reference, &["--runs", "20", "--transport", "inproc"]);

    // One episode in flight, so the run lasts long enough to be interrupted.
    let out = tmp.path().join("interrupted");
    let child = std::process::Command::new(bin_dir().join("auvsim"))
        .args(["experiment", FIG4, "--runs", "20", "--in-flight", "1", "--quiet", "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    // Wait until a few cells' episodes are done (the processes flush their
    // parts every 64 episodes), then interrupt.
    let parts = out.join("work/parts/auv-1.stats.jsonl");
    while std::fs::read_to_string(&parts).map(|s| s.lines().count()).unwrap_or(0) < 192 {
        assert!(start.elapsed() < Duration::from_secs(60), "the experiment made no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let output = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{err}");
    assert!(err.contains("resume with: ./run.sh experiment"), "{err}");
    assert!(!out.join("summary.csv").exists(), "no summary of an unfinished run");
    let kept = std::fs::read_dir(out.join("cells")).unwrap().count();
    assert!(kept > 0 && kept < 65, "{kept} cells kept");

    // Without --resume the folder is refused; with it, the run completes.
    let refused = auvsim(&["experiment", FIG4, "--runs", "20", "--out", out.to_str().unwrap()]);
    assert_eq!(refused.status.code(), Some(2));
    experiment(FIG4, &out, &["--runs", "20", "--resume"]);
    assert_eq!(summary_csv(&out), summary_csv(&reference));
}

#[test]
fn figures_are_drawn_as_png_and_svg() {
    let tmp = tempfile::tempdir().unwrap();
    experiment(FIG4, tmp.path(), &["--runs", "2", "--transport", "inproc"]);
    let png = std::fs::read(tmp.path().join("fig4-satellite-cost.png")).unwrap();
    assert!(png.len() > 10_000 && png.starts_with(b"\x89PNG"), "{} bytes", png.len());
    let svg = std::fs::read_to_string(tmp.path().join("fig4-satellite-cost.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("satellite cost"));
    for policy in ["R-SATELLITE", "R-GOTO-SATELLITE", "R-GOTO", "R-CONNECT-GOTO", "R-STAR-GOTO"] {
        assert!(svg.contains(policy), "legend lacks {policy}");
    }
}

const LEARNING: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/experiments/learning.toml");

#[test]
fn the_learning_experiment_is_identical_across_transports_and_writes_its_tables() {
    // 24 runs per cell: below the file's warm-up of 100, so a third (8) is warm-up.
    let tmp = tempfile::tempdir().unwrap();
    let d = |n: &str| -> PathBuf { tmp.path().join(n) };
    experiment(LEARNING, &d("ipc"), &["--runs", "24", "--in-flight", "64"]);
    experiment(LEARNING, &d("inproc"), &["--runs", "24", "--transport", "inproc"]);
    for f in ["summary.csv", "regret.csv", "episodes.csv"] {
        assert_eq!(std::fs::read(d("ipc").join(f)).unwrap(), std::fs::read(d("inproc").join(f)).unwrap(), "{f}");
    }
    let csv = summary_csv(&d("ipc"));
    // 13 + 26 + 16 points; 5 fixed policies, predicted, learned and learned-online.
    assert_eq!(csv.lines().count(), 1 + 55 * 8);
    for line in csv.lines().skip(1) {
        let runs = if line.contains(",learned-online,") { "24" } else { "16" };
        assert_eq!(line.split(',').nth(6), Some(runs), "rows are measured on episodes 8..24: {line}");
    }
    assert!(csv.contains(",learned-online,24,"));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(d("ipc").join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["learning"]["warmup"], 8);
    assert_eq!(s["learning"]["points"], 55);
    for f in ["learning-V-B.png", "learning-V-C.svg", "learning-V-E.png", "learning-curves.png", "timing.png"] {
        assert!(d("ipc").join(f).metadata().unwrap().len() > 1000, "{f}");
    }
}
