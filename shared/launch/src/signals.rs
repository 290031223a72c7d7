//! The signals that stop a run (SIGINT, SIGTERM, SIGHUP), and which one did.
//!
//! The launcher must say which signal stopped it (SIGTERM from a batch
//! system is not a Ctrl-C) and exit with the conventional 128 + signal, so
//! it records the signal's number, not just a flag (`ctrlc` cannot tell).

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// The last stopping signal received (0: none).
fn last() -> &'static Arc<AtomicUsize> {
    static LAST: OnceLock<Arc<AtomicUsize>> = OnceLock::new();
    LAST.get_or_init(|| Arc::new(AtomicUsize::new(0)))
}

/// Makes SIGINT, SIGTERM and SIGHUP set `flag` (and remember which came)
/// instead of killing the process.
pub fn install(flag: &Arc<AtomicBool>) -> std::io::Result<()> {
    for sig in [SIGINT, SIGTERM, SIGHUP] {
        signal_hook::flag::register_usize(sig, last().clone(), sig as usize)?;
        signal_hook::flag::register(sig, flag.clone())?;
    }
    Ok(())
}

/// Whether a stopping signal stops the writing of results ([`arm_outputs`]).
static OUTPUTS_ARMED: AtomicBool = AtomicBool::new(false);

/// `auvsim run` starts writing its results: a stopping signal from now on
/// stops the writing promptly ([`pending`]; the files already written are
/// whole, the one being written is left out). The signals received so far
/// are forgotten: one that stopped the run itself is in its failure, and
/// the finished episodes must still be written. Commands that never call
/// this (experiments, recover) write their results whatever comes.
pub fn arm_outputs() {
    last().store(0, Ordering::SeqCst);
    OUTPUTS_ARMED.store(true, Ordering::SeqCst);
}

/// A stopping signal received since [`arm_outputs`], if it was called.
pub fn pending() -> Option<Stop> {
    if !OUTPUTS_ARMED.load(Ordering::SeqCst) {
        return None;
    }
    match last().load(Ordering::SeqCst) {
        0 => None,
        s => Some(Stop(s as i32)),
    }
}

/// The last stopping signal received since the handlers were installed
/// (whatever [`arm_outputs`] says): what `explore` passes on to its co-sim.
pub fn received() -> Option<Stop> {
    match last().load(Ordering::SeqCst) {
        0 => None,
        s => Some(Stop(s as i32)),
    }
}

/// A stopping signal, as the launcher reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stop(pub i32);

impl Stop {
    /// The signal received, if any; SIGINT when the flag was set otherwise
    /// (a test or an embedding program setting it directly).
    pub fn received(flag: &AtomicBool) -> Option<Stop> {
        if !flag.load(Ordering::SeqCst) {
            return None;
        }
        match last().load(Ordering::SeqCst) {
            0 => Some(Stop(SIGINT)),
            s => Some(Stop(s as i32)),
        }
    }

    /// The exit status: 128 + the signal's number (130, 143, 129).
    pub fn exit_code(self) -> i32 {
        128 + self.0
    }

    /// The signal as an I/O error, so that writing a result file can stop
    /// on it (see `files::stop_point`); [`Stop::of_error`] finds it again.
    pub fn into_error(self) -> std::io::Error {
        std::io::Error::other(self)
    }

    /// The stop inside an error made by [`Stop::into_error`].
    pub fn of_error(e: &std::io::Error) -> Option<Stop> {
        e.get_ref().and_then(|inner| inner.downcast_ref::<Stop>()).copied()
    }

    /// What stopped the run, in words.
    pub fn describe(self) -> &'static str {
        match self.0 {
            SIGINT => "interrupted (SIGINT, Ctrl-C)",
            SIGTERM => "terminated (SIGTERM)",
            SIGHUP => "hung up (SIGHUP)",
            _ => "stopped by a signal",
        }
    }
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.describe())
    }
}

impl std::error::Error for Stop {}

/// Passes the signal `stop` on to process `pid` by kill(2) (std offers only
/// SIGKILL; no helper process, which could not start under a process limit).
pub fn pass_on(stop: Stop, pid: u32) {
    if let (Ok(pid), Ok(signal)) = (i32::try_from(pid), nix::sys::signal::Signal::try_from(stop.0)) {
        let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), signal);
    }
}
