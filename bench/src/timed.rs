//! One timed co-sim, shared by the round bench and the scaling study.

use auvsim_ipc::parts::{read_clock_report, ClockReport};
use auvsim_ipc::wait::WaitMode;
use auvsim_launch::failed;
use auvsim_launch::supervisor::{fresh_prefix, own_bin_dir, CoSim, CoSimOptions};
use auvsim_launch::Failure;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Runs a campaign through the co-sim in `run_dir`: its wall time, process
/// start-up included, and what the clock reported.
pub fn timed_cosim(
    run_dir: &std::path::Path,
    campaign: &auvsim_core::campaign::Campaign,
    wait: WaitMode,
    in_flight: usize,
    external: &std::collections::BTreeMap<String, String>,
    interrupted: &Arc<AtomicBool>,
) -> Result<(f64, ClockReport), Failure> {
    std::fs::create_dir_all(run_dir).map_err(|e| failed(e.to_string()))?;
    auvsim_launch::files::write_atomic(&run_dir.join(auvsim_core::campaign::FILE), &campaign.to_json())
        .map_err(|e| failed(e.to_string()))?;
    let opts = CoSimOptions {
        prefix: fresh_prefix(),
        wait,
        round_timeout_ms: 10_000,
        in_flight,
        bin_dir: own_bin_dir(),
        rt_factor: None,
        external: external.clone(),
        no_pipeline: false,
        no_chains: false,
        record: Vec::new(),
    };
    let t0 = std::time::Instant::now();
    CoSim::run(run_dir, campaign.max_auvs(), &opts, interrupted, |_| {}).map_err(|f| failed(f.message))?;
    let wall = t0.elapsed().as_secs_f64();
    let report = read_clock_report(run_dir).ok_or_else(|| failed("the clock wrote no report"))?;
    Ok((wall, report))
}
