//! Scenario values that could never run as written are refused through the
//! launcher: exit status 2, one `error:` line naming the key, flag or plan
//! line, and no out folder.

mod common;
use common::*;
use std::path::Path;

/// `auvsim args` must be refused: status 2, `needle` in its one error line.
/// Both `run` (nothing written) and `check` refuse the scenario `text`.
fn refused_scenario(dir: &Path, name: &str, text: &str, needle: &str) {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let out = dir.join(format!("{name}-out"));
    let (p, o) = (path.to_str().unwrap(), out.to_str().unwrap());
    refused(&["run", p, "--out", o, "--transport", "inproc", "--quiet"], needle);
    assert!(!out.exists(), "{name}: nothing may be written for a refused scenario");
    refused(&["check", p], needle);
}

const CYCLE: &str = "[team]\nstart = [[1.0, 3.0], [1.0, 3.0], [1.0, 3.0]]\n[plan]\ninline = \"\"\"\n\
                     AUV 1\nINITIAL\nCONNECT 2\nCONNECT 3\nEND\n\
                     AUV 2\nINITIAL\nCONNECT 3\nCONNECT 1\nEND\n\
                     AUV 3\nINITIAL\nCONNECT 1\nCONNECT 2\nEND\n\"\"\"\n";

#[test]
fn values_that_could_never_run_are_refused_naming_their_key() {
    let tmp = tempfile::tempdir().unwrap();
    let fault = |body: &str| format!("[[faults]]\n{body}\n");
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "start3",
            "[team]\nstart = [[1.0, 3.0, 5.0], [1.0, 3.0]]\n".into(),
            "team.start[0]: a position is two numbers",
        ),
        (
            "kill_probability",
            fault("target = \"auv:2\"\nkind = \"kill\"\nat = 100\nprobability = 0.5"),
            "faults[0].probability: not used by kind `kill`",
        ),
        (
            "kill_until",
            fault("target = \"auv:2\"\nkind = \"kill\"\nat = 100\nuntil = 200"),
            "faults[0].until: not used by kind `kill`",
        ),
        (
            "drop_at",
            fault("target = \"wifi\"\nkind = \"drop\"\nat = 100\nprobability = 0.5"),
            "faults[0].at: not used by kind `drop`",
        ),
        (
            "episode_beyond",
            format!("episodes = 2\n{}", fault("target = \"auv:1\"\nkind = \"restart\"\nat = 100\nepisode = 2")),
            "faults[0].episode: episode 2 is beyond a run of 2 episode(s)",
        ),
        (
            "after_limit",
            format!("[run]\nmax_sim_time_s = 50000\n{}", fault("target = \"auv:2\"\nkind = \"kill\"\nat = \"60000s\"")),
            "faults[0].at: 60000 s is after run.max_sim_time_s = 50000 s",
        ),
        ("sat_cost", "[constants]\nsatellite_cost_s = 1e300\n".into(), "constants.satellite_cost_s: 1e300 s is beyond"),
        ("max_sim", "[run]\nmax_sim_time_s = 1e10\n".into(), "run.max_sim_time_s: 10000000000 s is beyond"),
        (
            "pause",
            fault("target = \"wifi\"\nkind = \"pause\"\nat = 100\nduration_s = 1e300"),
            "faults[0].duration_s: 1e300 s is more than the 86400 s allowed",
        ),
        (
            "slow",
            fault("target = \"clock\"\nkind = \"slow\"\nat = 100\ndelay_ms = 1e9"),
            "faults[0].delay_ms: 1000000000 ms is more than the 60000 ms allowed",
        ),
        (
            "speed",
            "[constants]\nspeed_km_s = 1e-12\n".into(),
            "constants.speed_km_s: at 1e-12 km/s the plan's longest leg",
        ),
        ("spread", "[current]\nsd_x = 1e300\n".into(), "current.sd_x: 1e300 km is beyond the ±10000 km"),
        (
            "far",
            "[team]\nstart = [[1.0, 3.0], [1.0, 1e7]]\n".into(),
            "team.start[1]: [1, 10000000] is beyond ±1000000 km",
        ),
        (
            "self",
            "[plan]\ninline = \"AUV 1\\nINITIAL\\nCONNECT 1\\nEND\\nAUV 2\\nINITIAL\\nEND\"\n".into(),
            "plan: plan line 3, column 1: AUV 1 cannot CONNECT to itself",
        ),
        (
            "cycle",
            CYCLE.into(),
            "plan: the rendezvous can never complete: AUV 1 waits (line 3) for AUV 2, \
             which waits (line 8) for AUV 3, which waits (line 13) for AUV 1",
        ),
    ];
    for (name, text, needle) in &cases {
        refused_scenario(tmp.path(), name, text, needle);
    }
}

#[test]
fn an_episodes_override_cannot_drop_a_faults_episode() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("kill.toml");
    std::fs::write(&path, "episodes = 3\n[[faults]]\ntarget = \"auv:2\"\nkind = \"kill\"\nat = 100\nepisode = 2\n")
        .unwrap();
    let out = tmp.path().join("out");
    let (p, o) = (path.to_str().unwrap(), out.to_str().unwrap());
    refused(&["run", p, "--episodes", "2", "--out", o, "--transport", "inproc"], "--episodes 2: faults[0].episode");
    assert!(!out.exists());
}

#[test]
fn a_runs_override_cannot_drop_a_faults_episode() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::copy(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/table1.plan"), tmp.path().join("table1.plan")).unwrap();
    let path = tmp.path().join("exp.toml");
    std::fs::write(
        &path,
        "id = \"T\"\nfigure = \"-\"\ntitle = \"t\"\nruns = 3\nseed = 1\npolicies = [\"R-SATELLITE\"]\n\
         [base.plan]\nfile = \"table1.plan\"\n\
         [[base.faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = 10\nuntil = 20\nepisode = 2\n\
         [[vary]]\nparam = \"S\"\nlabel = \"S (s)\"\nkeys = [\"constants.satellite_cost_s\"]\nfrom = 600.0\nto = 600.0\nstep = 1.0\n",
    )
    .unwrap();
    // The file itself is fine: its cells have episodes 0..3.
    let exp = auvsim_core::experiment::Experiment::load(&path).unwrap();
    assert_eq!(exp.campaign(None, None).unwrap().cell(0).runs(), 3);
    let out = tmp.path().join("out");
    let (p, o) = (path.to_str().unwrap(), out.to_str().unwrap());
    refused(&["experiment", p, "--runs", "2", "--out", o, "--transport", "inproc", "--quiet"], "--runs 2: ");
    refused(&["experiment", p, "--runs", "2", "--out", o, "--transport", "inproc", "--quiet"], "faults[0].episode");
    assert!(!out.exists());
}
