//! Spawning, supervising and tearing down the processes of one co-sim.
//!
//! Each child leads its own process group, so a terminal Ctrl-C reaches
//! only the launcher, which then tears everything down in order, and every
//! signal the launcher sends (kill, pause, continue) goes to the whole group:
//! what an outside federate starts dies with it. Dropping a [`CoSim`] kills
//! every group that still lives and removes the run's shared-memory files,
//! on success, on error and on interrupt alike.

use super::signals::Stop;
use auvsim_core::ids::Role;
use auvsim_ipc::cleanup::remove_prefix_files;
use auvsim_ipc::control::ClockLine;
use auvsim_ipc::parts::clock_error_path;
use auvsim_ipc::wait::WaitMode;
use std::io::{BufRead, BufReader};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::AtomicBool;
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
    /// Role name → command line of an outside program that plays it.
    pub external: std::collections::BTreeMap<String, String>,
    /// The clock keeps one round in flight instead of two (hidden `--no-pipeline`, for measuring).
    pub no_pipeline: bool,
    /// The clock grants one instant at a time (hidden `--no-chains`).
    pub no_chains: bool,
    /// Roles whose process records its rounds (`--record`, `auvsim_ipc::record`).
    pub record: Vec<Role>,
}

/// How long the clock may be silent before its first episode ends (its
/// own start-up budget, `auvsim-clock --startup-timeout-ms`).
const STARTUP_SILENCE: Duration = Duration::from_secs(20);

/// What the clock reports as the run goes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Progress {
    /// This many more episodes finished.
    Episodes(u32),
    Cell(u32),
}

/// Why a co-sim run ended early.
#[derive(Debug)]
pub struct RunFailure {
    /// The signal that stopped it, if one did.
    pub stopped_by: Option<Stop>,
    pub message: String,
}

/// How long processes asked to end in order get before they are SIGKILLed.
pub const GRACE: Duration = Duration::from_secs(2);

struct Proc {
    name: String,
    child: Child,
    /// Killed on the clock's word (fault plan): its end is not a failure.
    faulted: bool,
    /// How many times the fault plan has restarted it.
    incarnation: u32,
    /// When it was seen to exit with success before the clock's ENDING
    /// line: the line may still be in the pipe, so it gets [`ENDING_SLACK`].
    early_exit: Option<Instant>,
}

/// The processes of one run.
pub struct CoSim {
    procs: Vec<Proc>,
    prefix: String,
    /// Process groups stopped by a `pause` fault, with when to continue
    /// them. Whatever ends the run continues them first: a FAULT line can
    /// reach the launcher after its target already answered its last
    /// round, and a stopped process neither exits nor acts on SIGTERM.
    paused: Vec<(Instant, u32)>,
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
            // The whole group, exited leader or not: its children may live on.
            kill_group(&mut p.child);
            let _ = p.child.wait();
        }
        self.procs.clear();
        remove_prefix_files(&self.prefix);
    }

    /// Asks the clock to end the run in order (SIGTERM: it tells every
    /// federate to shut down, so each flushes what it finished and exits),
    /// and waits up to `grace` for every process to exit by itself; the
    /// teardown SIGKILLs what is left.
    fn end_in_order(&mut self, grace: Duration) {
        self.continue_paused();
        if let Some(clock) = self.procs.first_mut() {
            if matches!(clock.child.try_wait(), Ok(None)) {
                signal(clock.child.id(), libc::SIGTERM);
            }
        }
        self.wait_all(grace);
    }

    /// Sends SIGCONT to every process group a pause still holds.
    fn continue_paused(&mut self) {
        for (_, pid) in self.paused.drain(..) {
            signal_group(pid, libc::SIGCONT);
        }
    }

    /// Waits up to `grace` for every process to exit by itself.
    fn wait_all(&mut self, grace: Duration) {
        self.continue_paused();
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline && self.procs.iter_mut().any(|p| matches!(p.child.try_wait(), Ok(None))) {
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Runs the co-sim to its end. `progress` sees each finished episode.
    pub fn run(
        run_dir: &Path,
        n_auvs: usize,
        opts: &CoSimOptions,
        interrupted: &AtomicBool,
        mut progress: impl FnMut(Progress),
    ) -> Result<(), RunFailure> {
        let fail = |message: String| RunFailure { stopped_by: None, message };
        let mut cosim = CoSim { procs: Vec::new(), prefix: opts.prefix.clone(), paused: Vec::new() };
        let common = |cmd: &mut Command| {
            cmd.arg("--run-dir")
                .arg(run_dir)
                .arg("--prefix")
                .arg(&opts.prefix)
                .arg("--wait")
                .arg(opts.wait.name())
                .stdin(Stdio::null())
                .process_group(0);
            huge_pages_unless_told(cmd);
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

        // The run's shared memory is this user's before any process of it starts.
        auvsim_ipc::ownership::claim(&opts.prefix)
            .map_err(|e| fail(shm_full(&opts.prefix).unwrap_or_else(|| format!("{e:#}"))))?;
        // The clock first: its READY line says its services exist.
        let mut clock = Command::new(binary("auvsim-clock")?);
        common(&mut clock);
        clock
            .arg("--round-timeout-ms")
            .arg(opts.round_timeout_ms.to_string())
            .arg("--in-flight")
            .arg(opts.in_flight.to_string())
            .args(opts.rt_factor.map(|f| ["--rt-factor".to_string(), f.to_string()]).into_iter().flatten())
            .args(opts.no_pipeline.then_some("--no-pipeline"))
            .args(opts.no_chains.then_some("--no-chains"))
            .stdout(Stdio::piped());
        let mut child = clock.spawn().map_err(|e| fail(format!("cannot start the clock: {e}")))?;
        let Some(stdout) = child.stdout.take() else { return Err(fail("the clock has no stdout".into())) };
        cosim.procs.push(Proc { name: "clock".into(), child, faulted: false, incarnation: 0, early_exit: None });
        let (lines_tx, lines) = mpsc::channel::<String>();
        // Under a process or thread limit the thread cannot start: a named failure, not a panic.
        std::thread::Builder::new()
            .name("clock-lines".into())
            .spawn(move || {
                for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                    if lines_tx.send(line).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| {
                fail(format!("cannot start the thread that reads the clock (process or thread limit?): {e}"))
            })?;
        match lines.recv_timeout(Duration::from_secs(20)).map(|l| l.parse::<ClockLine>()) {
            Ok(Ok(ClockLine::Ready)) => {}
            _ => {
                let why = clock_error(run_dir).unwrap_or_else(|| "the clock did not start".into());
                return Err(fail(shm_full(&opts.prefix).unwrap_or(why)));
            }
        }
        let spawn_federate = |role: Role, incarnation: u32| -> Result<Child, RunFailure> {
            // One binary for every federate role; one OS process per federate.
            // An outside program gets the same arguments, appended to its
            // command line by the shell, which it replaces (`exec`), so its
            // pid is the one supervised and killed.
            let mut cmd = match opts.external.get(&role.to_string()) {
                // The group the launcher makes for it (`process_group(0)`)
                // holds whatever it starts; teardown kills that group.
                Some(command) => {
                    let mut c = Command::new("/bin/sh");
                    c.arg("-c").arg(format!("exec {command} \"$@\"")).arg(role.to_string());
                    c
                }
                None => Command::new(binary("auvsim-federate")?),
            };
            common(&mut cmd);
            if opts.record.contains(&role) {
                cmd.env(auvsim_ipc::record::ENV, "1");
            }
            cmd.arg("--role").arg(role.to_string()).arg("--incarnation").arg(incarnation.to_string());
            cmd.stdout(Stdio::null()).spawn().map_err(|e| fail(format!("cannot start {role}: {e}")))
        };
        for role in Role::all(n_auvs) {
            let child = spawn_federate(role, 0)?;
            cosim.procs.push(Proc { name: role.to_string(), child, faulted: false, incarnation: 0, early_exit: None });
        }

        // The launcher's watchdog of the clock: the clock says something at
        // least every heartbeat while it runs, so silence for a whole round
        // budget means it is stopped or hung (its own watchdog covers the
        // federates).
        let budget = Duration::from_millis(opts.round_timeout_ms);
        let mut heard = Instant::now();
        // The clock's first rounds are the ones where every process maps its
        // peers' shared memory; with a team of 250 on 2 cores the clock was
        // once silent for 6.7 s there (starved, not hung): the start-up
        // budget applies until it says RUNNING (or an episode ends).
        let mut running = false;
        // Whether the clock said ENDING: before it, no federate may exit.
        let mut ending = false;
        loop {
            let clock_pid = cosim.procs[0].child.id();
            cosim.paused.retain(|(when, pid)| {
                let due = Instant::now() >= *when;
                if due {
                    signal_group(*pid, libc::SIGCONT);
                    if *pid == clock_pid {
                        heard = Instant::now();
                    }
                }
                !due
            });
            if let Some(stop) = Stop::received(interrupted) {
                cosim.end_in_order(GRACE);
                return Err(RunFailure { stopped_by: Some(stop), message: stop.describe().into() });
            }
            // Everything the clock said since the last look.
            let mut next = lines.recv_timeout(Duration::from_millis(5)).ok();
            while let Some(line) = next.take() {
                heard = Instant::now();
                let line = match line.parse::<ClockLine>() {
                    Ok(l) => l,
                    Err(e) => {
                        cosim.end_in_order(GRACE);
                        return Err(fail(format!("protocol error: {e}")));
                    }
                };
                match line {
                    ClockLine::Ready | ClockLine::Alive => {}
                    ClockLine::Running => running = true,
                    ClockLine::Ending => ending = true,
                    ClockLine::Episodes(n) => {
                        running = true;
                        progress(Progress::Episodes(n))
                    }
                    ClockLine::Cell(c) => progress(Progress::Cell(c)),
                    ClockLine::Pause { target, seconds } => {
                        // SIGSTOP now, SIGCONT after the given wall seconds.
                        if let Some(p) = cosim.procs.iter().find(|p| p.name == target) {
                            let pid = p.child.id();
                            let hold = Duration::try_from_secs_f64(seconds).unwrap_or(Duration::MAX);
                            let when = Instant::now().checked_add(hold).unwrap_or_else(|| Instant::now() + budget);
                            signal_group(pid, libc::SIGSTOP);
                            cosim.paused.push((when, pid));
                        }
                    }
                    ClockLine::Restart(role) => {
                        // SIGKILL, reap, and start a fresh process, which the clock awaits.
                        let name = role.to_string();
                        if let Some(k) = cosim.procs.iter().position(|p| p.name == name) {
                            let p = &mut cosim.procs[k];
                            kill_group(&mut p.child);
                            let _ = p.child.wait();
                            p.incarnation += 1;
                            let incarnation = p.incarnation;
                            match spawn_federate(role, incarnation) {
                                Ok(child) => {
                                    cosim.procs[k].child = child;
                                    cosim.procs[k].early_exit = None;
                                }
                                Err(e) => {
                                    cosim.end_in_order(GRACE);
                                    return Err(e);
                                }
                            }
                        }
                    }
                    ClockLine::Kill(role) => {
                        // The fault plan: the clock has stopped granting it; kill it for real.
                        let name = role.to_string();
                        if let Some(p) = cosim.procs.iter_mut().find(|p| p.name == name) {
                            p.faulted = true;
                            kill_group(&mut p.child);
                        }
                    }
                }
                next = lines.try_recv().ok();
            }
            let clock_status = cosim.procs[0].child.try_wait().map_err(|e| fail(e.to_string()))?;
            if let Some(status) = clock_status {
                if status.success() {
                    return cosim.wait_federates(Duration::from_secs(5)).map_err(fail);
                }
                // The clock has told the federates to shut down: they flush and exit.
                let why = clock_error(run_dir).unwrap_or_else(|| format!("the clock {}", describe_status(status)));
                let why =
                    if status.signal() == Some(libc::SIGBUS) { shm_full(&opts.prefix).unwrap_or(why) } else { why };
                if status.code().is_some() {
                    cosim.wait_all(GRACE);
                }
                return Err(fail(why));
            }
            let clock_paused = cosim.paused.iter().any(|(_, pid)| *pid == clock_pid);
            // After ENDING the clock shuts the federates down and writes its
            // report, which on a loaded machine may take longer than a
            // round: it gets the grace period on top.
            let silence = match (ending, running) {
                (true, _) => budget + GRACE,
                (false, false) => budget.max(STARTUP_SILENCE),
                (false, true) => budget,
            };
            if !clock_paused && heard.elapsed() > silence {
                // SIGKILL works on a stopped process; the federates have
                // flushed every episode they reported, and without a clock
                // they cannot end by themselves.
                let _ = cosim.procs[0].child.kill();
                // A clock that already named the cause (it writes its error
                // before the shutdown) is not the one to blame.
                return Err(fail(clock_error(run_dir).unwrap_or_else(|| {
                    format!(
                        "the clock (pid {clock_pid}) did not finish a round within {} ms (stopped or hung)",
                        budget.as_millis()
                    )
                })));
            }
            // A federate exits with success only after the clock's shutdown; the
            // clock notices one that exits early. Anything else is a failure.
            let mut died = None;
            for p in &mut cosim.procs[1..] {
                if let Some(status) = p.child.try_wait().map_err(|e| fail(e.to_string()))? {
                    let early = status.success() && !ending && !p.faulted;
                    let seen = *p.early_exit.get_or_insert_with(Instant::now);
                    if early && seen.elapsed() >= ENDING_SLACK {
                        died = Some(format!(
                            "process {} (pid {}) exited with status 0 before the clock ended the run (it must run until told to shut down)",
                            p.name,
                            p.child.id()
                        ));
                        break;
                    }
                    if !status.success() && !p.faulted {
                        let why = p.name.parse::<Role>().ok().and_then(|r| {
                            let path = auvsim_ipc::parts::federate_error_path(run_dir, r, p.incarnation);
                            error_file(&path)
                        });
                        let sigbus = status.signal() == Some(libc::SIGBUS);
                        died = Some(format!(
                            "process {} (pid {}) {} during the run{}",
                            p.name,
                            p.child.id(),
                            describe_status(status),
                            why.map(|w| format!(": {}", w.trim())).unwrap_or_default()
                        ));
                        if sigbus {
                            died = shm_full(&opts.prefix).or(died);
                        }
                        break;
                    }
                }
            }
            if let Some(message) = died {
                // The others end in order and keep what they finished.
                cosim.end_in_order(GRACE);
                return Err(fail(message));
            }
        }
    }

    fn wait_federates(&mut self, budget: Duration) -> Result<(), String> {
        self.continue_paused();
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

/// How long a federate's early exit with status 0 waits for the clock's
/// ENDING line (written before the shutdown it answers) to come through the pipe.
const ENDING_SLACK: Duration = Duration::from_millis(500);

/// Sends a signal to one process (no helper process: that could not start
/// under a process limit).
fn signal(pid: u32, sig: i32) {
    if let Ok(pid) = libc::pid_t::try_from(pid) {
        // SAFETY: kill(2) with a pid of our own child; no memory is involved.
        unsafe { libc::kill(pid, sig) };
    }
}

/// Sends a signal to the process group a child leads (`process_group(0)`).
fn signal_group(pid: u32, sig: i32) {
    if let Ok(pid) = libc::pid_t::try_from(pid) {
        // SAFETY: killpg(2) of the group our child leads; no memory is involved.
        unsafe { libc::killpg(pid, sig) };
    }
}

/// SIGKILLs a child's whole group, and the child itself (a child that left
/// its group). Sent before the child is reaped, while its pid still names
/// the group.
fn kill_group(child: &mut Child) {
    signal_group(child.id(), libc::SIGKILL);
    let _ = child.kill();
}

/// An error file a process left, quoted in the launcher's message: at most
/// 4 KiB of it (an outside federate writes it; it could be any size).
fn error_file(path: &Path) -> Option<String> {
    use std::io::Read;
    let mut text = Vec::new();
    std::fs::File::open(path).ok()?.take(4096).read_to_end(&mut text).ok()?;
    Some(String::from_utf8_lossy(&text).into_owned())
}

fn clock_error(run_dir: &Path) -> Option<String> {
    error_file(&clock_error_path(run_dir)).map(|s| format!("clock: {s}"))
}

/// Below this much free space in /dev/shm a run's segments cannot be made
/// (a team's services take a few MiB), so a failure there is a full /dev/shm.
const SHM_NEEDED: u64 = 16 * 1024 * 1024;

/// "shared memory is full …" when /dev/shm has too little room: a process
/// touching a segment tmpfs cannot back dies of SIGBUS, and a clock that
/// cannot create its services never says READY; both mean this.
pub fn shm_full(prefix: &str) -> Option<String> {
    let free = free_bytes(Path::new("/dev/shm"))?;
    (free < SHM_NEEDED).then(|| {
        format!(
            "shared memory is full: /dev/shm has {} KiB free, too little for the run's iceoryx2 segments (prefix {prefix}); free some space there (`df -h /dev/shm`) and run again",
            free / 1024
        )
    })
}

/// Bytes an unprivileged process may still write in the file system at `path`.
fn free_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
    let mut s = std::mem::MaybeUninit::<libc::statvfs>::uninit();
    // SAFETY: a valid C string and a buffer statvfs(3) fills on success.
    if unsafe { libc::statvfs(c.as_ptr(), s.as_mut_ptr()) } != 0 {
        return None;
    }
    // SAFETY: statvfs returned 0, so it filled the struct.
    let s = unsafe { s.assume_init() };
    // Both are `c_ulong`: u64 here, and u32 widened losslessly elsewhere.
    #[allow(clippy::useless_conversion)]
    let (avail, frsize) = (u64::from(s.f_bavail), u64::from(s.f_frsize));
    Some(avail.saturating_mul(frsize))
}

/// glibc's setting that backs its heap with transparent huge pages where
/// the kernel allows them (`madvise` mode, the usual default).
const HUGE_PAGE_HEAP: &str = "glibc.malloc.hugetlb=1";

/// A co-sim process keeps thousands of episode slots on its heap, and
/// eight other processes share its cores: with 4 KiB pages most of a
/// slot's cost was a TLB miss. Huge pages measured 4-8 % less wall time
/// on fig. 5 (BENCHMARKS.md §12). A user who set `GLIBC_TUNABLES` keeps
/// theirs; elsewhere than glibc the variable means nothing. Wall time
/// only: no result depends on it.
fn huge_pages_unless_told(cmd: &mut Command) {
    if std::env::var_os("GLIBC_TUNABLES").is_none() {
        cmd.env("GLIBC_TUNABLES", HUGE_PAGE_HEAP);
    }
}
