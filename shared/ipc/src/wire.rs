//! What travels between the clock and the federate processes, besides the
//! federates' own messages: per round, one grant sample to each woken
//! federate (a slice of [`GrantEntry`], one or two per episode slot) and one
//! done sample back (a slice of [`Report`]).

use auvsim_core::ids::FedId;
use iceoryx2::prelude::ZeroCopySend;

pub use auvsim_core::clock::{GrantEntry, GrantKind, Report};

/// Header of a grant sample.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
pub struct GrantHeader {
    pub round: u64,
    /// Exit after answering (the entries are empty).
    pub shutdown: bool,
    /// Wall microseconds to stall before answering (the fault plan's `slow`).
    pub delay_us: u64,
}

/// Header of a done sample.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
pub struct DoneHeader {
    pub from: FedId,
    pub round: u64,
}

/// The round number of the start-up hello.
pub const HELLO_ROUND: u64 = u64::MAX;
