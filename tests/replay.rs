//! `auvsim replay`: one federate run again alone from a co-sim run's record
//! (`--record ROLE`, issue 24). The record changes nothing of the run; the
//! replay sends every message, report and hand-over as recorded; a
//! difference is caught at the first message, with both sides shown.

mod common;
use common::*;

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

#[test]
fn a_recorded_federate_replays_alone_with_the_same_messages() {
    let tmp = tempfile::tempdir().unwrap();
    let (plain, recorded) = (tmp.path().join("plain"), tmp.path().join("recorded"));
    let o = auvsim(&["run", "--episodes", "4", "--quiet", "--out", plain.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = recorded.to_str().unwrap();
    let o = auvsim(&["run", "--episodes", "4", "--quiet", "--out", out, "--record", "wifi", "--record", "auv:1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Recording is not a result: the same bytes as without it.
    assert_eq!(summary(&plain)["trace_hash"], summary(&recorded)["trace_hash"]);
    let csv = |d: &std::path::Path| std::fs::read(d.join("episodes.csv")).unwrap();
    assert_eq!(csv(&plain), csv(&recorded));
    for role in ["wifi", "auv:1"] {
        let o = auvsim(&["replay", out, "--role", role]);
        assert!(o.status.success(), "{role}: {}", stderr(&o));
        let said = stdout(&o);
        let rounds: u64 =
            said.split(": ").nth(1).and_then(|s| s.split(' ').next()).and_then(|n| n.parse().ok()).unwrap();
        assert!(rounds > 10 && said.contains("every one as recorded"), "{role}: {said}");
    }
}

#[test]
fn a_federate_that_sends_otherwise_is_caught_at_the_first_differing_message() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = run.to_str().unwrap();
    let o = auvsim(&["run", "--episodes", "2", "--quiet", "--out", out, "--record", "wifi"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The record of a gate that answered one CONNECT a microsecond late:
    // what the replayed (unchanged) gate sends now differs there.
    let path = run.join("parts/wifi.record.jsonl");
    let mut rounds: Vec<serde_json::Value> =
        std::fs::read_to_string(&path).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let changed = rounds.iter_mut().find(|r| !r["sent"].as_array().unwrap().is_empty()).unwrap();
    let round = changed["round"].as_u64().unwrap();
    let first = &mut changed["sent"][0][1][0]["time_us"];
    *first = serde_json::json!(first.as_i64().unwrap() + 1);
    let text: String = rounds.iter().map(|r| format!("{r}\n")).collect();
    std::fs::write(&path, text).unwrap();
    let o = auvsim(&["replay", out, "--role", "wifi"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(&format!("round {round} (granted by the clock): message 1 to auv:")), "{err}");
    let (recorded, replayed) = (
        err.lines().find(|l| l.trim_start().starts_with("recorded:")).unwrap(),
        err.lines().find(|l| l.trim_start().starts_with("replayed:")).unwrap(),
    );
    assert!(recorded.contains("Linked") && replayed.contains("Linked") && recorded != replayed, "{err}");
}

#[test]
fn a_replay_without_its_record_and_a_record_in_process_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = run.to_str().unwrap();
    let o = auvsim(&["run", "--episodes", "1", "--quiet", "--out", out]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = auvsim(&["replay", out, "--role", "ocean"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("make the run with --record ocean"), "{}", stderr(&o));
    let o = auvsim(&["replay", out, "--role", "auv:7"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("only 2 AUVs"), "{}", stderr(&o));
    let elsewhere = tmp.path().join("inproc");
    let o = auvsim(&["run", "--transport", "inproc", "--record", "wifi", "--out", elsewhere.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--record") && stderr(&o).contains("iceoryx2"), "{}", stderr(&o));
}
