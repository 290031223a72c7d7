//! The iceoryx2 transport: every federate in its own OS process, talking over
//! zero-copy shared memory.
//!
//! **Invariant:** this crate moves messages and wakes processes; it decides
//! nothing about the simulation (that is `auvsim-core`). It owns the
//! processes' hosts (`clock_host`, `federate_host`), the services and wait
//! modes, the part files and their merge, and the cleanup of a run's files. This layer is thin on purpose: it encodes the
//! model's messages into the `#[repr(C)]` wire structs of `wire.rs` and back
//! exactly (`codec.rs`), and wakes processes with iceoryx2 events; all
//! semantics live in the sans-IO federates and the clock.

pub mod cleanup;
pub mod clock_host;
pub mod codec;
pub mod contract;
pub mod control;
pub mod federate_host;
pub mod identity;
pub mod inbound;
pub mod logging;
pub mod outbound;
pub mod ownership;
pub mod parts;
pub mod record;
pub mod root_folder;
pub mod services;
pub mod tap;
pub mod timeline;
pub mod wait;
pub mod wall;
pub mod wall_faults;
pub mod wire;

/// Turns any iceoryx2 error (they are `Debug`) into an `anyhow` error with context.
pub trait Ctx<T> {
    /// The error, if any, as an `anyhow` error prefixed with `what`.
    fn ctx(self, what: &str) -> anyhow::Result<T>;
}

impl<T, E: std::fmt::Debug> Ctx<T> for Result<T, E> {
    fn ctx(self, what: &str) -> anyhow::Result<T> {
        self.map_err(|e| anyhow::anyhow!("{what}: {e:?}"))
    }
}
