//! `bench --federation`: what an ocean written in Python costs against the
//! built-in Rust ocean, on the same scenario, alternating in one run.

use auvsim_core::campaign::Campaign;
use auvsim_core::scenario::Scenario;
use auvsim_ipc::wait::WaitMode;
use auvsim_launch::failed;
use auvsim_launch::Failure;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

const REPEATS: usize = 3;

pub fn run(episodes: u32, dir: &Path, interrupted: &Arc<AtomicBool>) -> Result<(), Failure> {
    let root = std::env::current_dir().map_err(|e| failed(e.to_string()))?;
    let python = root.join(".venv/bin/python");
    if !python.exists() {
        return Err(auvsim_launch::bad_input(format!(
            "--federation: no Python venv at {} (run python/setup-venv.sh)",
            python.display()
        )));
    }
    let base = Scenario::load(&root.join("configs/scripted-current.toml")).map_err(|e| failed(e.0))?;
    // One episode in flight: every round is one instant of one episode (the
    // round cost); 4096 in flight: throughput, on 10× the episodes.
    let campaign = |n: u32| -> Result<Campaign, Failure> {
        let mut s = base.clone();
        s.trace = false;
        s.set_episodes(n).map_err(|e| failed(format!("--episodes: {}", e.0)))?;
        Ok(Campaign::single(Arc::new(s)))
    };
    let ocean = format!("{} {}", python.display(), root.join("examples/python/ocean.py").display());
    let variants: [(&str, BTreeMap<String, String>); 2] =
        [("rust ocean", BTreeMap::new()), ("python ocean", BTreeMap::from([("ocean".to_string(), ocean)]))];
    let mut rows = Vec::new();
    for rep in 0..REPEATS {
        for (k, episodes) in [(1usize, episodes), (4096, episodes.saturating_mul(10))] {
            for (name, external) in &variants {
                let run_dir = dir.join(format!("{}-k{k}-{rep}", name.replace(' ', "-")));
                let (wall, report) = crate::timed::timed_cosim(
                    &run_dir,
                    &campaign(episodes)?,
                    WaitMode::Block,
                    k,
                    external,
                    interrupted,
                )?;
                let [p50, _, p99, _] = report.round_latency_us.unwrap_or([f64::NAN; 4]);
                let rounds = report.traffic.clock_rounds;
                // The ocean's own account: wall time handling its grants, CPU time.
                let ocean: serde_json::Value = std::fs::read(run_dir.join("parts/ocean.traffic.json"))
                    .ok()
                    .and_then(|b| serde_json::from_slice(&b).ok())
                    .unwrap_or_default();
                let (busy, cpu) = (ocean["timing"]["busy_s"].as_f64(), ocean["timing"]["cpu_s"].as_f64());
                let row = serde_json::json!({
                    "ocean": name, "in_flight": k, "repeat": rep, "episodes": episodes, "wall_s": wall,
                    "episodes_per_s": episodes as f64 / wall, "clock_rounds": rounds,
                    "round_p50_us": p50, "round_p99_us": p99, "ocean_busy_s": busy, "ocean_cpu_s": cpu,
                "ocean_inbox_messages": ocean["inbox_messages"],
                });
                eprintln!(
                "{name:>12} K={k:<4} #{rep}: {wall:.2} s, {:.0} episodes/s, {rounds} rounds, round p50 {p50:.0} µs p99 {p99:.0} µs, ocean busy {:.3} s cpu {:.3} s",
                episodes as f64 / wall,
                busy.unwrap_or(f64::NAN),
                cpu.unwrap_or(f64::NAN)
            );
                rows.push(row);
            }
        }
    }
    let path = dir.join("federation.json");
    std::fs::write(&path, auvsim_launch::stamp::json_rows(&rows))
        .map_err(|e| failed(format!("cannot write {}: {e}", path.display())))?;
    println!("{}", path.display());
    Ok(())
}
