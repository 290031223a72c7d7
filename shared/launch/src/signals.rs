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
