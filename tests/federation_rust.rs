//! An ocean written outside the workspace in Rust (examples/rust-federate,
//! `tidal-ocean`), with only `auvsim-core` and `auvsim-ipc`, joins a co-sim
//! run as the `ocean`: with no tide it gives the built-in ocean's bytes; with
//! a tide, the displacements it applies are the integral of its current over
//! each dive, as computed here by hand.

mod common;

use common::{auvsim, bin_dir, stderr, summary, V};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Once;

/// The example's binary, built once per test run into the workspace's target
/// folder (so it reuses the compiled dependencies) with the tests' profile.
fn tidal_ocean() -> PathBuf {
    static BUILD: Once = Once::new();
    let dir = bin_dir();
    let target = dir.parent().expect("target/<profile>").to_path_buf();
    let release = dir.file_name().is_some_and(|n| n == "release");
    BUILD.call_once(|| {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "--quiet", "--manifest-path"]).arg(root.join("examples/rust-federate/Cargo.toml"));
        if release {
            cmd.arg("--release");
        }
        let status = cmd.env("CARGO_TARGET_DIR", &target).current_dir(root).status().expect("cargo build");
        assert!(status.success(), "building examples/rust-federate failed");
    });
    dir.join("tidal-ocean")
}

fn config(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(name).to_str().unwrap().to_owned()
}

/// Runs `configs/<scenario>` into `out`, the ocean played by `ocean` (a
/// command line) if given.
fn run(scenario: &str, out: &Path, ocean: Option<String>) {
    let mut args =
        vec!["run".to_owned(), config(scenario), "--out".into(), out.to_str().unwrap().into(), "--quiet".into()];
    if let Some(command) = ocean {
        args.push("--federate".into());
        args.push(format!("ocean={command}"));
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = auvsim(&args);
    assert!(o.status.success(), "auvsim {args:?} failed: {}", stderr(&o));
    assert_eq!(summary(out)["complete"], true);
}

fn tidal(flags: &str) -> Option<String> {
    Some(format!("{} {flags}", tidal_ocean().display()))
}

/// The numbers in a trace detail, in order (`a..b` is two numbers).
fn numbers(detail: &str) -> Vec<f64> {
    detail
        .replace("..", " ")
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter(|t| !t.is_empty() && *t != "-" && *t != ".")
        .map(|t| t.parse().unwrap_or_else(|_| panic!("`{t}` in `{detail}`")))
        .collect()
}

/// (federate, event, t_us, numbers of the detail) of every event of episode 0.
fn events(out: &Path) -> Vec<(String, String, i64, Vec<f64>)> {
    let text = std::fs::read_to_string(out.join("trace.jsonl")).unwrap();
    text.lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|e| e["episode"] == 0)
        .map(|e| {
            let s = |k: &str| e[k].as_str().unwrap().to_owned();
            (s("federate"), s("event"), e["t_us"].as_i64().unwrap(), numbers(&s("detail")))
        })
        .collect()
}

/// The `event` of the ocean about AUV `auv`'s `count`-th surfacing in episode 0.
fn ocean_event(events: &[(String, String, i64, Vec<f64>)], event: &str, auv: f64, count: f64) -> (i64, Vec<f64>) {
    events
        .iter()
        .find(|(fed, ev, _, n)| fed == "ocean" && ev == event && n[0] == auv && n[1] == count)
        .map(|(_, _, t, n)| (*t, n.clone()))
        .unwrap_or_else(|| panic!("no `{event}` event for auv:{auv} surfacing #{count}"))
}

/// AUV 1's first dive in Table I: CONNECT 2 at the start (1, 3) takes c_w =
/// 3 s, then YOYO 8 4, √50 km at v.
const DIVE_START_US: i64 = 3_000_000;
fn first_dive_us() -> i64 {
    ((50f64.sqrt() / V) * 1e6).round() as i64
}

#[test]
fn without_a_tide_the_outside_ocean_gives_the_built_in_bytes() {
    let dir = tempfile::tempdir().unwrap();
    // A scripted current and the default scenario's Gaussian one (the model
    // crate draws it, as for the built-in ocean).
    for scenario in ["scripted-current.toml", "default.toml"] {
        let builtin = dir.path().join(format!("{scenario}-builtin"));
        let outside = dir.path().join(format!("{scenario}-rust"));
        run(scenario, &builtin, None);
        run(scenario, &outside, tidal("--tidal-amplitude 0"));
        let csv = |d: &Path| std::fs::read(d.join("episodes.csv")).unwrap();
        assert_eq!(csv(&builtin), csv(&outside), "{scenario}: episodes.csv");
        for key in ["trace_hash", "episodes_csv_hash", "instants_granted"] {
            assert_eq!(summary(&builtin)[key], summary(&outside)[key], "{scenario}: {key}");
        }
        let events = events(&outside);
        assert!(events.iter().all(|(_, ev, _, _)| ev != "tide"), "{scenario}: no tide, no tide event");
    }
}

#[test]
fn a_tide_displaces_each_surfacing_by_its_integral_over_the_dive() {
    let dir = tempfile::tempdir().unwrap();
    let (u_m_s, period_s, axis_deg): (f64, f64, f64) = (0.2, 44_714.0, 30.0);
    let out = dir.path().join("tide");
    run(
        "scripted-current.toml",
        &out,
        tidal(&format!("--tidal-amplitude {u_m_s} --tidal-period {period_s} --tidal-axis {axis_deg}")),
    );
    let events = events(&out);
    let tides: Vec<_> = events.iter().filter(|(f, ev, _, _)| f == "ocean" && ev == "tide").collect();
    let currents = events.iter().filter(|(f, ev, _, _)| f == "ocean" && ev == "current").count();
    assert!(tides.len() >= 4 && tides.len() == currents, "{} tides, {currents} surfacings", tides.len());
    for (_, _, _, n) in &tides {
        assert!(n[8].hypot(n[9]) > 1e-3, "every dive is displaced by the tide: {n:?}");
    }

    // AUV 1's first surfacing, by hand: ∫ U cos(2πt/T) dt over the dive
    // [t0, t1] = U T / 2π (sin 2πt1/T − sin 2πt0/T), along the axis.
    let (t_us, n) = ocean_event(&events, "tide", 1.0, 1.0);
    let (t0, t1) = (DIVE_START_US, DIVE_START_US + first_dive_us());
    assert_eq!((n[2] as i64, n[3] as i64, t_us), (t0, t1, t1), "the dive: {n:?}");
    assert_eq!(&n[4..8], &[1.0, 3.0, 8.0, 4.0], "from the start to YOYO 8 4");
    let (t0, t1) = (t0 as f64 / 1e6, t1 as f64 / 1e6);
    let w = 2.0 * std::f64::consts::PI / period_s;
    let along = u_m_s / 1000.0 / w * ((w * t1).sin() - (w * t0).sin());
    let theta = axis_deg.to_radians();
    let tide = [along * theta.cos(), along * theta.sin()];
    assert!(along > 0.9, "{along} km: the flood pushes along the axis");
    assert!((n[8] - tide[0]).abs() < 1e-8 && (n[9] - tide[1]).abs() < 1e-8, "traced {n:?}, by hand {tide:?}");

    // Added to the scenario's scripted current (0.128, −0.031) km, and the
    // AUV surfaces there.
    let (_, c) = ocean_event(&events, "current", 1.0, 1.0);
    let total = [0.128 + tide[0], -0.031 + tide[1]];
    assert!((c[2] - total[0]).abs() < 1e-6 && (c[3] - total[1]).abs() < 1e-6, "current {c:?}, by hand {total:?}");
    let surfaced = events
        .iter()
        .find(|(f, ev, t, _)| f == "auv:1" && ev == "surfaced" && *t == t_us)
        .map(|(_, _, _, n)| n.clone())
        .expect("auv:1 surfaces");
    assert!((surfaced[0] - (8.0 + total[0])).abs() < 2e-6 && (surfaced[1] - (4.0 + total[1])).abs() < 2e-6);

    // The run differs from the built-in ocean's.
    let builtin = dir.path().join("builtin");
    run("scripted-current.toml", &builtin, None);
    assert_ne!(summary(&builtin)["trace_hash"], summary(&out)["trace_hash"]);
}

#[test]
fn a_cross_channel_gradient_matches_a_quadrature_along_the_dive() {
    let dir = tempfile::tempdir().unwrap();
    let (u_m_s, period_s, axis_deg, g): (f64, f64, f64, f64) = (0.15, 30_000.0, 30.0, 0.1);
    let out = dir.path().join("gradient");
    run(
        "scripted-current.toml",
        &out,
        tidal(&format!(
            "--tidal-amplitude {u_m_s} --tidal-period {period_s} --tidal-axis {axis_deg} --tidal-gradient {g}"
        )),
    );
    let events = events(&out);
    let (_, n) = ocean_event(&events, "tide", 1.0, 1.0);
    // u(p, t) = U (1 + G c(p)) cos(2πt/T), c the cross-axis coordinate, on the
    // straight path (1, 3) → (8, 4) flown at constant speed: Simpson's rule.
    let (t0, d) = (DIVE_START_US as f64 / 1e6, first_dive_us() as f64 / 1e6);
    let theta = axis_deg.to_radians();
    let across = |x: f64, y: f64| -x * theta.sin() + y * theta.cos();
    let w = 2.0 * std::f64::consts::PI / period_s;
    let u = |tau: f64| {
        let f = tau / d;
        let (x, y) = (1.0 + 7.0 * f, 3.0 + 1.0 * f);
        u_m_s / 1000.0 * (1.0 + g * across(x, y)) * (w * (t0 + tau)).cos()
    };
    let steps = 20_000;
    let h = d / steps as f64;
    let sum: f64 = (0..=steps)
        .map(|k| {
            let weight = if k == 0 || k == steps {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            weight * u(k as f64 * h)
        })
        .sum();
    let along = sum * h / 3.0;
    let tide = [along * theta.cos(), along * theta.sin()];
    assert!((n[8] - tide[0]).abs() < 1e-8 && (n[9] - tide[1]).abs() < 1e-8, "traced {n:?}, quadrature {tide:?}");
    let uniform = u_m_s / 1000.0 / w * ((w * (t0 + d)).sin() - (w * t0).sin());
    assert!((along - uniform).abs() > 1e-3, "the gradient changes the displacement: {along} vs {uniform} km");
}

#[test]
fn the_outside_ocean_refuses_its_own_bad_flags() {
    let bin = tidal_ocean();
    let cosim = ["--run-dir", "/nonexistent", "--prefix", "p", "--role", "ocean"];
    for (flag, value) in [
        ("--tidal-amplitude", "-1"),
        ("--tidal-amplitude", "nan"),
        ("--tidal-period", "0"),
        ("--tidal-axis", "inf"),
        ("--tidal-gradient", "steep"),
    ] {
        let o = Command::new(&bin).args([flag, value]).args(cosim).output().unwrap();
        common::assert_refused(&o, &[flag, value]);
    }
    let o =
        Command::new(&bin).args(["--run-dir", "/nonexistent", "--prefix", "p", "--role", "auv:1"]).output().unwrap();
    common::assert_refused(&o, &["--role", "auv:1"]);

    // Through the launcher: the ocean is named, its refusal passed on.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bad");
    let ocean = format!("ocean={} --tidal-period 0", bin.display());
    let o = auvsim(&["run", &config("scripted-current.toml"), "--out", out.to_str().unwrap(), "--federate", &ocean]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("--tidal-period") && err.contains("process ocean"), "{err}");
}
