//! The multi-process co-sim over iceoryx2: MODEL.md §8 numbers, agreement with
//! the in-process engine, and a clean lifecycle.

mod common;
use auvsim_ipc::cleanup::files_with_prefix;
use common::*;
use std::time::Instant;

#[test]
fn model_numbers_through_iceoryx2() {
    let tmp = tempfile::tempdir().unwrap();
    let base = exact_baseline_s();
    let mut rows: Vec<(String, String, f64)> = vec![("zero".into(), String::new(), 0.0)];
    for (t1, extra) in [(100.0, 900.0), (450.0, 1050.0), (650.0, 2147.0), (900.0, 1800.0), (1200.0, 1800.0)] {
        rows.push((format!("eq5-{t1}"), displaced(0.0, t1 * V, &["R-SATELLITE"]), extra));
    }
    for ((t1, t2), extra) in
        [((100.0, 200.0), 800.0), ((150.0, 400.0), 1000.0), ((100.0, 500.0), 1997.0), ((100.0, 1000.0), 1600.0)]
    {
        rows.push((format!("eq6-{t1}-{t2}"), displaced(t1 * V, -t2 * V, &["R-SATELLITE"]), extra));
    }
    rows.push(("rgoto-200".into(), displaced(0.0, 200.0 * V, &["R-GOTO", "R-SATELLITE"]), 200.0));
    for (name, text, extra) in rows {
        let out = run_scenario(tmp.path(), &name, &text, &[]);
        let t = completions(&out)[0];
        assert!((t - base - extra).abs() < 0.01, "{name}: expected extra {extra}, got {}", t - base);
        // And byte-identical to the in-process engine.
        let inproc = run_scenario(tmp.path(), &format!("{name}-inproc"), &text, &["--transport", "inproc"]);
        assert_eq!(
            std::fs::read(out.join("episodes.csv")).unwrap(),
            std::fs::read(inproc.join("episodes.csv")).unwrap(),
            "{name}"
        );
    }
}

#[test]
fn iceoryx2_and_inproc_agree_byte_for_byte_on_50_noisy_episodes() {
    let tmp = tempfile::tempdir().unwrap();
    let text = "seed = 7\nepisodes = 50\n[current]\nmean_x = 0.02\nsd_x = 0.08\nsd_y = 0.08\n\
                [replan]\npolicies = [\"R-STAR-GOTO\", \"R-SATELLITE\"]\n";
    let ipc = run_scenario(tmp.path(), "ipc", text, &[]);
    let inproc = run_scenario(tmp.path(), "inproc", text, &["--transport", "inproc"]);
    let csv = |d: &std::path::Path| std::fs::read(d.join("episodes.csv")).unwrap();
    assert_eq!(csv(&ipc), csv(&inproc));
    let (a, b) = (summary(&ipc), summary(&inproc));
    assert_eq!(a["trace_hash"], b["trace_hash"]);
    assert!(a["trace_hash"].is_string());
    assert_eq!(a["instants_granted"], b["instants_granted"]);
    assert_eq!(a["messages_per_service"], b["messages_per_service"]);
    assert_eq!(a["episodes"], 50);
    // The noise really made the AUVs replan, and episodes differ from one another.
    assert!(a["replans_mean"].as_f64().unwrap() > 1.0);
    let c = completions(&ipc);
    assert!(c.iter().any(|t| (t - c[0]).abs() > 1.0));
    // Same seed again: identical; another seed: different.
    let again = run_scenario(tmp.path(), "ipc-again", text, &[]);
    assert_eq!(csv(&ipc), csv(&again));
    let other = run_scenario(tmp.path(), "ipc-seed", text, &["--seed", "8"]);
    assert_ne!(csv(&ipc), csv(&other));
}

#[test]
fn wait_modes_give_identical_results() {
    let tmp = tempfile::tempdir().unwrap();
    let text = "episodes = 5\n[current]\nsd_x = 0.1\nsd_y = 0.1\n";
    let block = run_scenario(tmp.path(), "block", text, &["--wait", "block"]);
    let hybrid = run_scenario(tmp.path(), "hybrid", text, &["--wait", "hybrid"]);
    assert_eq!(summary(&block)["trace_hash"], summary(&hybrid)["trace_hash"]);
}

#[test]
fn a_run_leaves_no_process_and_no_shared_memory_file() {
    let tmp = tempfile::tempdir().unwrap();
    let prefix = format!("auvsimtest_clean_{}_", std::process::id());
    let out = run_scenario(tmp.path(), "clean", "episodes = 3\n", &["--prefix", &prefix]);
    assert!(summary(&out)["complete"].as_bool().unwrap());
    assert_eq!(files_with_prefix(&prefix), Vec::<std::path::PathBuf>::new());
    assert_eq!(processes_mentioning(&prefix), Vec::<u32>::new());
}

#[test]
fn a_killed_auv_ends_the_run_with_its_name_and_leaves_nothing_behind() {
    let run = LongRun::start("kill", &[]);
    let victim = run.pid_of("auv:2");
    let killed_at = Instant::now();
    LongRun::signal(victim, "-9");
    let (code, err, summary) = run.finish();
    assert!(killed_at.elapsed() < DETECTION, "detection took {:?}", killed_at.elapsed());
    assert_eq!(code, Some(1));
    assert!(err.contains("auv:2") && err.contains("killed"), "{err}");
    // The episodes finished before the kill are kept, marked incomplete.
    assert_eq!(summary["complete"], false);
    assert!(summary["episodes"].as_u64().unwrap() >= 3);
}

#[test]
fn a_hung_process_is_named_by_the_clock_watchdog() {
    let run = LongRun::start("hang", &["--round-timeout-ms", "500"]);
    let victim = run.pid_of("wifi");
    let stopped_at = Instant::now();
    LongRun::signal(victim, "-STOP");
    let (code, err, summary) = run.finish();
    assert!(stopped_at.elapsed() < DETECTION, "detection took {:?}", stopped_at.elapsed());
    assert_eq!(code, Some(1));
    assert!(err.contains("wifi did not answer within 500 ms at simulated time"), "{err}");
    assert_eq!(summary["complete"], false);
}

#[test]
fn ctrl_c_tears_everything_down_and_keeps_finished_episodes() {
    let run = LongRun::start("int", &[]);
    let launcher = run.launcher_pid();
    run.pid_of("clock");
    LongRun::signal(launcher, "-INT");
    let (code, err, summary) = run.finish();
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    assert_eq!(summary["complete"], false);
    assert!(summary["episodes"].as_u64().unwrap() >= 3);
}

#[test]
fn a_three_auv_team_runs_identically_on_both_transports() {
    // AUV 1 meets AUV 2, then AUV 3; one process per AUV (8 processes in all).
    let plan =
        "AUV 1\nINITIAL\nCONNECT 2\nYOYO 3 3; CANCONNECT(2)\nCONNECT 2\nYOYO 3 5; CANCONNECT(3)\nCONNECT 3\nEND\n\
                AUV 2\nINITIAL\nCONNECT 1\nYOYO 3 3; CANCONNECT(1)\nCONNECT 1\nEND\n\
                AUV 3\nINITIAL\nYOYO 3 5; CANCONNECT(1)\nCONNECT 1\nEND\n";
    let text = format!(
        "episodes = 20\nseed = 5\n[team]\nstart = [[1.0, 3.0], [1.0, 3.0], [1.0, 5.0]]\n[plan]\ninline = \"\"\"\n{plan}\"\"\"\n\
         [current]\nsd_x = 0.1\nsd_y = 0.1\n[replan]\npolicies = [\"R-CONNECT-GOTO\", \"R-SATELLITE\"]\n"
    );
    let tmp = tempfile::tempdir().unwrap();
    let ipc = run_scenario(tmp.path(), "three", &text, &[]);
    let inproc = run_scenario(tmp.path(), "three-inproc", &text, &["--transport", "inproc"]);
    assert_eq!(summary(&ipc)["trace_hash"], summary(&inproc)["trace_hash"]);
    assert_eq!(summary(&ipc)["processes"].as_array().unwrap().len(), 8);
    let csv = std::fs::read_to_string(ipc.join("episodes.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains("auv3_completion_s"));
    // Every AUV of every episode reached END.
    for line in csv.lines().skip(1) {
        let cols: Vec<&str> = line.split(',').collect();
        let n = cols.len();
        for k in 0..3 {
            assert!(!cols[n - 9 + 3 * k].is_empty(), "AUV {} did not finish: {line}", k + 1);
        }
    }
}

#[test]
fn every_process_kind_killed_mid_run_is_named_and_cleaned_up() {
    for role in ["ocean", "planner", "wifi", "satellite", "clock", "auv:1"] {
        let run = LongRun::start(&format!("kill{}", role.replace(':', "")), &[]);
        let victim = run.pid_of(role);
        let killed_at = Instant::now();
        LongRun::signal(victim, "-9");
        let (code, err, summary) = run.finish();
        assert!(killed_at.elapsed() < DETECTION, "{role}: detection took {:?}", killed_at.elapsed());
        assert_eq!(code, Some(1), "{role}: {err}");
        assert!(err.contains(role) && err.contains("killed"), "{role}: {err}");
        assert_eq!(summary["complete"], false, "{role}");
    }
}
