//! Executing a campaign on either transport: the same inputs and the same
//! result type ([`Executed`]), with a progress bar over episodes. The co-sim
//! path starts and supervises the processes ([`crate::supervisor`]) and
//! collects their part files; the in-process path runs
//! `auvsim_inproc::run_campaign`.

use crate::args::{ExecArgs, Transport};
use crate::checks::check_campaign;
use crate::files::write_atomic;
use crate::output::RunMeta;
use crate::progress::progress_bar;
use crate::supervisor::{fresh_prefix, own_bin_dir, CoSim, CoSimOptions, Progress};
use crate::{failed, files, live, mission, signals, stamp, watch, Failure, EXIT_FAILED};
use auvsim_core::campaign::Campaign;
use auvsim_core::ids::Role;
use auvsim_core::run_output::RunOutput;
use auvsim_inproc as inproc;
use auvsim_ipc::parts;
use indicatif::ProgressBar;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// A `--record` role whose process wrote no record: an outside program
/// that does not honour `AUVSIM_RECORD` (docs/PROTOCOL.md §13).
fn unwritten_record(dir: &Path, record: &[Role], external: &BTreeMap<String, String>) -> Option<Failure> {
    let role = record.iter().find(|r| !auvsim_ipc::record::path(dir, **r).exists())?;
    let who =
        external.get(&role.to_string()).map_or("its process".to_string(), |c| format!("the outside program `{c}`"));
    Some(failed(format!(
        "--record {role}: {who} wrote no {} (a federate records when AUVSIM_RECORD is set, docs/PROTOCOL.md §13)",
        auvsim_ipc::record::path(dir, *role).display()
    )))
}

/// Starts `--live`'s reader and server before the co-sim; says where to look.
fn start_live(
    campaign: &Campaign,
    dir: &Path,
    prefix: &str,
    n_auvs: usize,
    port: u16,
) -> Result<(live::LiveView, files::RemovedOnDrop), Failure> {
    let title = match campaign.cells.as_slice() {
        [one] => one.scenario.name.clone(),
        cells => format!("{} cells", cells.len()),
    };
    let note = format!(
        "Live from {}: this page is served by the launcher and ends with the run; replay.html has the whole run when it is done.",
        dir.display()
    );
    let view = live::LiveView::start(prefix, n_auvs, port, mission::live_page(campaign, &title, &note))?;
    let url_file = files::RemovedOnDrop::write(&dir.join("live-url"), &format!("{}\n", view.url()))
        .map_err(|e| failed(format!("cannot write {}: {e}", dir.display())))?;
    eprintln!("live view: {} (open it in a browser; it ends with the run)", view.url());
    Ok((view, url_file))
}

/// What executing a campaign produced.
pub struct Executed {
    /// The episodes, trace and traffic (what finished, on a failure).
    pub output: auvsim_core::run_output::RunOutput,
    /// How the run was made.
    pub meta: RunMeta,
    /// Why it stopped early, if it did.
    pub failure: Option<Failure>,
}

/// Runs a campaign on the chosen transport, with a progress bar over episodes.
/// The campaign is written to `dir/campaign.json` first (the processes read it).
pub fn execute(
    campaign: &Arc<Campaign>,
    dir: &Path,
    exec: &ExecArgs,
    quiet: bool,
    interrupted: &Arc<AtomicBool>,
) -> Result<Executed, Failure> {
    let external = check_campaign(campaign, exec)?;
    write_atomic(&dir.join(auvsim_core::campaign::FILE), &campaign.to_json())
        .map_err(|e| failed(format!("cannot write {}: {e}", dir.display())))?;
    let prefix = exec.prefix.clone().unwrap_or_else(fresh_prefix);
    let bar = progress_bar(campaign.episodes(), quiet);
    let total_cells = campaign.cells.len();
    let cells_done = std::sync::atomic::AtomicUsize::new(0);
    let cell_finished = |bar: &ProgressBar| {
        let n = cells_done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
        if total_cells > 1 {
            bar.set_message(format!("cells {n}/{total_cells}"));
        }
    };
    if total_cells > 1 {
        bar.set_message(format!("cells 0/{total_cells}"));
    }
    let started = std::time::Instant::now();
    let threads = exec.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    // In process, a cell is done when its last episode is.
    let left: Vec<std::sync::atomic::AtomicU32> =
        campaign.cells.iter().map(|c| std::sync::atomic::AtomicU32::new(c.runs())).collect();
    let on_record = |r: &auvsim_core::results::EpisodeRecord| {
        bar.inc(1);
        if left[r.cell as usize].fetch_sub(1, std::sync::atomic::Ordering::SeqCst) == 1 {
            cell_finished(&bar);
        }
    };
    let (output, processes, failure) = match exec.transport {
        Transport::Inproc => {
            let (out, failure) = in_process(campaign, threads, exec, interrupted, &on_record);
            (out, Vec::new(), failure)
        }
        Transport::Iceoryx2 => {
            let cosim = CoSimRun { campaign, dir, exec, prefix, external: &external, quiet };
            cosim.run(interrupted, &|n| bar.inc(n as u64), &|| cell_finished(&bar))?
        }
    };
    bar.finish_and_clear();
    let mut output = output;
    output.record_losses(campaign);
    let meta = RunMeta {
        transport: exec.transport.name().into(),
        wait_mode: (exec.transport == Transport::Iceoryx2).then(|| exec.wait.name().to_string()),
        // What the clock really ran with (a fault plan with a kill forces 1).
        in_flight: (exec.transport == Transport::Iceoryx2)
            .then(|| parts::read_clock_report(dir).map_or(exec.in_flight, |c| c.in_flight)),
        threads: (exec.transport == Transport::Inproc).then_some(threads),
        processes,
        wall_time_s: started.elapsed().as_secs_f64(),
        complete: failure.is_none(),
        reason: failure.as_ref().map(|f| f.message.clone()),
    };
    Ok(Executed { output, meta, failure })
}

/// The in-process transport: its output, and why it stopped early.
fn in_process(
    campaign: &Arc<Campaign>,
    threads: usize,
    exec: &ExecArgs,
    interrupted: &Arc<AtomicBool>,
    on_record: &(dyn Fn(&auvsim_core::results::EpisodeRecord) + Sync),
) -> (RunOutput, Option<Failure>) {
    let started = std::time::Instant::now();
    let chains = inproc::Chains::for_run(campaign, exec.in_flight, exec.no_chains, exec.rt_factor.is_some());
    let (mut out, error) = inproc::run_campaign(campaign, threads, chains, interrupted, on_record);
    out.measured.processes.push(auvsim_core::timing::ProcessTiming {
        name: format!("auvsim (in process, {threads} threads)"),
        busy_s: started.elapsed().as_secs_f64(),
        wait_s: 0.0,
        cpu_s: auvsim_ipc::wall::cpu_seconds(),
    });
    let failure = match (error, signals::Stop::received(interrupted)) {
        (Some(e), _) => Some(failed(e.to_string())),
        (None, Some(stop)) => Some(Failure::stopped(stop)),
        (None, None) => None,
    };
    (out, failure)
}

/// One co-sim launch: the processes over iceoryx2, supervised.
struct CoSimRun<'a> {
    campaign: &'a Arc<Campaign>,
    dir: &'a Path,
    exec: &'a ExecArgs,
    prefix: String,
    /// Role → the outside program that plays it.
    external: &'a BTreeMap<String, String>,
    quiet: bool,
}

impl CoSimRun<'_> {
    /// Runs it; its output (from the part files), the processes it ran,
    /// and why it stopped early.
    fn run(
        self,
        interrupted: &Arc<AtomicBool>,
        episodes: &dyn Fn(u32),
        cell: &dyn Fn(),
    ) -> Result<(RunOutput, Vec<String>, Option<Failure>), Failure> {
        let CoSimRun { campaign, dir, exec, prefix, external, quiet } = self;
        // Where `auvsim watch DIR` finds the run, for as long as it runs.
        let prefix_file = watch::PrefixFile::write(dir, &prefix)
            .map_err(|e| failed(format!("cannot write {}: {e}", dir.display())))?;
        if !quiet {
            eprintln!(
                "co-sim in {}, iceoryx2 prefix {prefix} (watch it: auvsim watch {})",
                dir.display(),
                dir.display()
            );
        }
        let n_auvs = campaign.max_auvs();
        let opts = CoSimOptions {
            prefix,
            wait: exec.wait,
            round_timeout_ms: exec.round_timeout_for(n_auvs),
            in_flight: exec.in_flight,
            bin_dir: own_bin_dir(),
            rt_factor: exec.rt_factor,
            external: external.clone(),
            no_pipeline: exec.no_pipeline,
            no_chains: exec.no_chains,
            record: exec.record.clone(),
        };
        let live = match exec.live {
            true => match start_live(campaign, dir, &opts.prefix, n_auvs, exec.live_port) {
                Ok(live) => Some(live),
                Err(f) => {
                    // The tap's node made the run's first shared memory;
                    // no process started, so nothing else removes it.
                    auvsim_ipc::cleanup::remove_prefix_files(&opts.prefix);
                    return Err(f);
                }
            },
            false => None,
        };
        let result = CoSim::run(dir, n_auvs, &opts, interrupted, |p| match p {
            Progress::Episodes(n) => episodes(n),
            Progress::Cell(_) => cell(),
        });
        if let Some((view, url_file)) = live {
            view.finish();
            drop(url_file);
            // The viewer's own iceoryx2 node outlived the co-sim's teardown.
            auvsim_ipc::cleanup::remove_prefix_files(&opts.prefix);
        }
        // The run's shared memory is gone: so is the way to watch it.
        drop(prefix_file);
        let mut processes = vec!["clock".to_string()];
        processes.extend(Role::all(n_auvs).iter().map(|r| match external.get(&r.to_string()) {
            Some(command) => format!("{r} (outside: {command})"),
            None => r.to_string(),
        }));
        let failure = result
            .err()
            .map(|f| Failure { code: f.stopped_by.map_or(EXIT_FAILED, signals::Stop::exit_code), message: f.message });
        let failure = failure.or_else(|| unwritten_record(dir, &exec.record, external));
        let out = parts::collect(dir, campaign).map_err(|e| failed(format!("cannot read the run's parts: {e}")))?;
        // Wall time only (docs/TIMING.md): the processes' spans, for Perfetto.
        let stamp = serde_json::to_value(stamp::stamp()).expect("plain data");
        match auvsim_ipc::timeline::merge(&parts::parts_dir(dir), stamp) {
            Ok(Some(json)) => files::write_atomic(&dir.join("timeline.json"), &json)
                .map_err(|e| failed(format!("cannot write timeline.json: {e}")))?,
            Ok(None) => {}
            Err(e) => eprintln!("warning: no timeline.json: {e}"),
        }
        Ok((out, processes, failure))
    }
}
