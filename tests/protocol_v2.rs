//! Protocol v2's chains (docs/PROTOCOL.md §3): a grant that covers a lone
//! federate's own timer chain, and hand-overs to the receivers of what it
//! sends, give the same bytes as grants of one instant (hidden
//! `--no-chains`) on both transports, with and without faults, in fewer
//! clock rounds; a federate of protocol 1 is named with both versions; a
//! forged hand-over is named.

mod common;
use auvsim_ipc::cleanup::files_with_prefix;
use common::*;
use std::path::{Path, PathBuf};

/// The result files a run's bytes are judged by.
const RESULTS: [&str; 3] = ["episodes.csv", "trace.jsonl", "tracks.csv"];

fn assert_same_results(a: &Path, b: &Path, what: &str) {
    for file in RESULTS {
        let (x, y) = (std::fs::read(a.join(file)), std::fs::read(b.join(file)));
        match (x, y) {
            (Ok(x), Ok(y)) => assert!(x == y, "{what}: {file} differs between {} and {}", a.display(), b.display()),
            (Err(_), Err(_)) => {}
            (x, y) => panic!("{what}: {file} exists in one run only ({} {})", x.is_ok(), y.is_ok()),
        }
    }
    for key in ["trace_hash", "tracks_hash", "episodes_csv_hash", "lost_vehicles"] {
        assert_eq!(summary(a)[key], summary(b)[key], "{what}: {key}");
    }
}

/// Runs a scenario file with chains and with `--no-chains` on both
/// transports; all four give the same bytes. Returns the co-sim's clock
/// rounds (chains, no chains).
fn chains_change_nothing(dir: &Path, name: &str, text: &str, extra: &[&str]) -> (u64, u64) {
    let mut outs: Vec<PathBuf> = Vec::new();
    for (transport, chains) in [("iceoryx2", true), ("iceoryx2", false), ("inproc", true), ("inproc", false)] {
        let mut args = vec!["--transport", transport];
        if !chains {
            args.push("--no-chains");
        }
        args.extend_from_slice(extra);
        let tag = format!("{name}-{transport}-{}", if chains { "chains" } else { "single" });
        outs.push(run_scenario(dir, &tag, text, &args));
    }
    for other in &outs[1..] {
        assert_same_results(&outs[0], other, name);
    }
    let rounds = |out: &Path| summary(out)["clock_rounds"].as_u64().unwrap();
    (rounds(&outs[0]), rounds(&outs[1]))
}

#[test]
fn chains_give_the_bytes_of_single_instant_grants_in_fewer_rounds() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("configs/default.toml"))
        .unwrap()
        .replace("file = \"table1.plan\"", &format!("file = \"{}\"", repo().join("configs/table1.plan").display()));
    // Lock-step, where a round is an instant: what chains save shows.
    let (chains, single) =
        chains_change_nothing(tmp.path(), "default", &text, &["--episodes", "20", "--in-flight", "1"]);
    assert!(chains * 2 <= single, "chains should at least halve the clock rounds: {chains} vs {single}");
    // And with the default pipeline of episodes in flight.
    chains_change_nothing(tmp.path(), "default-pipelined", &text, &["--episodes", "20"]);
}

#[test]
fn chains_change_nothing_in_a_team_of_four_with_every_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let text = "seed = 9\nepisodes = 12\n[plan]\nauvs = 4\n[current]\nmean_x = 0.01\nsd_x = 0.08\nsd_y = 0.08\n\
                [replan]\npolicies = [\"R-GOTO\", \"R-STAR-GOTO\", \"R-CONNECT-GOTO\", \"R-GOTO-SATELLITE\", \
                \"R-SATELLITE\"]\n";
    chains_change_nothing(tmp.path(), "team4", text, &["--in-flight", "1"]);
    chains_change_nothing(tmp.path(), "team4-pipelined", text, &[]);
}

/// The fault plans of configs/faults (a kill, a restart, an outage), and a
/// drop and a blackout: the loss times and fault instants end chains
/// where a grant would have stopped.
#[test]
fn chains_change_nothing_under_faults() {
    let tmp = tempfile::tempdir().unwrap();
    for name in ["kill-auv2", "restart-auv1", "satellite-outage"] {
        let path = repo().join(format!("configs/faults/{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap().replace(
            "file = \"../table1.plan\"",
            &format!("file = \"{}\"", repo().join("configs/table1.plan").display()),
        );
        chains_change_nothing(tmp.path(), name, &text, &[]);
    }
    let text = "seed = 4\nepisodes = 6\n[current]\nsd_x = 0.06\nsd_y = 0.06\n\
                [[faults]]\ntarget = \"wifi\"\nkind = \"drop\"\nprobability = 0.3\n\
                [[faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = \"9000s\"\nuntil = \"15000s\"\n";
    chains_change_nothing(tmp.path(), "drop-blackout", text, &["--in-flight", "1"]);
}

/// Runs `config` with `ocean` as the outside ocean under its own prefix;
/// the run must fail (exit 1) with `needle` in its message and leave no
/// process and no shared-memory file behind.
fn fails_naming(config: &str, ocean: &str, tag: &str, needle: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let prefix = format!("auvsimtest_{}_{}_", tag.replace('-', "_"), std::process::id());
    let (config, out) = (repo().join(config), tmp.path().join("out"));
    let started = std::time::Instant::now();
    let o = auvsim(&[
        "run",
        config.to_str().unwrap(),
        "--episodes",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--federate",
        ocean,
        "--prefix",
        &prefix,
        "--round-timeout-ms",
        "1000",
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{tag}: {err}");
    assert!(err.contains(needle), "{tag}: expected `{needle}`: {err}");
    assert!(started.elapsed() < DETECTION, "{tag}: took {:?}", started.elapsed());
    assert_eq!(files_with_prefix(&prefix), Vec::<PathBuf>::new(), "{tag}: shared-memory files left");
    assert_eq!(processes_mentioning(&prefix), Vec::<u32>::new(), "{tag}: processes left");
}

/// A federate of protocol 1 (its hello on protocol 1's done service, its
/// reports in protocol 1's layout) is named with both versions, fast, and
/// nothing of the run is left.
#[test]
fn a_federate_of_protocol_1_is_named_with_both_versions() {
    let Some(py) = python() else { return };
    let ocean = format!("ocean={} python/tests/misbehaving_ocean.py --mode v1", py.display());
    fails_naming(
        "configs/default.toml",
        &ocean,
        "v1",
        "ocean speaks auvsim protocol 1 but this clock speaks protocol 2",
    );
}

/// A hand-over the ocean forges (no message for it, or not an ADVANCE)
/// ends the run naming the ocean as the violator.
#[test]
fn a_forged_hand_over_is_named() {
    let Some(py) = python() else { return };
    for (mode, needle) in [
        ("handover-silent", "protocol violation by ocean: it handed over slot"),
        ("handover-begin", "protocol violation by ocean: a hand-over may only hold ADVANCE entries"),
    ] {
        let ocean = format!("ocean={} tests/hostile/impostor_ocean.py --mode {mode}", py.display());
        fails_naming("configs/scripted-current.toml", &ocean, mode, needle);
    }
}

/// With two groups of episodes in flight (the pipelined clock), a federate
/// sends several done samples in one round (its grant's and its hand-overs'
/// answers); the clock must take a federate's samples in the order sent.
/// It once kept the ones that came while it waited for the other group in
/// a `swap_remove`d list: an AUV's later report lost to its earlier one, its
/// timer was forgotten, and the episode ran to the time limit (1 in 2 runs
/// of this scenario).
#[test]
fn the_pipelined_clock_takes_a_federates_answers_in_order() {
    let tmp = tempfile::tempdir().unwrap();
    let text = format!(
        "seed = 1\nepisodes = 40\n[constants]\nwifi_range_km = 0.3\n[plan]\nfile = \"{}\"\n\
         [current]\nmodel = \"gaussian\"\nmean_x = 1.0\nsd_x = 0.05\n\
         [replan]\npolicies = [\"R-STAR-GOTO\", \"R-SATELLITE\"]\n",
        repo().join("configs/table1.plan").display()
    );
    let inproc = run_scenario(tmp.path(), "inproc", &text, &["--transport", "inproc"]);
    for k in 0..3 {
        let ipc = run_scenario(tmp.path(), &format!("pipelined-{k}"), &text, &["--in-flight", "2"]);
        assert_same_results(&ipc, &inproc, &format!("pipelined run {k}"));
    }
}
