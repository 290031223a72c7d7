//! Spawning, supervising and tearing down the processes of one co-sim.
//!
//! The children run in their own process group, so a terminal Ctrl-C reaches
//! only the launcher, which then tears everything down in order. Dropping a
//! [`CoSim`] kills whatever still runs and removes the run's shared-memory
//! files, on success, on error and on interrupt alike.

use crate::ids::Role;
use crate::ipc::cleanup::remove_prefix_files;
use crate::ipc::parts::clock_error_path;
use crate::ipc::wait::WaitMode;
use std::io::{BufRead, BufReader};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How the co-sim is run.
#[derive(Clone, Debug)]
pub struct CoSimOptions {
    pub prefix: String,
    pub wait: WaitMode,
    pub round_timeout_ms: u64,
    /// Episodes in flight at once.
    pub in_flight: usize,
    /// Folder holding the process binaries.
    pub bin_dir: PathBuf,
    /// `--rt-factor`: keep simulated time at most F × wall time.
    pub rt_factor: Option<f64>,
}

/// What the clock reports as the run goes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Progress {
    Episode,
    Cell(u32),
}

/// Why a co-sim run ended early.
#[derive(Debug)]
pub struct RunFailure {
    pub interrupted: bool,
    pub message: String,
}

struct Proc {
    name: String,
    child: Child,
    /// Killed on the clock's word (fault plan): its end is not a failure.
    faulted: bool,
    /// How many times the fault plan has restarted it.
    incarnation: u32,
}

/// The processes of one run.
pub struct CoSim {
    procs: Vec<Proc>,
    prefix: String,
}

impl Drop for CoSim {
    fn drop(&mut self) {
        self.teardown();
    }
}

/// A unique prefix for a run's iceoryx2 files.
pub fn fresh_prefix() -> String {
    let nanos =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.subsec_nanos()).unwrap_or(0);
    format!("auvsim_{}_{:08x}_", std::process::id(), nanos)
}

/// The folder of the running executable (where the sibling binaries are).
pub fn own_bin_dir() -> PathBuf {
    std::env::current_exe().ok().and_then(|p| p.parent().map(Path::to_path_buf)).unwrap_or_else(|| ".".into())
}

pub fn describe_status(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(9)) => "was killed (SIGKILL)".into(),
        (None, Some(15)) => "was terminated (SIGTERM)".into(),
        (None, Some(11)) => "crashed (SIGSEGV)".into(),
        (None, Some(6)) => "aborted (SIGABRT)".into(),
        (None, Some(s)) => format!("was killed by signal {s}"),
        _ => "ended".into(),
    }
}

impl CoSim {
    fn teardown(&mut self) {
        for p in &mut self.procs {
            if matches!(p.child.try_wait(), Ok(None)) {
                let _ = p.child.kill();
            }
            let _ = p.child.wait();
        }
        self.procs.clear();
        remove_prefix_files(&self.prefix);
    }

    /// Runs the co-sim to its end. `progress` sees each finished episode.
    pub fn run(
        run_dir: &Path,
        n_auvs: usize,
        opts: &CoSimOptions,
        interrupted: &AtomicBool,
        mut progress: impl FnMut(Progress),
    ) -> Result<(), RunFailure> {
        let fail = |message: String| RunFailure { interrupted: false, message };
        let mut cosim = CoSim { procs: Vec::new(), prefix: opts.prefix.clone() };
        let common = |cmd: &mut Command| {
            cmd.arg("--run-dir")
                .arg(run_dir)
                .arg("--prefix")
                .arg(&opts.prefix)
                .arg("--wait")
                .arg(opts.wait.name())
                .stdin(Stdio::null())
                .process_group(0);
        };
        let binary = |name: &str| -> Result<PathBuf, RunFailure> {
            let p = opts.bin_dir.join(name);
            if p.exists() {
                Ok(p)
            } else {
                Err(fail(format!(
                    "missing process binary {} (build them with `cargo build --release --workspace`)",
                    p.display()
                )))
            }
        };

        // The clock first: its READY line says its services exist.
        let mut clock = Command::new(binary("auvsim-clock")?);
        common(&mut clock);
        clock
            .arg("--round-timeout-ms")
            .arg(opts.round_timeout_ms.to_string())
            .arg("--in-flight")
            .arg(opts.in_flight.to_string())
            .args(opts.rt_factor.map(|f| ["--rt-factor".to_string(), f.to_string()]).into_iter().flatten())
            .stdout(Stdio::piped());
        let mut child = clock.spawn().map_err(|e| fail(format!("cannot start the clock: {e}")))?;
        let stdout = child.stdout.take().expect("piped");
        cosim.procs.push(Proc { name: "clock".into(), child, faulted: false, incarnation: 0 });
        let (lines_tx, lines) = mpsc::channel::<String>();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if lines_tx.send(line).is_err() {
                    break;
                }
            }
        });
        match lines.recv_timeout(Duration::from_secs(20)) {
            Ok(l) if l == "READY" => {}
            _ => {
                return Err(fail(clock_error(run_dir).unwrap_or_else(|| "the clock did not start".into())));
            }
        }
        let spawn_federate = |role: Role, incarnation: u32| -> Result<Child, RunFailure> {
            let mut cmd = Command::new(binary(role.binary())?);
            common(&mut cmd);
            cmd.arg("--role").arg(role.to_string()).arg("--incarnation").arg(incarnation.to_string());
            cmd.stdout(Stdio::null()).spawn().map_err(|e| fail(format!("cannot start {role}: {e}")))
        };
        for role in Role::all(n_auvs) {
            let child = spawn_federate(role, 0)?;
            cosim.procs.push(Proc { name: role.to_string(), child, faulted: false, incarnation: 0 });
        }

        // Processes stopped by a `pause` fault, with when to continue them.
        let mut paused: Vec<(Instant, u32)> = Vec::new();
        loop {
            paused.retain(|(when, pid)| {
                let due = Instant::now() >= *when;
                if due {
                    signal(*pid, "-CONT");
                }
                !due
            });
            if interrupted.load(Ordering::SeqCst) {
                return Err(RunFailure { interrupted: true, message: "interrupted (Ctrl-C)".into() });
            }
            while let Ok(line) = lines.try_recv() {
                if line == "EPISODE" {
                    progress(Progress::Episode);
                } else if let Some(c) = line.strip_prefix("CELL ").and_then(|n| n.parse().ok()) {
                    progress(Progress::Cell(c));
                } else if let Some(rest) = line.strip_prefix("FAULT pause ") {
                    // SIGSTOP now, SIGCONT after the given wall seconds.
                    let mut it = rest.split_whitespace();
                    let (name, secs) = (it.next().unwrap_or(""), it.next().and_then(|s| s.parse::<f64>().ok()));
                    if let (Some(p), Some(secs)) = (cosim.procs.iter().find(|p| p.name == name), secs) {
                        let pid = p.child.id();
                        signal(pid, "-STOP");
                        paused.push((Instant::now() + Duration::from_secs_f64(secs), pid));
                    }
                } else if let Some(name) = line.strip_prefix("FAULT restart ") {
                    // SIGKILL, reap, and start a fresh process, which the clock awaits.
                    let role: Role = name.parse().map_err(|e| fail(format!("clock asked to restart {name}: {e}")))?;
                    if let Some(p) = cosim.procs.iter_mut().find(|p| p.name == name) {
                        let _ = p.child.kill();
                        let _ = p.child.wait();
                        p.incarnation += 1;
                        p.child = spawn_federate(role, p.incarnation)?;
                    }
                } else if let Some(name) = line.strip_prefix("FAULT kill ") {
                    // The fault plan: the clock has stopped granting it; kill it for real.
                    if let Some(p) = cosim.procs.iter_mut().find(|p| p.name == name) {
                        p.faulted = true;
                        let _ = p.child.kill();
                    }
                }
            }
            let clock_status = cosim.procs[0].child.try_wait().map_err(|e| fail(e.to_string()))?;
            if let Some(status) = clock_status {
                if status.success() {
                    return cosim.wait_federates(Duration::from_secs(5)).map_err(fail);
                }
                let why = clock_error(run_dir).unwrap_or_else(|| format!("the clock {}", describe_status(status)));
                return Err(fail(why));
            }
            // A federate exits with success only after the clock's shutdown; the
            // clock notices one that exits early. Anything else is a failure.
            for p in &mut cosim.procs[1..] {
                if let Some(status) = p.child.try_wait().map_err(|e| fail(e.to_string()))? {
                    if !status.success() && !p.faulted {
                        return Err(fail(format!(
                            "process {} (pid {}) {} during the run",
                            p.name,
                            p.child.id(),
                            describe_status(status)
                        )));
                    }
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn wait_federates(&mut self, budget: Duration) -> Result<(), String> {
        let start = Instant::now();
        for p in &mut self.procs[1..] {
            loop {
                match p.child.try_wait() {
                    Ok(Some(s)) if s.success() || p.faulted => break,
                    Ok(Some(s)) => return Err(format!("process {} {} at shutdown", p.name, describe_status(s))),
                    Ok(None) if start.elapsed() > budget => {
                        return Err(format!("process {} did not exit within {} s of the end", p.name, budget.as_secs()))
                    }
                    Ok(None) => std::thread::sleep(Duration::from_millis(2)),
                    Err(e) => return Err(e.to_string()),
                }
            }
        }
        Ok(())
    }
}

/// Sends a signal with the system's `kill` (std offers only SIGKILL).
fn signal(pid: u32, sig: &str) {
    let _ = Command::new("kill").arg(sig).arg(pid.to_string()).stdout(Stdio::null()).stderr(Stdio::null()).status();
}

fn clock_error(run_dir: &Path) -> Option<String> {
    std::fs::read_to_string(clock_error_path(run_dir)).ok().map(|s| format!("clock: {s}"))
}
