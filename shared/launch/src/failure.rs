//! How a command fails: one [`Failure`] with its exit status and one clear
//! message, for every command of the launcher and the benchmarks.
//!
//! Exit statuses: [`EXIT_FAILED`] (1) a run or command that failed, named;
//! [`EXIT_BAD_INPUT`] (2) input refused before anything ran; a stopping
//! signal 128 + its number (130 SIGINT, 143 SIGTERM, 129 SIGHUP; see
//! [`crate::signals::Stop`]).

use crate::signals::Stop;

/// Exit status of a run or command that failed.
pub const EXIT_FAILED: i32 = 1;
/// Exit status of input refused before anything ran.
pub const EXIT_BAD_INPUT: i32 = 2;

/// A command's failure: its exit status and one clear message.
#[derive(Debug)]
pub struct Failure {
    /// The exit status: [`EXIT_FAILED`], [`EXIT_BAD_INPUT`] or 128 + a signal.
    pub code: i32,
    /// What failed, for the user.
    pub message: String,
}

impl Failure {
    /// Ended by a stopping signal: 128 + its number, the signal named.
    pub fn stopped(stop: Stop) -> Failure {
        Failure { code: stop.exit_code(), message: stop.describe().into() }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Failure {}

/// Input refused before anything ran (exit 2).
pub fn bad_input(message: impl Into<String>) -> Failure {
    Failure { code: EXIT_BAD_INPUT, message: message.into() }
}

/// A run or command that failed (exit 1).
pub fn failed(message: impl Into<String>) -> Failure {
    Failure { code: EXIT_FAILED, message: message.into() }
}
