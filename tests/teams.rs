//! N-vehicle teams: Table I's path flown by N AUVs, every rendezvous joining
//! the whole team (`[plan] auvs = N`). For N = 2 it is Table I exactly.

mod common;
use common::*;

#[test]
fn the_generated_two_vehicle_mission_is_table1_exactly() {
    // No current: MODEL.md §8's 33 166.630368 s, and the noisy run gives the
    // same bytes as the Table I file, trace included.
    let exact = inproc_completion("[plan]\nauvs = 2\n");
    assert!((exact - exact_baseline_s()).abs() < 1e-6, "{exact}");
    let tmp = tempfile::tempdir().unwrap();
    let noise = "episodes = 10\n[current]\nsd_x = 0.05\nsd_y = 0.05\n";
    let generated = run_scenario(tmp.path(), "gen2", &format!("{noise}[plan]\nauvs = 2\n"), &[]);
    let table1 = run_scenario(tmp.path(), "table1", noise, &[]);
    let bytes = |d: &std::path::Path| std::fs::read(d.join("episodes.csv")).unwrap();
    assert_eq!(bytes(&generated), bytes(&table1));
    assert_eq!(summary(&generated)["trace_hash"], summary(&table1)["trace_hash"]);
}

#[test]
fn an_eight_vehicle_team_completes_with_every_vehicle_at_end() {
    let tmp = tempfile::tempdir().unwrap();
    let text = "episodes = 5\n[plan]\nauvs = 8\n[current]\nsd_x = 0.05\nsd_y = 0.05\n";
    let ipc = run_scenario(tmp.path(), "eight", text, &[]);
    let inproc = run_scenario(tmp.path(), "eight-inproc", text, &["--transport", "inproc"]);
    let csv = std::fs::read_to_string(ipc.join("episodes.csv")).unwrap();
    assert_eq!(csv, std::fs::read_to_string(inproc.join("episodes.csv")).unwrap());
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 5);
    for auv in 1..=8 {
        let col = header.iter().position(|h| *h == format!("auv{auv}_completion_s")).unwrap();
        assert!(rows.iter().all(|r| !r[col].is_empty()), "auv {auv} reaches END in every episode");
    }
    // Seven whole-team rendezvous without current: 7 × 28 pair links.
    let calm = auvsim_inproc::run(&scenario("[plan]\nauvs = 8\n")).unwrap();
    assert_eq!(calm.episodes[0].wifi.links, 7 * 28);
    assert!((calm.episodes[0].team_completion_s() - exact_baseline_s()).abs() < 1e-6);
}

#[test]
fn team_sizes_outside_the_sets_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    // 61 was refused while sets were 64-bit masks (issue 22); 253 is beyond
    // the 256 federate ids of a set now.
    for n in ["1", "253"] {
        let path = tmp.path().join(format!("n{n}.toml"));
        std::fs::write(&path, format!("[plan]\nauvs = {n}\n")).unwrap();
        let o = auvsim(&["check", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains("plan.auvs: a team of 2 to 252 AUVs"), "{}", stderr(&o));
    }
}
