//! The fault plan: a vehicle killed at a simulated time, with the survivors
//! finishing the plan (or the run ending, with `abort`), the same on both
//! transports, and nothing left behind.

mod common;
use auvsim::ipc::cleanup::files_with_prefix;
use common::*;

const KILL_AUV2: &str = "episodes = 3\n[current]\nsd_x = 0.05\nsd_y = 0.05\n\
                         [[faults]]\ntarget = \"auv:2\"\nat = \"12000s\"\nkind = \"kill\"\n";

#[test]
fn a_killed_auv_is_lost_and_the_survivor_finishes_the_plan() {
    let tmp = tempfile::tempdir().unwrap();
    let text = format!("{KILL_AUV2}[run]\non_vehicle_loss = \"continue\"\n");
    let prefix = format!("auvsimtest_fault_{}_", std::process::id());
    let ipc = run_scenario(tmp.path(), "kill", &text, &["--prefix", &prefix]);
    let inproc = run_scenario(tmp.path(), "kill-inproc", &text, &["--transport", "inproc"]);
    assert_eq!(std::fs::read(ipc.join("episodes.csv")).unwrap(), std::fs::read(inproc.join("episodes.csv")).unwrap());
    assert_eq!(summary(&ipc)["trace_hash"], summary(&inproc)["trace_hash"]);
    assert_eq!(files_with_prefix(&prefix), Vec::<std::path::PathBuf>::new());
    assert_eq!(processes_mentioning(&prefix), Vec::<u32>::new());

    let csv = std::fs::read_to_string(ipc.join("episodes.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for line in csv.lines().skip(1) {
        let row: Vec<&str> = line.split(',').collect();
        assert_eq!(row[col("lost_auvs")], "1", "{line}");
        assert!(!row[col("auv1_completion_s")].is_empty(), "the survivor reaches END: {line}");
        assert!(row[col("auv2_completion_s")].is_empty(), "the lost AUV does not: {line}");
        // Without its partner, the survivor synchronises over the satellite.
        assert!(row[col("sat_calls")].parse::<u32>().unwrap() >= 1, "{line}");
    }
    // Episode 0 loses AUV 2 at 12 000 s: it links before, never after; its
    // own trace died with its process (on both transports alike).
    let trace = std::fs::read_to_string(ipc.join("trace.jsonl")).unwrap();
    let t_of = |l: &str| -> f64 { l.split("\"t_s\":").nth(1).unwrap().split(',').next().unwrap().parse().unwrap() };
    let links: Vec<f64> = trace
        .lines()
        .filter(|l| l.contains("\"episode\":0,") && l.contains("\"event\":\"link\"") && l.contains("auv:2"))
        .map(t_of)
        .collect();
    assert!(!links.is_empty() && links.iter().all(|t| *t < 12_000.0), "{links:?}");
    assert!(!trace.contains("\"federate\":\"auv:2\""));
}

#[test]
fn with_abort_a_lost_vehicle_ends_the_run_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("abort.toml");
    std::fs::write(&path, KILL_AUV2).unwrap();
    let out = tmp.path().join("out");
    let o = auvsim(&["run", path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("auv:2 was lost") && err.contains("simulated time 12000 s"), "{err}");
    assert_eq!(summary(&out)["complete"], false);
}

#[test]
fn unsupported_faults_are_refused_naming_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, fault, needle) in [
        ("pause", "target = \"auv:1\"\nat = 10\nkind = \"pause\"", "faults[0].kind"),
        ("ocean", "target = \"ocean\"\nat = 10\nkind = \"kill\"", "faults[0].target"),
        ("nobody", "target = \"auv:7\"\nat = 10\nkind = \"kill\"", "no AUV 7"),
        ("when", "target = \"auv:1\"\nat = \"soon\"\nkind = \"kill\"", "faults[0].at"),
    ] {
        let path = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&path, format!("[[faults]]\n{fault}\n")).unwrap();
        let o = auvsim(&["check", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{name}: {}", stderr(&o));
    }
}
