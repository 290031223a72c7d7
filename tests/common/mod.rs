//! Shared helpers of the integration tests.
#![allow(dead_code)]

use auvsim::scenario::Scenario;
use std::path::Path;
use std::sync::Arc;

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
    let out = auvsim::inproc::run(&s, 0..1, |_| {}).expect("episode finishes");
    out.episodes[0].team_completion_s()
}
