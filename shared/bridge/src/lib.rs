//! Runs one federate on another host. iceoryx2 is host-local; this bridge
//! carries exactly the samples of one role over one ordered, reliable zenoh
//! stream per direction (TCP, one explicit endpoint), so the clock and the
//! other federates stay on this host and the results are the same bytes
//! (docs/DISTRIBUTED.md, docs/DECISIONS.md).
//!
//! - [`near`]: `auvsim-bridge connect`, the role's process on this host;
//! - [`far`]: one session on the other host: its own iceoryx2 prefix, the
//!   real federate, and the clock's and peers' ends for it;
//! - [`serve`]: the other host's supervisor of sessions, which removes
//!   every process and file of a session however it ended;
//! - [`frame`] (sans-IO), [`raw`], [`files`], [`link`] below them.

pub mod far;
pub mod files;
pub mod frame;
pub mod link;
pub mod near;
pub mod raw;
pub mod serve;

/// How a bridge process fails: bad input (exit 2) or a failure (exit 1),
/// each with one message naming it.
#[derive(Debug)]
pub enum Failure {
    /// Bad arguments or a campaign this bridge cannot serve (exit 2).
    Input(String),
    /// Anything that failed while running (exit 1).
    Run(String),
}

impl Failure {
    /// The process's exit status for this failure.
    pub fn code(&self) -> i32 {
        match self {
            Failure::Input(_) => 2,
            Failure::Run(_) => 1,
        }
    }
    /// The one message that names the failure.
    pub fn message(&self) -> &str {
        match self {
            Failure::Input(m) | Failure::Run(m) => m,
        }
    }
}

/// The round of the clock's shutdown grant, once one was relayed (shared
/// by a bridge's two threads: the run's last done answers it).
#[derive(Default)]
pub struct Shutdown {
    seen: std::sync::atomic::AtomicBool,
    round: std::sync::atomic::AtomicU64,
}

impl Shutdown {
    /// Records that the shutdown grant of `round` was relayed.
    pub fn set(&self, round: u64) {
        use std::sync::atomic::Ordering::SeqCst;
        self.round.store(round, SeqCst);
        self.seen.store(true, SeqCst);
    }
    /// Whether a shutdown grant was relayed yet.
    pub fn seen(&self) -> bool {
        self.seen.load(std::sync::atomic::Ordering::SeqCst)
    }
    /// Whether a done of `round` answers the shutdown (a hello's round,
    /// u64::MAX, never does before one was seen).
    pub fn answered_by(&self, round: u64) -> bool {
        self.seen() && self.round.load(std::sync::atomic::Ordering::SeqCst) == round
    }
}
