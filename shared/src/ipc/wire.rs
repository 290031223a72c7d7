//! Control messages between the clock and the federate processes.

use crate::ids::FedId;
use crate::time::Instant;
use iceoryx2::prelude::ZeroCopySend;

/// What a grant asks of a federate.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
pub enum GrantKind {
    /// Reset for episode `episode` at time zero.
    Begin { episode: u32 },
    /// Handle everything due at the grant's instant.
    Advance,
    /// The episode is over: record its statistics.
    End,
    /// Exit.
    Shutdown,
}

/// Clock → one federate.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
pub struct GrantMsg {
    pub round: u64,
    pub at: Instant,
    pub kind: GrantKind,
}

/// Federate → clock, after every grant (and once at start-up, as a hello).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
pub struct DoneMsg {
    pub from: FedId,
    pub round: u64,
    pub has_next: bool,
    /// The federate's own next event, if `has_next`.
    pub next: Instant,
    /// Bitmask of the federates it sent messages to in this grant.
    pub sent_to: u64,
}

/// The round number of the start-up hello.
pub const HELLO_ROUND: u64 = u64::MAX;
