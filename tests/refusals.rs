//! Every refused input exits with status 2 and names its problem.

mod common;
use common::*;

#[test]
fn bad_scenarios_are_refused_with_status_2() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        ("unknown_key", "colour = \"blue\"\n", "colour"),
        ("negative_speed", "[constants]\nspeed_km_s = -0.001\n", "constants.speed_km_s"),
        ("nan", "[constants]\nmax_wifi_wait_s = nan\n", "constants.max_wifi_wait_s"),
        ("unknown_policy", "[replan]\npolicies = [\"R-TELEPORT\", \"R-SATELLITE\"]\n", "R-TELEPORT"),
        ("sd_and_variance", "[current]\nsd_y = 0.1\nvariance_y = 0.01\n", "never both"),
        (
            "unmatched_connect",
            "[plan]\ninline = \"\"\"\nAUV 1\nINITIAL\nCONNECT 2\nEND\nAUV 2\nINITIAL\nEND\n\"\"\"\n",
            "plan line 3",
        ),
        ("syntax", "[plan]\ninline = \"AUV 1\\nINITIAL\\nYOYO 1 two\\nEND\"\n", "line 3, column 8"),
        ("bad_toml", "[constants\n", "line 1"),
    ];
    for (name, text, needle) in cases {
        let path = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = tmp.path().join(format!("{name}-out"));
        refused(&["run", path.to_str().unwrap(), "--out", out.to_str().unwrap()], needle);
        assert!(!out.exists(), "{name}: nothing may be written for a refused scenario");
        refused(&["check", path.to_str().unwrap()], needle);
    }
}

#[test]
fn missing_files_busy_folders_and_bad_flags_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    refused(&["run", "/nonexistent/scenario.toml"], "cannot read scenario");
    let path = tmp.path().join("plan_missing.toml");
    std::fs::write(&path, "[plan]\nfile = \"nowhere.plan\"\n").unwrap();
    refused(&["run", path.to_str().unwrap()], "plan.file");

    let ok = tmp.path().join("ok.toml");
    std::fs::write(&ok, "episodes = 1\n").unwrap();
    let out = tmp.path().join("out");
    let first = auvsim(&["run", ok.to_str().unwrap(), "--out", out.to_str().unwrap(), "--transport", "inproc"]);
    assert!(first.status.success());
    let before = std::fs::read(out.join("summary.json")).unwrap();
    refused(&["run", ok.to_str().unwrap(), "--out", out.to_str().unwrap()], "already holds a run");
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), before, "the earlier run is untouched");

    refused(&["run", ok.to_str().unwrap(), "--episodes", "0"], "--episodes");
}
