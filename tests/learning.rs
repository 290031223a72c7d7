//! Learned policy costs (docs/LEARNING.md): deterministic per seed on both
//! transports and for any number of episodes in flight, converging where one
//! policy is clearly best, and saved and loaded through learned.json.

mod common;
use auvsim_core::learning::LearnedFile;
use auvsim_core::policy::PolicyKind;
use common::*;

const LEARNED: &str = "episodes = 48\nseed = 5\n[current]\nsd_x = 0.1\nsd_y = 0.1\n\
                       [replan]\ncost = \"learned\"\nbatch = 8\nexplore_episodes = 24\n";

#[test]
fn learning_is_deterministic_across_transports_and_episodes_in_flight() {
    let tmp = tempfile::tempdir().unwrap();
    let ipc = run_scenario(tmp.path(), "ipc", LEARNED, &[]);
    let ipc_k1 = run_scenario(tmp.path(), "ipc-k1", LEARNED, &["--in-flight", "1"]);
    let inproc = run_scenario(tmp.path(), "inproc", LEARNED, &["--transport", "inproc"]);
    let again = run_scenario(tmp.path(), "again", LEARNED, &["--transport", "inproc", "--threads", "1"]);
    let bytes = |d: &std::path::Path, f: &str| std::fs::read(d.join(f)).unwrap();
    for other in [&ipc_k1, &inproc, &again] {
        assert_eq!(bytes(&ipc, "episodes.csv"), bytes(other, "episodes.csv"));
        assert_eq!(bytes(&ipc, "learned.json"), bytes(other, "learned.json"));
        assert_eq!(summary(&ipc)["trace_hash"], summary(other)["trace_hash"]);
    }
    // It learned something: both AUVs have tables with samples.
    let file: LearnedFile = serde_json::from_slice(&bytes(&ipc, "learned.json")).unwrap();
    let tables = &file.cells[&0];
    assert_eq!(tables.len(), 2);
    for t in tables.values() {
        assert!(t.arms.values().flatten().map(|a| a.n).sum::<u32>() > 48, "{t:?}");
    }
    // Another seed learns something else.
    let other = run_scenario(tmp.path(), "seed6", LEARNED, &["--transport", "inproc", "--seed", "6"]);
    assert_ne!(bytes(&ipc, "learned.json"), bytes(&other, "learned.json"));
}

#[test]
fn the_learner_converges_to_a_clearly_best_policy() {
    // S = 1800 s makes the satellite dear and R-STAR-GOTO's search is slow:
    // R-GOTO is clearly best. After exploring, the learner tries it first in
    // the context it meets most, and the team does as well as with the fixed
    // [R-GOTO, R-SATELLITE] on the same episodes (same ocean draws).
    let tmp = tempfile::tempdir().unwrap();
    let base = "episodes = 120\nseed = 2\n[constants]\nsatellite_cost_s = 1800\n[current]\nsd_x = 0.05\nsd_y = 0.05\n";
    let learned = format!(
        "{base}[replan]\ncost = \"learned\"\npolicies = [\"R-SATELLITE\", \"R-STAR-GOTO\", \"R-GOTO\"]\nexplore_episodes = 60\n"
    );
    let fixed = format!("{base}[replan]\npolicies = [\"R-GOTO\", \"R-SATELLITE\"]\n");
    let l = run_scenario(tmp.path(), "learned", &learned, &["--transport", "inproc"]);
    let f = run_scenario(tmp.path(), "fixed", &fixed, &["--transport", "inproc"]);
    let file: LearnedFile = serde_json::from_slice(&std::fs::read(l.join("learned.json")).unwrap()).unwrap();
    let table = &file.cells[&0][&1];
    let (context, _) = table.arms.iter().max_by_key(|(_, arms)| arms.iter().map(|a| a.n).sum::<u32>()).unwrap();
    let candidates = [PolicyKind::Satellite, PolicyKind::StarGoto, PolicyKind::Goto];
    assert_eq!(table.order(*context, &candidates, 0.0)[0], PolicyKind::Goto, "{table:?}");
    let late = |d: &std::path::Path| completions(d)[60..].iter().sum::<f64>() / 60.0;
    let (lm, fm) = (late(&l), late(&f));
    assert!(lm <= fm * 1.01, "learned {lm} s against fixed R-GOTO {fm} s over episodes 60..120");
}

#[test]
fn a_saved_table_loads_back_and_steers_the_first_choice() {
    let tmp = tempfile::tempdir().unwrap();
    let first = run_scenario(tmp.path(), "first", LEARNED, &["--transport", "inproc"]);
    let saved = first.join("learned.json");
    let file: LearnedFile = serde_json::from_slice(&std::fs::read(&saved).unwrap()).unwrap();
    // The file form round-trips exactly.
    let again: LearnedFile = serde_json::from_str(&serde_json::to_string(&file).unwrap()).unwrap();
    assert_eq!(file, again);

    // A scenario that loads it starts every AUV from those tables.
    let text = format!(
        "episodes = 1\nseed = 5\n[current]\nsd_x = 0.1\nsd_y = 0.1\n[replan]\ncost = \"learned\"\n\
         explore_episodes = 0\ntable = \"{}\"\n",
        saved.display()
    );
    let s = scenario(&text);
    assert_eq!(s.learning.start, file.cells[&0]);
    // Its first Algorithm 1 lists the policies in the table's order, which is
    // not the configured order an empty table gives.
    let loaded = run_scenario(tmp.path(), "loaded", &text, &["--transport", "inproc"]);
    let scratch =
        run_scenario(tmp.path(), "scratch", &text.replace("table =", "# table ="), &["--transport", "inproc"]);
    let first_call = |d: &std::path::Path| {
        let trace = std::fs::read_to_string(d.join("trace.jsonl")).unwrap();
        let line = trace.lines().find(|l| l.contains("\"event\":\"algorithm1\"")).unwrap().to_string();
        line.split("\"detail\":").nth(1).unwrap().to_string()
    };
    let (from_table, from_zero) = (first_call(&loaded), first_call(&scratch));
    assert!(from_zero.contains("policies R-SATELLITE, R-GOTO-SATELLITE, R-GOTO, R-CONNECT-GOTO, R-STAR-GOTO"));
    assert_ne!(from_table, from_zero, "the loaded table reorders the policies");
    // And a missing or malformed table is refused with exit 2.
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, "[replan]\ncost = \"learned\"\ntable = \"nowhere.json\"\n").unwrap();
    let o = auvsim(&["check", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("replan.table: cannot read"), "{}", stderr(&o));
}
