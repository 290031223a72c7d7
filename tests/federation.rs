//! The open federation (docs/PROTOCOL.md): federates written elsewhere join
//! a run through the published contract, give the same bytes as the
//! built-in ones, and are named and cleaned up like them when they break it.
//!
//! The Python tests need the project's venv (`python/setup-venv.sh`, which
//! `./run.sh` and `.ci/run` run). Without it they say so and pass, unless
//! `AUVSIM_REQUIRE_PYTHON=1` (set by `.ci/run`), which makes a missing venv
//! a failure.

mod common;

use auvsim_ipc::cleanup::files_with_prefix;
use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn scripted() -> String {
    repo().join("configs/scripted-current.toml").to_string_lossy().into_owned()
}

fn run(out: &Path, extra: &[&str]) -> std::process::Output {
    run_on(&scripted(), out, extra)
}

fn run_on(scenario: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["run", scenario, "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    Command::new(bin_dir().join("auvsim")).args(&args).current_dir(repo()).output().expect("run auvsim")
}

/// Runs `scenario` with the built-in federates and with `federates` in their
/// place (`--federate ROLE=COMMAND` pairs); both must succeed and give the
/// same episodes.csv and trace hash. Returns the two out folders.
fn same_bytes_as_built_in(scenario: &str, dir: &Path, federates: &[&str]) -> (PathBuf, PathBuf) {
    let (rust, outside) = (dir.join("built-in"), dir.join("outside"));
    let o = run_on(scenario, &rust, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run_on(scenario, &outside, federates);
    assert!(o.status.success(), "{scenario}: {}", stderr(&o));
    let csv = |d: &Path| std::fs::read(d.join("episodes.csv")).unwrap();
    assert_eq!(csv(&rust), csv(&outside), "{scenario}: episodes.csv differs");
    assert_eq!(summary(&rust)["trace_hash"], summary(&outside)["trace_hash"], "{scenario}");
    (rust, outside)
}

/// `--federate` flags putting the SDK's planner, wifi and satellite gates
/// (examples/python) in place of the built-in ones.
fn python_planner_and_gates(py: &Path) -> Vec<String> {
    ["planner", "wifi", "satellite"]
        .iter()
        .flat_map(|r| ["--federate".to_string(), format!("{r}={} examples/python/{r}.py", py.display())])
        .collect()
}

/// A scenario file of a 4-AUV team in a current of sd 0.08 with `policies`.
fn team_of_four(dir: &Path, seed: u32, episodes: u32, policies: &str) -> String {
    let path = dir.join(format!("team4-seed{seed}.toml"));
    let text = format!(
        "seed = {seed}\nepisodes = {episodes}\n[plan]\nauvs = 4\n[current]\nsd_x = 0.08\nsd_y = 0.08\n\
         [replan]\npolicies = [{policies}]\n"
    );
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

#[test]
fn the_layout_table_is_checked_from_python_too() {
    let Some(py) = python() else { return };
    let o = Command::new(py)
        .args(["-m", "unittest", "discover", "-s", "python/tests", "-p", "test_*.py"])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(o.status.success(), "python layout tests failed: {}", stderr(&o));
}

#[test]
fn the_python_scripted_ocean_gives_the_rust_oceans_bytes() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let (rust, python) = (tmp.path().join("rust"), tmp.path().join("python"));
    let o = run(&rust, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ocean = format!("ocean={} examples/python/ocean.py", py.display());
    let o = run(&python, &["--federate", &ocean]);
    assert!(o.status.success(), "{}", stderr(&o));
    for file in ["episodes.csv", "trace.jsonl"] {
        let (a, b) = (std::fs::read(rust.join(file)).unwrap(), std::fs::read(python.join(file)).unwrap());
        assert!(a == b, "{file} differs between the Rust and the Python ocean");
    }
    assert_eq!(summary(&rust)["trace_hash"], summary(&python)["trace_hash"]);
    // The scenario does displace: the comparison is not of two empty oceans.
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    assert!(trace.contains("displaced by (0.128000, -0.031000) km"), "the scripted current did not act");
}

/// A Python ocean that breaks the contract (python/tests/misbehaving_ocean.py)
/// ends the run with exit 1 and one final message naming what went wrong;
/// nothing of the run is left.
fn misbehaves(mode: &str, needles: &[&str]) {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let prefix = format!("auvsimtest_fed_{mode}_{}_", std::process::id());
    let ocean = format!("ocean={} python/tests/misbehaving_ocean.py --mode {mode}", py.display());
    let started = std::time::Instant::now();
    let o = run(&tmp.path().join("out"), &["--federate", &ocean, "--prefix", &prefix, "--round-timeout-ms", "1000"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{mode}: {err}");
    let last = err.lines().rfind(|l| l.starts_with("error: ")).unwrap_or_default();
    for n in needles {
        assert!(last.contains(n), "{mode}: expected `{n}` in the final message: {err}");
    }
    if mode != "hang" {
        // A process that failed is named as failed, not also as silent.
        assert!(!err.contains("did not answer"), "{mode}: a misleading timeout: {err}");
    }
    assert!(started.elapsed() < DETECTION, "{mode}: took {:?}", started.elapsed());
    assert_eq!(files_with_prefix(&prefix), Vec::<PathBuf>::new(), "{mode}: shared-memory files left");
    assert_eq!(processes_mentioning(&prefix), Vec::<u32>::new(), "{mode}: processes left");
}

#[test]
fn a_killed_python_federate_is_named() {
    misbehaves("die", &["process ocean", "killed (SIGKILL)"]);
}

/// The line of python/tests/misbehaving_ocean.py that carries `marker`.
fn marker_line(marker: &str) -> usize {
    let text = std::fs::read_to_string("python/tests/misbehaving_ocean.py").unwrap();
    1 + text.lines().position(|l| l.contains(marker)).unwrap_or_else(|| panic!("no {marker} in the file"))
}

#[test]
fn a_bug_in_a_python_federates_code_is_named_with_its_file_and_line() {
    let at = format!("misbehaving_ocean.py:{}, in drift_per_surfacing", marker_line("BUG(raise)"));
    misbehaves("raise", &["process ocean", "exited with status 1", "ZeroDivisionError: float division by zero", &at]);
}

#[test]
fn a_python_hook_that_returns_the_wrong_shape_is_named_with_its_definition() {
    let at = format!("misbehaving_ocean.py:{}: Misbehaving.displace", marker_line("BUG(arity)"));
    misbehaves("arity", &[&at, "returned 2 values (0.0, 0.0); it must return (dx, dy, note)"]);
}

#[test]
fn a_hung_python_federate_is_caught_by_the_watchdog() {
    misbehaves("hang", &["ocean did not answer within 1000 ms"]);
}

#[test]
fn a_python_federate_sending_a_non_finite_position_is_named_with_the_field() {
    misbehaves("nan", &["malformed message from ocean", "field `pos`", "not a finite position"]);
}

#[test]
fn a_python_federate_sending_an_unknown_tag_is_named_with_the_field() {
    misbehaves("tag", &["malformed message from ocean", "field `body` = 77"]);
}

#[test]
fn a_python_federate_speaking_another_protocol_version_is_named_with_both_versions() {
    misbehaves("version", &["ocean speaks auvsim protocol 99", "this clock speaks protocol 2"]);
}

#[test]
fn the_gyre_ocean_moves_vehicles_the_built_in_ocean_cannot() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("gyre");
    let ocean = format!("ocean={} examples/python/gyre_ocean.py --amplitude 2e-5", py.display());
    let calm = repo().join("configs/calm.toml").to_string_lossy().into_owned();
    let o = run_on(&calm, &out, &["--federate", &ocean]);
    assert!(o.status.success(), "{}", stderr(&o));
    let trace = std::fs::read_to_string(out.join("trace.jsonl")).unwrap();
    let drifts: Vec<&str> = trace.lines().filter(|l| l.contains("double gyre over a")).collect();
    assert!(!drifts.is_empty(), "no gyre drift traced");
    assert!(drifts.iter().all(|l| !l.contains("displaced by (0.000000, 0.000000)")), "a dive without drift");
    // A current that depends on where and when: the surfacings differ.
    let distinct: std::collections::BTreeSet<&str> =
        drifts.iter().filter_map(|l| l.split("displaced by ").nth(1)).collect();
    assert!(distinct.len() > 1, "every dive drifted the same: {distinct:?}");
}

/// The SDK's satellite gate (python/auvsim_fed/satellite.py) gives the
/// built-in gate's bytes on a scenario that calls the satellite in every
/// episode, and is refused where the fault plan acts inside the gate.
#[test]
fn the_python_satellite_gate_gives_the_built_in_gates_bytes() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let scenario = repo().join("configs/satellite-only.toml").to_string_lossy().into_owned();
    let gate = format!("satellite={} examples/python/satellite.py", py.display());
    let (rust, _) = same_bytes_as_built_in(&scenario, tmp.path(), &["--federate", &gate]);
    let a = summary(&rust);
    assert!(a["sat_calls_mean"].as_f64().unwrap() >= 1.0, "the scenario must call the satellite: {a}");

    let outage = repo().join("configs/faults/satellite-outage.toml").to_string_lossy().into_owned();
    let o = run_on(&outage, &tmp.path().join("outage"), &["--federate", &gate]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("[faults] (a satellite outage) would be silently dropped"), "{err}");
}

/// The SDK's wifi gate (python/auvsim_fed/wifi.py) gives the built-in
/// gate's bytes: on the default scenario (the default trace hash), and on a
/// 4-AUV team whose CONNECTs link groups of four and whose listens expire
/// in the late phase, with the SDK's satellite gate beside it.
#[test]
fn the_python_wifi_gate_gives_the_built_in_gates_bytes() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let wifi = format!("wifi={} examples/python/wifi.py", py.display());
    let satellite = format!("satellite={} examples/python/satellite.py", py.display());
    let default = repo().join("configs/default.toml").to_string_lossy().into_owned();
    let o = run_on(&default, &tmp.path().join("default"), &["--federate", &wifi]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&tmp.path().join("default"));
    assert_eq!(s["trace_hash"], "ce17da6b02519e560566dced331490f0b8cfa7733e716669d57ee6587ea49ba1");

    let team4 = team_of_four(tmp.path(), 2, 8, "\"R-STAR-GOTO\", \"R-CONNECT-GOTO\", \"R-GOTO-SATELLITE\"");
    let both = ["--federate", wifi.as_str(), "--federate", satellite.as_str()];
    let (_, python) = same_bytes_as_built_in(&team4, &tmp.path().join("team4"), &both);
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    assert!(
        trace.contains("auv:1, auv:2, auv:3 linked") || trace.contains("auv:2, auv:3, auv:4 linked"),
        "no group of four"
    );
    assert!(trace.contains("heard nothing from"), "no listen expired");
}

/// Issue 24's must-hold: the Python planner, wifi gate and satellite gate
/// replacing the built-in ones at once give the built-in trace hash and
/// episodes.csv on the default scenario, and on a 4-AUV team that calls the
/// satellite about 30 times an episode (holds, gos and releases of groups
/// of four).
#[test]
fn the_python_planner_and_gates_together_give_the_built_in_bytes() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let flags = python_planner_and_gates(&py);
    let all: Vec<&str> = flags.iter().map(String::as_str).collect();
    let team4 = team_of_four(tmp.path(), 3, 6, "\"R-SATELLITE\"");
    let default = repo().join("configs/default.toml").to_string_lossy().into_owned();
    for (name, scenario) in [("default", default), ("team4", team4)] {
        let (rust, python) = same_bytes_as_built_in(&scenario, &tmp.path().join(name), &all);
        let a = summary(&rust);
        if name == "default" {
            assert_eq!(a["trace_hash"], "ce17da6b02519e560566dced331490f0b8cfa7733e716669d57ee6587ea49ba1");
        } else {
            assert!(a["sat_calls_mean"].as_f64().unwrap() > 10.0, "{a}");
            let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
            for order in ["hold: CONNECT", "go: GOTO", "proceed at"] {
                assert!(trace.contains(order), "{name}: no `{order}` reply");
            }
        }
    }
}

/// docs/TUTORIAL.md's two programs run as written: the SDK's copy of the
/// wifi gate gives the built-in trace hash, the murky gate changes the
/// mission (more replans, a later team).
#[test]
fn the_tutorial_runs_as_written() {
    let Some(py) = python() else { return };
    let o = Command::new(py).args(["examples/python/murky_compare.py", "6"]).current_dir(repo()).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{}{text}", stderr(&o));
    let row = |name: &str| -> Vec<String> {
        let line = text.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("no {name} row: {text}"));
        line[name.len()..].split_whitespace().map(String::from).collect()
    };
    let (rust, copy, murky) = (row("built-in"), row("SDK copy"), row("murky"));
    assert_eq!(rust, copy, "the SDK's gate is the built-in one: {text}");
    assert_ne!(rust[3], murky[3], "the murky gate changed nothing: {text}");
    let replans = |r: &[String]| r[2].parse::<f64>().unwrap();
    assert!(replans(&murky) > replans(&rust), "murky water should cost replans: {text}");
    let doc = std::fs::read_to_string(repo().join("docs/TUTORIAL.md")).unwrap();
    let program = std::fs::read_to_string(repo().join("examples/python/murky_wifi.py")).unwrap();
    let class = &program[program.find("from auvsim_fed.host").unwrap()..];
    assert!(doc.contains(class.trim_end()), "docs/TUTORIAL.md shows another murky_wifi.py than the one tested");
}

/// Issue 24's must-hold under faults: a fault plan that restarts the
/// planner, the satellite gate and the wifi gate (with sessions open, so the
/// gate resends to the fresh planner and the AUVs call the fresh gate
/// again) gives the built-in bytes with the Python ones in their place.
#[test]
fn the_python_planner_and_gates_survive_their_restarts_with_the_built_in_bytes() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let flags = python_planner_and_gates(&py);
    let all: Vec<&str> = flags.iter().map(String::as_str).collect();
    let plan = repo().join("configs/faults/restart-planner-and-gates.toml").to_string_lossy().into_owned();
    let (_, python) = same_bytes_as_built_in(&plan, tmp.path(), &all);
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    assert_eq!(trace.matches("\"event\":\"rejoined\"").count(), 3, "three fresh processes");
    assert!(trace.contains("open session to the restarted planner"), "no resend to the fresh planner");
}

/// The fault plan's kills and restarts of AUVs with the Python planner and
/// gates in place of the built-in ones: a lost vehicle (nothing reaches it,
/// its partners are released), a crashed one (its listen and session
/// dropped, its mission log kept and handed back when the fresh process
/// calls), and the explorer's regressions of a lost partner in a team of
/// four (their satellite drops draw from the Rust stream, so the built-in
/// satellite gate stays) give the built-in bytes.
#[test]
fn the_python_planner_and_gates_play_kills_and_restarts_of_auvs_with_the_built_in_bytes() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let flags = python_planner_and_gates(&py);
    let all: Vec<&str> = flags.iter().map(String::as_str).collect();
    let path = |p: &str| repo().join(p).to_string_lossy().into_owned();
    let (_, killed) = same_bytes_as_built_in(&path("configs/faults/kill-auv2.toml"), &tmp.path().join("kill"), &all);
    let (_, restarted) =
        same_bytes_as_built_in(&path("configs/faults/restart-auv1.toml"), &tmp.path().join("restart"), &all);
    let trace = |d: &Path| std::fs::read_to_string(d.join("trace.jsonl")).unwrap();
    assert!(trace(&killed).contains("auv:2 is lost"), "no loss in the kill run");
    let restarted = trace(&restarted);
    for said in ["\"event\":\"crash_log\"", "resume at step"] {
        assert!(restarted.contains(said), "the restart run has no `{said}`");
    }
    // planner and wifi only: every flag pair but the satellite's.
    let (planner_wifi, _) = all.split_at(4);
    for name in ["team4-lost-partner-release", "team4-restart-after-lost-release"] {
        let scenario = path(&format!("tests/regressions/{name}.toml"));
        same_bytes_as_built_in(&scenario, &tmp.path().join(name), planner_wifi);
    }
}

/// An outside ocean that does not act on the scenario's current is refused
/// naming the key, never run as if the sea were calm (issue 24: a user's
/// ocean on sd 0.05 gave "sd 0.0 s" and no warning).
#[test]
fn an_outside_ocean_that_ignores_the_scenarios_current_is_refused_naming_it() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let ocean = format!("ocean={} examples/python/gyre_ocean.py", py.display());
    let default = repo().join("configs/default.toml").to_string_lossy().into_owned();
    let o = run_on(&default, &tmp.path().join("out"), &["--federate", &ocean]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let last = err.lines().rfind(|l| l.starts_with("error: ")).unwrap_or_default();
    for needle in ["[current] (model gaussian, sd_x 0.05, sd_y 0.05)", "silently dropped", "GyreOcean", "honours"] {
        assert!(last.contains(needle), "expected `{needle}`: {err}");
    }
    // No episode ran on a calm sea in the scenario's place.
    let episodes = std::fs::read_to_string(tmp.path().join("out/episodes.csv")).unwrap_or_default();
    assert!(episodes.lines().count() <= 1, "episodes were kept: {episodes}");
}

#[test]
fn outside_federates_are_refused_where_they_cannot_work() {
    let s = scripted();
    refused(&["run", &s, "--federate", "boat=python3 x.py"], "unknown federate `boat`");
    refused(&["run", &s, "--federate", "auv:9=python3 x.py"], "only 2 AUVs");
    refused(&["run", &s, "--federate", "ocean"], "expected ROLE=COMMAND");
    refused(&["run", &s, "--federate", "ocean= "], "the command is empty");
    refused(&["run", &s, "--transport", "inproc", "--federate", "ocean=python3 x.py"], "need --transport iceoryx2");
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, "[federates]\nsubmarine = \"python3 x.py\"\n").unwrap();
    refused(&["run", bad.to_str().unwrap()], "federates.submarine");
}

#[test]
fn a_scenario_can_name_an_outside_federate() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(scripted()).unwrap().replace("file = \"table1.plan\"", "");
    let plan = std::fs::read_to_string(repo().join("configs/table1.plan")).unwrap();
    let scenario =
        format!("{text}\n[federates]\nocean = \"{} {}/examples/python/ocean.py\"\n", py.display(), repo().display())
            .replace("[plan]\n", &format!("[plan]\ninline = \"\"\"\n{plan}\"\"\"\n"));
    // A command from a file runs only when asked for.
    let file = tmp.path().join("unasked.toml");
    std::fs::write(&file, &scenario).unwrap();
    refused(&["run", file.to_str().unwrap()], "--allow-federates");
    let out = run_scenario(tmp.path(), "outside", &scenario, &["--allow-federates"]);
    let s = summary(&out);
    let procs = s["processes"].to_string();
    assert!(procs.contains("ocean (outside: "), "{procs}");
}

// ---- the Python AUV (python/auvsim_fed/auv.py, docs/PROTOCOL.md §14) ----

/// `--federate auv:i=…` for AUVs 1..=n, each running `script`.
fn python_auvs(py: &Path, n: u16, script: &str) -> Vec<String> {
    (1..=n).flat_map(|i| ["--federate".to_string(), format!("auv:{i}={} {script}", py.display())]).collect()
}

/// [`same_bytes_as_built_in`], and tracks.csv too (the AUVs write the tracks).
fn same_bytes_and_tracks(scenario: &str, dir: &Path, federates: &[String]) -> (PathBuf, PathBuf) {
    let flags: Vec<&str> = federates.iter().map(String::as_str).collect();
    let (rust, python) = same_bytes_as_built_in(scenario, dir, &flags);
    let tracks = |d: &Path| std::fs::read(d.join("tracks.csv")).unwrap();
    assert!(tracks(&rust).len() > 1000, "{scenario}: the built-in run has no tracks to compare");
    assert!(tracks(&rust) == tracks(&python), "{scenario}: tracks.csv differs");
    (rust, python)
}

/// The Python AUV in place of both built-in ones gives the built-in trace
/// hash, episodes.csv and tracks.csv on the default scenario, and so does
/// one Python AUV beside a built-in one.
#[test]
fn the_python_auvs_give_the_built_in_bytes_on_the_default_scenario() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let default = repo().join("configs/default.toml").to_string_lossy().into_owned();
    let both = python_auvs(&py, 2, "examples/python/auv.py");
    let (rust, python) = same_bytes_and_tracks(&default, &tmp.path().join("both"), &both);
    assert_eq!(summary(&python)["trace_hash"], "ce17da6b02519e560566dced331490f0b8cfa7733e716669d57ee6587ea49ba1");
    // The Python processes wrote the AUVs' parts (their traffic file says so).
    let traffic = std::fs::read_to_string(python.join("parts/auv-2.traffic.json")).unwrap();
    assert!(traffic.contains("\"cpu_s\": "), "auv:2 was not the Python AUV: {traffic}");
    assert!(std::fs::read_to_string(rust.join("trace.jsonl")).unwrap().contains("running R-GOTO"));
    let one = python_auvs(&py, 1, "examples/python/auv.py");
    same_bytes_and_tracks(&default, &tmp.path().join("one"), &one);

    // `[run] trace_episodes`: only the first episodes are traced, by the
    // Python host as by the Rust one (it traced every episode before).
    let text = std::fs::read_to_string(&default).unwrap().replace("file = \"table1.plan\"", "auvs = 2");
    let few = tmp.path().join("few.toml");
    std::fs::write(&few, format!("{text}\n[run]\ntrace_episodes = 3\n")).unwrap();
    let mut all = both.clone();
    all.extend(python_planner_and_gates(&py));
    let (_, python) = same_bytes_and_tracks(few.to_str().unwrap(), &tmp.path().join("few"), &all);
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    assert!(trace.contains("\"episode\":2,") && !trace.contains("\"episode\":3,"), "episodes 0-2 traced, no more");
}

/// A 4-AUV team (rendezvous of four, satellite calls and the planner's
/// orders) with every AUV in Python; then with the planner and the gates in
/// Python too, only the ocean and the clock being the built-in ones.
#[test]
fn four_python_auvs_give_the_built_in_bytes() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let team4 = team_of_four(tmp.path(), 2, 8, "\"R-GOTO\", \"R-SATELLITE\"");
    let auvs = python_auvs(&py, 4, "examples/python/auv.py");
    let (_, python) = same_bytes_and_tracks(&team4, &tmp.path().join("auvs"), &auvs);
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    for said in ["running R-SATELLITE", "\"event\":\"orders\"", "CONNECT with auv:2, auv:3, auv:4 complete"] {
        assert!(trace.contains(said), "the team of four has no `{said}`");
    }
    // R-STAR-GOTO: its phase and first point are the Rust core's ChaCha8 draws (chacha.py).
    let star = team_of_four(tmp.path(), 5, 6, "\"R-STAR-GOTO\", \"R-CONNECT-GOTO\", \"R-GOTO-SATELLITE\"");
    let (_, python) = same_bytes_and_tracks(&star, &tmp.path().join("star"), &auvs);
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    assert!(trace.matches("running R-STAR-GOTO").count() > 20, "R-STAR-GOTO hardly ran");
    let mut all = auvs.clone();
    all.extend(python_planner_and_gates(&py));
    same_bytes_and_tracks(&team4, &tmp.path().join("all"), &all);
}

/// The AUV's rules beyond the default scenario (PROTOCOL §14): AT and NEAR
/// with a β that lets R-GOTO restore NEAR, a plan SATELLITE step, a
/// rendezvous of three, the `predicted` sort over four policies; failed
/// satellite sessions (an outage in `fail` mode); the planner's and gates'
/// restarts (the AUVs send their requests again).
#[test]
fn the_python_auv_follows_the_rules_beyond_the_default_scenario() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let plan_file = repo().join("configs/table1.plan").to_string_lossy().into_owned();
    let rules = tmp.path().join("rules.toml");
    std::fs::write(
        &rules,
        "seed = 7\nepisodes = 10\n[team]\nstart = [[1.0, 3.0], [1.0, 3.0], [2.0, 2.0]]\n[plan]\ninline = \"\"\"\n\
         AUV 1\nINITIAL\nCONNECT 2\nYOYO 4 4; AT(4, 4)\nYOYO 6 5; NEAR(6, 5, 0.05, 0.05); CANCONNECT(2)\n\
         CONNECT 2\nSATELLITE\nCONNECT 2 3\nGOTO 2 2; AT(2, 2)\nEND\n\
         AUV 2\nINITIAL\nCONNECT 1\nYOYO 6 5; CANCONNECT(1)\nCONNECT 1\nCONNECT 1 3\nEND\n\
         AUV 3\nINITIAL\nYOYO 3 2; NEAR(3, 2, 0.02, 0.2)\nCONNECT 1 2\nEND\n\"\"\"\n\
         [current]\nsd_x = 0.06\nsd_y = 0.06\n[replan]\n\
         policies = [\"R-GOTO\", \"R-CONNECT-GOTO\", \"R-GOTO-SATELLITE\", \"R-SATELLITE\"]\ncost = \"predicted\"\n\
         beta = { \"R-GOTO\" = [\"CANCONNECT\", \"NEAR\"] }\n",
    )
    .unwrap();
    let (_, python) = same_bytes_and_tracks(
        rules.to_str().unwrap(),
        &tmp.path().join("rules"),
        &python_auvs(&py, 3, "examples/python/auv.py"),
    );
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    for said in ["NEAR(6, 5, 0.05, 0.05) at", "AT(4, 4) at", "session opened", "CANCONNECT failing; policies"] {
        assert!(trace.contains(said), "the rules scenario has no `{said}`");
    }
    let outage = std::fs::read_to_string(repo().join("configs/faults/satellite-outage.toml"))
        .unwrap()
        .replace("mode = \"wait\"", "mode = \"fail\"")
        .replace("until = 6000", "until = 60000")
        .replace("file = \"../table1.plan\"", &format!("file = \"{plan_file}\""))
        .replace("policies = [\"R-GOTO\", \"R-SATELLITE\"]", "policies = [\"R-GOTO-SATELLITE\", \"R-SATELLITE\"]");
    let outage_file = tmp.path().join("outage.toml");
    std::fs::write(&outage_file, outage).unwrap();
    let auvs = python_auvs(&py, 2, "examples/python/auv.py");
    let (_, python) = same_bytes_and_tracks(outage_file.to_str().unwrap(), &tmp.path().join("outage"), &auvs);
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    assert!(trace.contains("CANCONNECT: the satellite session failed"), "no failed session");
    let restarts = repo().join("configs/faults/restart-planner-and-gates.toml").to_string_lossy().into_owned();
    let (_, python) = same_bytes_and_tracks(&restarts, &tmp.path().join("restarts"), &auvs);
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    assert!(trace.contains("sat_request to the restarted satellite"), "no AUV resent to the fresh gate");

    // A campaign of 28 cells (Fig. 7's wifi ranges 0 to 0.3 km; the five
    // policies, `predicted` and `learned`; untraced).
    let fig7 = std::fs::read_to_string(repo().join("configs/experiments/fig7-wifi-range.toml"))
        .unwrap()
        .replace("runs = 400", "runs = 8")
        .replace("\"R-STAR-GOTO\"]", "\"R-STAR-GOTO\", \"predicted\", \"learned\"]")
        .replace("step = 0.02", "step = 0.1")
        .replace("file = \"../table1.plan\"", &format!("file = \"{plan_file}\""));
    let fig7_file = tmp.path().join("fig7.toml");
    std::fs::write(&fig7_file, fig7).unwrap();
    let experiment = |out: &Path, extra: &[String]| {
        let o = Command::new(bin_dir().join("auvsim"))
            .args(["experiment", fig7_file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
            .args(extra)
            .current_dir(repo())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        ["episodes.csv", "summary.csv"].map(|f| std::fs::read(out.join(f)).unwrap())
    };
    let built_in = experiment(&tmp.path().join("fig7-rust"), &[]);
    assert!(built_in[0].len() > 5000, "the experiment ran too little to compare");
    assert!(built_in == experiment(&tmp.path().join("fig7-python"), &auvs), "the experiment's results differ");
}

/// The fault plan's kill and restart of a Python AUV: a lost vehicle (the
/// clock and the launcher end it), a restarted one (its crash with the
/// mission log, the fresh process's rejoin call and RESUME, also while
/// linked), a lost partner in a team of four with satellite drops: the
/// built-in bytes.
#[test]
fn python_auvs_play_their_kills_and_restarts_with_the_built_in_bytes() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let path = |p: &str| repo().join(p).to_string_lossy().into_owned();
    let two = python_auvs(&py, 2, "examples/python/auv.py");
    let (_, killed) = same_bytes_and_tracks(&path("configs/faults/kill-auv2.toml"), &tmp.path().join("kill"), &two);
    let (_, restarted) =
        same_bytes_and_tracks(&path("configs/faults/restart-auv1.toml"), &tmp.path().join("restart"), &two);
    let trace = |d: &Path| std::fs::read_to_string(d.join("trace.jsonl")).unwrap();
    assert!(trace(&killed).contains("auv:2 is lost"), "no loss in the kill run");
    let restarted = trace(&restarted);
    for said in ["asking the planner for plan and position", "\"event\":\"rejoined\"", "resume at step"] {
        assert!(restarted.contains(said), "the restart run has no `{said}`");
    }
    let linked = path("tests/regressions/restart-while-linked.toml");
    same_bytes_and_tracks(&linked, &tmp.path().join("linked"), &two);
    let four = python_auvs(&py, 4, "examples/python/auv.py");
    for name in ["team4-lost-partner-release", "team4-restart-after-lost-release"] {
        same_bytes_and_tracks(&path(&format!("tests/regressions/{name}.toml")), &tmp.path().join(name), &four);
    }
}

/// `cost = "learned"`: the Python AUVs learn the built-in costs (batches,
/// UCB exploration, then greedy) and write the same learned.json, on a pair
/// and on a team of four.
#[test]
fn python_auvs_learn_the_built_in_costs() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let default = std::fs::read_to_string(repo().join("configs/default.toml")).unwrap();
    let pair = tmp.path().join("pair.toml");
    std::fs::write(
        &pair,
        default.replace("file = \"table1.plan\"", "auvs = 2").replace("sd_x = 0.05", "sd_x = 0.1").replace(
            "policies = [\"R-GOTO\", \"R-SATELLITE\"]\ncost = \"fixed\"",
            "policies = [\"R-GOTO\", \"R-CONNECT-GOTO\", \"R-STAR-GOTO\", \"R-GOTO-SATELLITE\", \"R-SATELLITE\"]\n\
             cost = \"learned\"\nbatch = 4\nexplore_episodes = 12",
        ),
    )
    .unwrap();
    let learned = |d: &Path| std::fs::read(d.join("learned.json")).unwrap();
    let (rust, python) = same_bytes_and_tracks(
        pair.to_str().unwrap(),
        &tmp.path().join("pair"),
        &python_auvs(&py, 2, "examples/python/auv.py"),
    );
    assert!(learned(&rust).len() > 200, "nothing learned to compare");
    assert!(learned(&rust) == learned(&python), "learned.json differs");
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    assert!(trace.contains("running R-CONNECT-GOTO") && trace.contains("running R-STAR-GOTO"), "no exploration");
    // Learning on from that table (`[replan] table`), which changes what the AUVs do.
    let on = tmp.path().join("on.toml");
    let table = rust.join("learned.json").to_string_lossy().into_owned();
    let text = std::fs::read_to_string(&pair).unwrap().replace("batch = 4", &format!("batch = 4\ntable = \"{table}\""));
    std::fs::write(&on, text).unwrap();
    let auvs = python_auvs(&py, 2, "examples/python/auv.py");
    let (rust_on, python_on) = same_bytes_and_tracks(on.to_str().unwrap(), &tmp.path().join("on"), &auvs);
    assert!(learned(&rust_on) == learned(&python_on), "learned.json differs when learning on from a table");
    let csv = |d: &Path| std::fs::read(d.join("episodes.csv")).unwrap();
    assert_ne!(csv(&rust_on), csv(&rust), "the table changed nothing: the test would not see it ignored");
    let team4 = team_of_four(tmp.path(), 4, 12, "\"R-GOTO\", \"R-CONNECT-GOTO\", \"R-STAR-GOTO\", \"R-SATELLITE\"");
    let text = std::fs::read_to_string(&team4).unwrap() + "cost = \"learned\"\nbatch = 3\nexplore_episodes = 6\n";
    std::fs::write(&team4, text).unwrap();
    let (rust, python) =
        same_bytes_and_tracks(&team4, &tmp.path().join("team4"), &python_auvs(&py, 4, "examples/python/auv.py"));
    assert!(learned(&rust) == learned(&python), "the team of four's learned.json differs");
    // A restart of auv:1 in episode 4 of 10, one episode per batch: the fresh
    // process learns on from its predecessor's learners (durable state).
    let restart = std::fs::read_to_string(repo().join("configs/faults/restart-auv1.toml"))
        .unwrap()
        .replace("episodes = 3", "episodes = 10")
        .replace("file = \"../table1.plan\"", "auvs = 2")
        .replace(
            "policies = [\"R-GOTO\", \"R-SATELLITE\"]\ncost = \"fixed\"",
            "policies = [\"R-GOTO\", \"R-CONNECT-GOTO\", \"R-STAR-GOTO\", \"R-SATELLITE\"]\ncost = \"learned\"\n\
             batch = 1\nexplore_episodes = 5",
        )
        .replace("at = \"12000s\"", "at = \"12000s\"\nepisode = 4");
    let restart_file = tmp.path().join("restart.toml");
    std::fs::write(&restart_file, restart).unwrap();
    let two = python_auvs(&py, 2, "examples/python/auv.py");
    let (rust, python) = same_bytes_and_tracks(restart_file.to_str().unwrap(), &tmp.path().join("restart"), &two);
    assert!(learned(&rust) == learned(&python), "learned.json differs after a restart");
    let trace = std::fs::read_to_string(python.join("trace.jsonl")).unwrap();
    assert!(trace.contains("\"episode\":4,") && trace.contains("resuming step"), "no restart in episode 4");
}

/// examples/python/spiral_auv.py puts its own policy into Algorithm 1: it
/// runs end to end, the trace names it, its runs are counted in the slot it
/// names (R-CONNECT-GOTO) and the mission changes. What the Python AUV
/// cannot do is refused naming the key: `learned` costs with a policy of
/// its own.
#[test]
fn a_python_auv_with_its_own_policy_runs_and_learned_costs_with_it_are_refused() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let default = repo().join("configs/default.toml").to_string_lossy().into_owned();
    let (rust, spiral) = (tmp.path().join("rust"), tmp.path().join("spiral"));
    let o = run_on(&default, &rust, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let flags = python_auvs(&py, 2, "examples/python/spiral_auv.py");
    let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
    let o = run_on(&default, &spiral, &flags);
    assert!(o.status.success(), "{}", stderr(&o));
    let trace = std::fs::read_to_string(spiral.join("trace.jsonl")).unwrap();
    assert!(trace.contains("running SPIRAL-SEARCH"), "the custom policy never ran");
    assert!(!trace.contains("running R-GOTO"), "R-GOTO ran before the custom policy");
    let (a, b) = (summary(&rust), summary(&spiral));
    assert_ne!(a["trace_hash"], b["trace_hash"]);
    // The sum of an episodes.csv column.
    let total = |d: &Path, name: &str| -> f64 {
        let csv = std::fs::read_to_string(d.join("episodes.csv")).unwrap();
        let col = csv.lines().next().unwrap().split(',').position(|h| h == name).unwrap();
        csv.lines().skip(1).map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap()).sum()
    };
    assert!(total(&spiral, "runs_R-CONNECT-GOTO") > 0.0, "SPIRAL-SEARCH's runs are not counted as R-CONNECT-GOTO");
    assert_eq!(total(&spiral, "runs_R-GOTO"), 0.0, "R-GOTO ran");
    let csv = |d: &Path| std::fs::read(d.join("episodes.csv")).unwrap();
    assert_ne!(csv(&rust), csv(&spiral), "the policy changed nothing");
    // As docs/TUTORIAL.md §6 says: the search listens more than R-GOTO does.
    let (more, fewer) = (total(&spiral, "wifi_attempts"), total(&rust, "wifi_attempts"));
    assert!(more > fewer, "{more} wifi attempts against the built-in {fewer}");
    let doc = std::fs::read_to_string(repo().join("docs/TUTORIAL.md")).unwrap();
    let program = std::fs::read_to_string(repo().join("examples/python/spiral_auv.py")).unwrap();
    let class =
        &program[program.find("class SpiralSearch").unwrap()..program.find("\n\n\ndef make_auv_class").unwrap()];
    assert!(doc.contains(class), "docs/TUTORIAL.md shows another SpiralSearch than examples/python/spiral_auv.py's");

    // What the Python AUV cannot do is refused naming the key: `learned`
    // costs learn the five built-in policies, not SPIRAL-SEARCH.
    let text = std::fs::read_to_string(&default)
        .unwrap()
        .replace("file = \"table1.plan\"", "auvs = 2")
        .replace("cost = \"fixed\"", "cost = \"learned\"");
    let file = tmp.path().join("learned-spiral.toml");
    std::fs::write(&file, text).unwrap();
    let o = run_on(file.to_str().unwrap(), &tmp.path().join("learned-spiral"), &flags);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    // Both AUV processes refuse it; whichever exits first is the one named.
    let said = "[replan] cost = \"learned\" learns the five built-in policies only; SpiralAuv adds SPIRAL-SEARCH";
    assert!(["auv:1: ", "auv:2: "].iter().any(|who| err.contains(&format!("{who}{said}"))), "{err}");
}
