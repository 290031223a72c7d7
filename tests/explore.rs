//! `auvsim explore`: a fixed-seed budget finds nothing on the default
//! scenario and on a 4-AUV team, its report is complete, and every kept
//! reproducer of a fixed finding (tests/regressions/) now holds every
//! invariant, in process and through the co-sim.

mod common;
use common::*;

fn report(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("explore.json")).unwrap()).unwrap()
}

/// Runs `auvsim explore ARGS --out OUT --quiet`, which must find nothing
/// wrong (exit 0), and returns its report.
fn explore(args: &[&str], out: &std::path::Path) -> serde_json::Value {
    let mut all = vec!["explore"];
    all.extend_from_slice(args);
    all.extend(["--out", out.to_str().unwrap(), "--quiet"]);
    let o = auvsim(&all);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    report(out)
}

#[test]
fn a_fixed_seed_budget_breaks_no_invariant_and_reports_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("explore");
    let r = explore(&["--schedules", "40", "--seed", "11", "--cosim-every", "20"], &out);
    assert_eq!(r["schedules_run"], 40);
    assert_eq!(r["cosim_runs"], 2);
    assert_eq!(r["failures"], 0);
    assert!(r["invariants"].as_array().unwrap().len() >= 10);
    let md = std::fs::read_to_string(out.join("explore.md")).unwrap();
    assert!(md.contains("No invariant was broken") && md.contains("`cosim-identical`"), "{md}");
    // The same seed draws the same faults.
    let again = explore(&["--schedules", "40", "--seed", "11", "--no-cosim"], &tmp.path().join("again"));
    assert_eq!(again["kinds"], r["kinds"]);
}

#[test]
fn a_four_auv_team_survives_a_fixed_seed_budget() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("team4.toml");
    std::fs::write(&path, "seed = 2\n[plan]\nauvs = 4\n[current]\nsd_x = 0.05\nsd_y = 0.05\n").unwrap();
    let r = explore(&[path.to_str().unwrap(), "--schedules", "40", "--cosim-every", "40"], &tmp.path().join("explore"));
    assert_eq!(r["failures"], 0);
}

#[test]
fn every_kept_reproducer_now_holds_every_invariant() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/regressions");
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.path()).collect();
    files.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    files.sort();
    assert!(!files.is_empty());
    for f in files {
        let o = auvsim(&["explore", "--replay", f.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{}: {}{}", f.display(), String::from_utf8_lossy(&o.stdout), stderr(&o));
    }
}

#[test]
fn a_budget_that_runs_nothing_or_never_ends_is_refused_naming_the_flag() {
    let tmp = tempfile::tempdir().unwrap();
    for (args, flag) in [
        (&["--schedules", "0"][..], "--schedules"),
        (&["--wall-s", "0"], "--wall-s"),
        (&["--wall-s", "nan"], "--wall-s"),
        (&["--wall-s", "inf"], "--wall-s"),
        (&["--max-faults", "0"], "--max-faults"),
        (&["--max-episodes", "1001"], "--max-episodes"),
        (&["--shrink-budget", "100001"], "--shrink-budget"),
        (&["--round-timeout-ms", "1"], "--round-timeout-ms"),
    ] {
        let out = tmp.path().join("never");
        let mut all = vec!["explore"];
        all.extend_from_slice(args);
        all.extend(["--out", out.to_str().unwrap(), "--quiet"]);
        let o = auvsim(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(flag) && err.lines().count() == 1, "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}: a refused run writes nothing");
    }
}
