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

/// A gate that answers every CONNECT a microsecond later than the
/// built-in one: the Python federate a user changed since the run.
const LATE_GATE: &str = r#"
from auvsim_fed.host import main
from auvsim_fed.wifi import WifiGate


class LateGate(WifiGate):
    def advance(self, inbox, out):
        before = len(out.messages)
        super().advance(inbox, out)
        for m in out.messages[before:]:
            if m.time_us > 0:
                m.time_us += 1


if __name__ == "__main__":
    main(lambda role, cell: LateGate(cell.scenario))
"#;

#[test]
fn a_python_federate_replays_alone_under_pdb_and_a_changed_one_is_caught() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = run.to_str().unwrap();
    let gate = repo().join("examples/python/wifi.py");
    let command = format!("{} {}", py.display(), gate.display());
    let o = auvsim(&[
        "run",
        "--episodes",
        "6",
        "--quiet",
        "--out",
        out,
        "--record",
        "wifi",
        "--federate",
        &format!("wifi={command}"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The Python host records the wire structs as the Rust host does, and
    // marks the record as its own.
    let first = std::fs::read_to_string(run.join("parts/wifi.record.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(first.lines().next().unwrap()).unwrap();
    assert_eq!(first["host"], "python");
    assert!(first["entries"][0]["at_us"].is_i64(), "{first}");

    let replay = |script: &std::path::Path, pdb: bool| {
        let mut c = std::process::Command::new(&py);
        if pdb {
            c.args(["-m", "pdb"]);
        }
        c.arg(script).args(["--replay", out, "--role", "wifi"]);
        c.stdin(std::process::Stdio::piped()).stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped());
        let mut child = c.spawn().unwrap();
        // Under pdb: continue to the end, then quit.
        use std::io::Write;
        child.stdin.take().unwrap().write_all(b"c\nq\n").unwrap();
        child.wait_with_output().unwrap()
    };
    let o = replay(&gate, false);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("every one as recorded"), "{}", stdout(&o));
    let o = replay(&gate, true);
    assert!(stdout(&o).contains("replayed wifi:") && stdout(&o).contains("every one as recorded"), "{}", stdout(&o));

    let late = tmp.path().join("late_gate.py");
    std::fs::write(&late, LATE_GATE).unwrap();
    let o = replay(&late, false);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("(granted by the clock): message 1 to auv:") && err.contains("differs in time_us"), "{err}");
    let (recorded, replayed) = (
        err.lines().find(|l| l.trim_start().starts_with("recorded:")).unwrap(),
        err.lines().find(|l| l.trim_start().starts_with("replayed:")).unwrap(),
    );
    let time = |l: &str| -> i64 { l.split("time_us=").nth(1).unwrap().split(',').next().unwrap().parse().unwrap() };
    assert_eq!(time(replayed), time(recorded) + 1, "{err}");

    // Each host replays its own records, and says which to use.
    let o = auvsim(&["replay", out, "--role", "wifi"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("a Python host made this record"), "{}", stderr(&o));
    let rust = tmp.path().join("rust");
    let o = auvsim(&["run", "--episodes", "2", "--quiet", "--out", rust.to_str().unwrap(), "--record", "wifi"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = std::process::Command::new(&py)
        .arg(&gate)
        .args(["--replay", rust.to_str().unwrap(), "--role", "wifi"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("a rust host made this record"), "{}", stderr(&o));
    // A record that is not one is bad input, named by file and line.
    std::fs::write(run.join("parts/wifi.record.jsonl"), "{\"host\":\"python\",\"round\":1}\n").unwrap();
    let o = replay(&gate, false);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("wifi.record.jsonl:1:"), "{}", stderr(&o));
    // A role that is none is bad input too, named.
    let o = std::process::Command::new(&py).arg(&gate).args(["--replay", out, "--role", "bogus"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--role: unknown federate `bogus`"), "{}", stderr(&o));
}

#[test]
fn an_outside_program_that_does_not_record_fails_the_run_naming_it() {
    let Some(py) = python() else { return };
    // The Python gate with AUVSIM_RECORD taken away: a correct federate
    // that does not honour the variable. The run's results are whole, but
    // the record asked for is missing: the run fails naming it.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let gate = repo().join("examples/python/wifi.py");
    let command = format!("wifi=env -u AUVSIM_RECORD {} {}", py.display(), gate.display());
    let o = auvsim(&[
        "run",
        "--episodes",
        "2",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--record",
        "wifi",
        "--federate",
        &command,
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--record wifi: the outside program") && stderr(&o).contains("wrote no"),
        "{}",
        stderr(&o)
    );
    assert!(out.join("episodes.csv").exists(), "the results are kept");
}
