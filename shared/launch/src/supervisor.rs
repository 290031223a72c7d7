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
use nix::sys::signal::Signal;
use nix::unistd::Pid;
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
    /// The run's iceoryx2 prefix (its services and files).
    pub prefix: String,
    /// How every process waits for messages.
    pub wait: WaitMode,
    /// The clock's wall-clock budget for one round, ms.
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
    /// Every episode of this cell finished.
    Cell(u32),
}

/// Why a co-sim run ended early.
#[derive(Debug)]
pub struct RunFailure {
    /// The signal that stopped it, if one did.
    pub stopped_by: Option<Stop>,
    /// What went wrong, for the user.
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
    /// The clock-master, once started.
    clock: Option<Proc>,
    federates: Vec<Proc>,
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

/// A process's exit status in words (`exited with status 1`, `was killed
/// (SIGKILL)` …), for messages.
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

impl Proc {
    fn new(name: String, child: Child) -> Self {
        Proc { name, child, faulted: false, incarnation: 0, early_exit: None }
    }

    fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }
}

/// What the launcher knows of the clock's voice: when it last spoke, and
/// how far the run has come, which sets how long it may be silent.
struct ClockWatch {
    lines: mpsc::Receiver<String>,
    budget: Duration,
    heard: Instant,
    /// The clock's first rounds are the ones where every process maps its
    /// peers' shared memory; with a team of 250 on 2 cores the clock was
    /// once silent for 6.7 s there (starved, not hung): the start-up
    /// budget applies until it says RUNNING (or an episode ends).
    running: bool,
    /// Whether the clock said ENDING: before it, no federate may exit.
    ending: bool,
}

impl ClockWatch {
    /// How long the clock may be silent now. After ENDING the clock shuts
    /// the federates down and writes its report, which on a loaded machine
    /// may take longer than a round: it gets the grace period on top.
    fn silence(&self) -> Duration {
        match (self.ending, self.running) {
            (true, _) => self.budget + GRACE,
            (false, false) => self.budget.max(STARTUP_SILENCE),
            (false, true) => self.budget,
        }
    }
}

/// How the launcher starts the run's processes.
struct Spawner<'a> {
    run_dir: &'a Path,
    opts: &'a CoSimOptions,
}

impl Spawner<'_> {
    /// The arguments and settings every process of the run gets.
    fn common(&self, cmd: &mut Command) {
        cmd.arg("--run-dir")
            .arg(self.run_dir)
            .arg("--prefix")
            .arg(&self.opts.prefix)
            .arg("--wait")
            .arg(self.opts.wait.name())
            .stdin(Stdio::null())
            .process_group(0);
        huge_pages_unless_told(cmd);
    }

    fn binary(&self, name: &str) -> Result<PathBuf, RunFailure> {
        let p = self.opts.bin_dir.join(name);
        if p.exists() {
            Ok(p)
        } else {
            Err(failure(format!(
                "missing process binary {} (build them with `cargo build --release --workspace`)",
                p.display()
            )))
        }
    }

    /// Starts the clock and waits for its READY line (its services exist).
    fn clock(&self) -> Result<(Proc, mpsc::Receiver<String>), RunFailure> {
        let opts = self.opts;
        let mut clock = Command::new(self.binary("auvsim-clock")?);
        self.common(&mut clock);
        clock
            .arg("--round-timeout-ms")
            .arg(opts.round_timeout_ms.to_string())
            .arg("--in-flight")
            .arg(opts.in_flight.to_string())
            .args(opts.rt_factor.map(|f| ["--rt-factor".to_string(), f.to_string()]).into_iter().flatten())
            .args(opts.no_pipeline.then_some("--no-pipeline"))
            .args(opts.no_chains.then_some("--no-chains"))
            .stdout(Stdio::piped());
        let mut child = clock.spawn().map_err(|e| failure(format!("cannot start the clock: {e}")))?;
        let Some(stdout) = child.stdout.take() else { return Err(failure("the clock has no stdout".into())) };
        let proc = Proc::new("clock".into(), child);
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
                failure(format!("cannot start the thread that reads the clock (process or thread limit?): {e}"))
            })?;
        match lines.recv_timeout(Duration::from_secs(20)).map(|l| l.parse::<ClockLine>()) {
            Ok(Ok(ClockLine::Ready)) => Ok((proc, lines)),
            _ => {
                let why = clock_error(self.run_dir).unwrap_or_else(|| "the clock did not start".into());
                Err(failure(shm_full(&opts.prefix).unwrap_or(why)))
            }
        }
    }

    /// One binary for every federate role; one OS process per federate.
    /// An outside program gets the same arguments, appended to its command
    /// line by the shell, which it replaces (`exec`), so its pid is the
    /// one supervised and killed.
    fn federate(&self, role: Role, incarnation: u32) -> Result<Child, RunFailure> {
        let opts = self.opts;
        let mut cmd = match opts.external.get(&role.to_string()) {
            // The group the launcher makes for it (`process_group(0)`)
            // holds whatever it starts; teardown kills that group.
            Some(command) => {
                let mut c = Command::new("/bin/sh");
                c.arg("-c").arg(format!("exec {command} \"$@\"")).arg(role.to_string());
                c
            }
            None => Command::new(self.binary("auvsim-federate")?),
        };
        self.common(&mut cmd);
        if opts.record.contains(&role) {
            cmd.env(auvsim_ipc::record::ENV, "1");
        }
        cmd.arg("--role").arg(role.to_string()).arg("--incarnation").arg(incarnation.to_string());
        cmd.stdout(Stdio::null()).spawn().map_err(|e| failure(format!("cannot start {role}: {e}")))
    }
}

fn failure(message: String) -> RunFailure {
    RunFailure { stopped_by: None, message }
}

impl CoSim {
    /// Every process of the run, the clock first.
    fn all(&mut self) -> impl Iterator<Item = &mut Proc> {
        self.clock.iter_mut().chain(self.federates.iter_mut())
    }

    fn teardown(&mut self) {
        for p in self.all() {
            // The whole group, exited leader or not: its children may live on.
            kill_group(&mut p.child);
            let _ = p.child.wait();
        }
        self.clock = None;
        self.federates.clear();
        remove_prefix_files(&self.prefix);
    }

    /// Asks the clock to end the run in order (SIGTERM: it tells every
    /// federate to shut down, so each flushes what it finished and exits),
    /// and waits up to `grace` for every process to exit by itself; the
    /// teardown SIGKILLs what is left.
    fn end_in_order(&mut self, grace: Duration) {
        self.continue_paused();
        if let Some(clock) = self.clock.as_mut() {
            if clock.running() {
                signal(clock.child.id(), Signal::SIGTERM);
            }
        }
        self.wait_all(grace);
    }

    /// Sends SIGCONT to every process group a pause still holds.
    fn continue_paused(&mut self) {
        for (_, pid) in self.paused.drain(..) {
            signal_group(pid, Signal::SIGCONT);
        }
    }

    /// SIGCONT to the groups whose pause is over; a clock that comes back
    /// counts as heard from.
    fn continue_due(&mut self, watch: &mut ClockWatch) {
        let clock_pid = self.clock.as_ref().map(|c| c.child.id());
        self.paused.retain(|(when, pid)| {
            let due = Instant::now() >= *when;
            if due {
                signal_group(*pid, Signal::SIGCONT);
                if Some(*pid) == clock_pid {
                    watch.heard = Instant::now();
                }
            }
            !due
        });
    }

    /// Waits up to `grace` for every process to exit by itself.
    fn wait_all(&mut self, grace: Duration) {
        self.continue_paused();
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline && self.all().any(Proc::running) {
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
        let spawner = Spawner { run_dir, opts };
        let mut cosim = CoSim { clock: None, federates: Vec::new(), prefix: opts.prefix.clone(), paused: Vec::new() };
        // The run's shared memory is this user's before any process of it starts.
        auvsim_ipc::ownership::claim(&opts.prefix)
            .map_err(|e| failure(shm_full(&opts.prefix).unwrap_or_else(|| format!("{e:#}"))))?;
        // The clock first: its READY line says its services exist.
        let (clock, lines) = spawner.clock()?;
        cosim.clock = Some(clock);
        for role in Role::all(n_auvs) {
            cosim.federates.push(Proc::new(role.to_string(), spawner.federate(role, 0)?));
        }
        // The launcher's watchdog of the clock: the clock says something at
        // least every heartbeat while it runs, so silence for a whole round
        // budget means it is stopped or hung (its own watchdog covers the
        // federates).
        let budget = Duration::from_millis(opts.round_timeout_ms);
        let mut watch = ClockWatch { lines, budget, heard: Instant::now(), running: false, ending: false };
        loop {
            cosim.continue_due(&mut watch);
            if let Some(stop) = Stop::received(interrupted) {
                cosim.end_in_order(GRACE);
                return Err(RunFailure { stopped_by: Some(stop), message: stop.describe().into() });
            }
            if let Err(e) = cosim.hear_clock(&mut watch, &spawner, &mut progress) {
                cosim.end_in_order(GRACE);
                return Err(e);
            }
            if let Some(end) = cosim.clock_end(&watch, &spawner)? {
                return end;
            }
            if let Some(message) = cosim.federate_failure(&spawner, watch.ending)? {
                // The others end in order and keep what they finished.
                cosim.end_in_order(GRACE);
                return Err(failure(message));
            }
        }
    }

    /// Acts on everything the clock said since the last look.
    fn hear_clock(
        &mut self,
        watch: &mut ClockWatch,
        spawner: &Spawner,
        progress: &mut impl FnMut(Progress),
    ) -> Result<(), RunFailure> {
        let mut next = watch.lines.recv_timeout(Duration::from_millis(5)).ok();
        while let Some(line) = next.take() {
            watch.heard = Instant::now();
            match line.parse::<ClockLine>().map_err(|e| failure(format!("protocol error: {e}")))? {
                ClockLine::Ready | ClockLine::Alive => {}
                ClockLine::Running => watch.running = true,
                ClockLine::Ending => watch.ending = true,
                ClockLine::Episodes(n) => {
                    watch.running = true;
                    progress(Progress::Episodes(n))
                }
                ClockLine::Cell(c) => progress(Progress::Cell(c)),
                ClockLine::Pause { target, seconds } => {
                    // SIGSTOP now, SIGCONT after the given wall seconds.
                    let pid = self.all().find(|p| p.name == target).map(|p| p.child.id());
                    if let Some(pid) = pid {
                        let hold = Duration::try_from_secs_f64(seconds).unwrap_or(Duration::MAX);
                        let when = Instant::now().checked_add(hold).unwrap_or_else(|| Instant::now() + watch.budget);
                        signal_group(pid, Signal::SIGSTOP);
                        self.paused.push((when, pid));
                    }
                }
                ClockLine::Restart(role) => {
                    // SIGKILL, reap, and start a fresh process, which the clock awaits.
                    let name = role.to_string();
                    if let Some(p) = self.federates.iter_mut().find(|p| p.name == name) {
                        kill_group(&mut p.child);
                        let _ = p.child.wait();
                        p.incarnation += 1;
                        p.child = spawner.federate(role, p.incarnation)?;
                        p.early_exit = None;
                    }
                }
                ClockLine::Kill(role) => {
                    // The fault plan: the clock has stopped granting it; kill it for real.
                    let name = role.to_string();
                    if let Some(p) = self.federates.iter_mut().find(|p| p.name == name) {
                        p.faulted = true;
                        kill_group(&mut p.child);
                    }
                }
            }
            next = watch.lines.try_recv().ok();
        }
        Ok(())
    }

    /// The run's end if the clock has ended (or must be taken as hung).
    fn clock_end(
        &mut self,
        watch: &ClockWatch,
        spawner: &Spawner,
    ) -> Result<Option<Result<(), RunFailure>>, RunFailure> {
        let (run_dir, prefix) = (spawner.run_dir, &spawner.opts.prefix);
        let Some(clock) = self.clock.as_mut() else { return Err(failure("the clock was never started".into())) };
        let clock_pid = clock.child.id();
        if let Some(status) = clock.child.try_wait().map_err(|e| failure(e.to_string()))? {
            if status.success() {
                return Ok(Some(self.wait_federates(Duration::from_secs(5)).map_err(failure)));
            }
            // The clock has told the federates to shut down: they flush and exit.
            let why = clock_error(run_dir).unwrap_or_else(|| format!("the clock {}", describe_status(status)));
            let why = if status.signal() == Some(libc::SIGBUS) { shm_full(prefix).unwrap_or(why) } else { why };
            if status.code().is_some() {
                self.wait_all(GRACE);
            }
            return Ok(Some(Err(failure(why))));
        }
        let clock_paused = self.paused.iter().any(|(_, pid)| *pid == clock_pid);
        if !clock_paused && watch.heard.elapsed() > watch.silence() {
            // SIGKILL works on a stopped process; the federates have
            // flushed every episode they reported, and without a clock
            // they cannot end by themselves.
            let _ = clock.child.kill();
            // A clock that already named the cause (it writes its error
            // before the shutdown) is not the one to blame.
            return Ok(Some(Err(failure(clock_error(run_dir).unwrap_or_else(|| {
                format!(
                    "the clock (pid {clock_pid}) did not finish a round within {} ms (stopped or hung)",
                    watch.budget.as_millis()
                )
            })))));
        }
        Ok(None)
    }

    /// The first federate that failed, named: one that exited with an
    /// error, or with success before the clock ended the run (a federate
    /// runs until told to shut down; the clock notices one that exits early).
    fn federate_failure(&mut self, spawner: &Spawner, ending: bool) -> Result<Option<String>, RunFailure> {
        for p in &mut self.federates {
            let Some(status) = p.child.try_wait().map_err(|e| failure(e.to_string()))? else { continue };
            let early = status.success() && !ending && !p.faulted;
            let seen = *p.early_exit.get_or_insert_with(Instant::now);
            if early && seen.elapsed() >= ENDING_SLACK {
                return Ok(Some(format!(
                    "process {} (pid {}) exited with status 0 before the clock ended the run (it must run until told to shut down)",
                    p.name,
                    p.child.id()
                )));
            }
            if !status.success() && !p.faulted {
                let why = p.name.parse::<Role>().ok().and_then(|r| {
                    let path = auvsim_ipc::parts::federate_error_path(spawner.run_dir, r, p.incarnation);
                    error_file(&path)
                });
                let died = format!(
                    "process {} (pid {}) {} during the run{}",
                    p.name,
                    p.child.id(),
                    describe_status(status),
                    why.map(|w| format!(": {}", w.trim())).unwrap_or_default()
                );
                let sigbus = status.signal() == Some(libc::SIGBUS);
                return Ok(Some(if sigbus { shm_full(&spawner.opts.prefix).unwrap_or(died) } else { died }));
            }
        }
        Ok(None)
    }

    fn wait_federates(&mut self, budget: Duration) -> Result<(), String> {
        self.continue_paused();
        let start = Instant::now();
        for p in &mut self.federates {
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

fn pid_of(pid: u32) -> Option<Pid> {
    i32::try_from(pid).ok().map(Pid::from_raw)
}

/// Sends a signal to one process, by kill(2) (no helper process: that
/// could not start under a process limit).
fn signal(pid: u32, sig: Signal) {
    if let Some(pid) = pid_of(pid) {
        let _ = nix::sys::signal::kill(pid, sig);
    }
}

/// Sends a signal to the process group a child leads (`process_group(0)`).
fn signal_group(pid: u32, sig: Signal) {
    if let Some(pid) = pid_of(pid) {
        let _ = nix::sys::signal::killpg(pid, sig);
    }
}

/// SIGKILLs a child's whole group, and the child itself (a child that left
/// its group). Sent before the child is reaped, while its pid still names
/// the group.
fn kill_group(child: &mut Child) {
    signal_group(child.id(), Signal::SIGKILL);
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
    let s = nix::sys::statvfs::statvfs(path).ok()?;
    // Both are `c_ulong`: u64 here, and u32 widened losslessly elsewhere.
    #[allow(clippy::useless_conversion)]
    let (avail, frsize) = (u64::from(s.blocks_available()), u64::from(s.fragment_size()));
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
