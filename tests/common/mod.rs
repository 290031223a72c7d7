//! Shared helpers of the integration tests.
#![allow(dead_code)]

pub mod browser;
mod long_run;
#[allow(unused_imports)] // not every test binary uses it
pub use long_run::LongRun;

use auvsim_core::scenario::Scenario;
use std::path::Path;
use std::sync::Arc;

/// The repository's root.
pub fn repo() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The venv's python, or `None` (with the reason printed) when there is
/// none; with `AUVSIM_REQUIRE_PYTHON` set a missing venv is a failure.
pub fn python() -> Option<std::path::PathBuf> {
    let py = repo().join(".venv/bin/python");
    let ok = py.exists()
        && std::process::Command::new(&py)
            .args(["-c", "import iceoryx2, auvsim_fed"])
            .output()
            .is_ok_and(|o| o.status.success());
    if ok {
        return Some(py);
    }
    assert!(
        std::env::var_os("AUVSIM_REQUIRE_PYTHON").is_none(),
        "AUVSIM_REQUIRE_PYTHON is set but {} cannot import the SDK (run python/setup-venv.sh)",
        py.display()
    );
    eprintln!("skipped: no Python venv with the SDK at {} (run python/setup-venv.sh)", py.display());
    None
}

/// How soon a dead, hung or stopped process must be named, teardown
/// included: far below any watchdog that would hang, far above what a
/// machine loaded by other work needs (a loaded 2-core VM took 7.4 s once).
pub const DETECTION: std::time::Duration = std::time::Duration::from_secs(20);

/// Speed v of the paper, km/s.
pub const V: f64 = 0.00128;
/// Team completion of Table I without current (MODEL.md §8).
pub const BASELINE_S: f64 = 33_166.6;

/// A scenario from TOML text (Table I unless the text says otherwise).
pub fn scenario(text: &str) -> Arc<Scenario> {
    Arc::new(Scenario::from_toml(text, Path::new(".")).expect("valid test scenario"))
}

/// Table I with scripted first-surfacing displacements along x and one policy set.
pub fn displaced(dx1: f64, dx2: f64, policies: &[&str]) -> String {
    let mut s = String::from("[current]\nmodel = \"scripted\"\n");
    for (auv, dx) in [(1, dx1), (2, dx2)] {
        if dx != 0.0 {
            s.push_str(&format!("[[current.script]]\nauv = {auv}\nsurfacing = 1\ndx = {dx}\ndy = 0.0\n"));
        }
    }
    let list: Vec<String> = policies.iter().map(|p| format!("\"{p}\"")).collect();
    s.push_str(&format!("[replan]\npolicies = [{}]\n", list.join(", ")));
    s
}

/// The exact zero-current completion: Σ legs / v + 7 c_w.
pub fn exact_baseline_s() -> f64 {
    let leg = 50f64.sqrt();
    let legs_us: i64 = (0..6).map(|_| ((leg / V) * 1e6).round() as i64).sum();
    legs_us as f64 / 1e6 + 21.0
}

/// Team completion (s) of one in-process episode.
pub fn inproc_completion(text: &str) -> f64 {
    let s = scenario(text);
    let out = auvsim_inproc::run(&s).expect("episode finishes");
    out.episodes[0].team_completion_s()
}

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::Once;

/// The folder of the process binaries, built once per test run with the
/// profile of the test itself.
pub fn bin_dir() -> PathBuf {
    static BUILD: Once = Once::new();
    let exe = std::env::current_exe().expect("test exe");
    let dir = exe.parent().and_then(|d| d.parent()).expect("target/<profile>").to_path_buf();
    let release = dir.file_name().is_some_and(|n| n == "release");
    BUILD.call_once(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "--workspace", "--bins", "--quiet"]);
        if release {
            cmd.arg("--release");
        }
        let status = cmd.current_dir(env!("CARGO_MANIFEST_DIR")).status().expect("cargo build");
        assert!(status.success(), "building the process binaries failed");
    });
    dir
}

/// Runs the launcher with arguments.
pub fn auvsim(args: &[&str]) -> Output {
    Command::new(bin_dir().join("auvsim")).args(args).output().expect("run auvsim")
}

/// Exit status 2 and exactly one `error: ` line, which names every needle.
pub fn assert_refused(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "expected a refusal: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(lines.len(), 1, "one clear message: {err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    for n in needles {
        assert!(lines[0].contains(n), "expected `{n}` in: {err}");
    }
}

/// Runs the launcher and asserts it refuses `args`, naming `needle`.
pub fn refused(args: &[&str], needle: &str) -> Output {
    let o = auvsim(args);
    assert_refused(&o, &[needle]);
    o
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs a scenario text through the launcher; returns the out folder.
pub fn run_scenario(dir: &Path, name: &str, text: &str, extra: &[&str]) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let out = dir.join(format!("{name}-out"));
    let mut args = vec!["run", path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = auvsim(&args);
    assert!(o.status.success(), "auvsim {args:?} failed: {}", stderr(&o));
    out
}

/// The `team_completion_s` column of an episodes.csv.
pub fn completions(out: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    text.lines().skip(1).map(|l| l.split(',').nth(2).unwrap().parse().unwrap()).collect()
}

pub fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
}

/// Processes whose command line mentions `needle`.
pub fn processes_mentioning(needle: &str) -> Vec<u32> {
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            if String::from_utf8_lossy(&cmd).contains(needle) && pid != std::process::id() {
                pids.push(pid);
            }
        }
    }
    pids
}
