//! Wait modes: how a process waits for its next message.
//!
//! - `block` (default): sleep in a WaitSet on an iceoryx2 event; costs no CPU
//!   while idle, one wake-up (~10–90 µs on these VMs) per message.
//! - `spin`: poll the subscriber in a loop; ~1.5 µs latency, burns a core per
//!   process even when idle; senders skip the notification syscall.
//! - `hybrid`: spin for [`HYBRID_SPIN`], then block; senders always notify.

use super::services::Srv;
use super::Ctx;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

/// How a process waits for its next message (`--wait`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WaitMode {
    /// Sleep on an iceoryx2 event: no CPU while idle, a wake-up per message.
    Block,
    /// Poll in a loop: lowest latency, a busy core per process.
    Spin,
    /// Spin for 50 µs, then block.
    Hybrid,
}

impl WaitMode {
    /// The name `--wait` takes.
    pub fn name(self) -> &'static str {
        match self {
            WaitMode::Block => "block",
            WaitMode::Spin => "spin",
            WaitMode::Hybrid => "hybrid",
        }
    }

    /// Whether senders must notify the receiver's event.
    pub fn notifies(self) -> bool {
        self != WaitMode::Spin
    }
}

/// How long `hybrid` spins before it blocks.
pub const HYBRID_SPIN: Duration = Duration::from_micros(50);
/// How often a blocked process wakes to check that its launcher still lives
/// (and, should a wake-up still be lost, the longest it can cost).
const IDLE_CHECK: Duration = Duration::from_millis(50);

/// Waits on one listener in the configured mode.
pub struct Waiter<'a, 'ws, 'att> {
    /// How to wait.
    pub mode: WaitMode,
    /// The waitset the listener is attached to.
    pub waitset: &'ws WaitSet<Srv>,
    /// The listener's attachment to `waitset`.
    pub guard: &'a WaitSetGuard<'ws, 'att, Srv>,
    /// The event listener that wakes the process.
    pub listener: &'att Listener<Srv>,
}

impl Waiter<'_, '_, '_> {
    /// Returns the first `Some` of `poll`, or `None` once `budget` has passed.
    /// `idle` runs now and then while nothing arrives (e.g. to notice that the
    /// launcher died); its error ends the wait.
    pub fn until<T>(
        &self,
        mut poll: impl FnMut() -> anyhow::Result<Option<T>>,
        budget: Duration,
        idle: &mut dyn FnMut() -> anyhow::Result<()>,
    ) -> anyhow::Result<Option<T>> {
        let start = Instant::now();
        let mut spins: u32 = 0;
        loop {
            if let Some(x) = poll()? {
                return Ok(Some(x));
            }
            let elapsed = start.elapsed();
            if elapsed >= budget {
                return Ok(None);
            }
            let spinning = match self.mode {
                WaitMode::Spin => true,
                WaitMode::Hybrid => elapsed < HYBRID_SPIN,
                WaitMode::Block => false,
            };
            if spinning {
                spins = spins.wrapping_add(1);
                if spins.is_multiple_of(1 << 16) {
                    idle()?;
                }
                std::hint::spin_loop();
                continue;
            }
            // Reset iceoryx2's notification state before sleeping. Its event
            // keeps an "already notified" flag; a drain that races with a
            // notifier can consume the wake-up datagram while the flag stays
            // set, and every later notify is then skipped, so the listener
            // would only ever wake by timeout. `try_wait` clears the flag;
            // the poll after it catches a sample whose notify was skipped.
            let _ = self.listener.try_wait(|_| {});
            if let Some(x) = poll()? {
                return Ok(Some(x));
            }
            let mut woke = false;
            let timeout = IDLE_CHECK.min(budget - elapsed);
            self.waitset
                .wait_and_process_once_with_timeout(
                    |id| {
                        if id.has_event_from(self.guard) {
                            woke = true;
                            // Drain, or the WaitSet stays readable and spins.
                            let _ = self.listener.try_wait(|_| {});
                        }
                        CallbackProgression::Continue
                    },
                    timeout,
                )
                .ctx("wait for event")?;
            if !woke {
                idle()?;
            }
        }
    }
}

/// A WaitSet with iceoryx2's signal handling off.
pub fn waitset() -> anyhow::Result<WaitSet<Srv>> {
    WaitSetBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<Srv>().ctx("create waitset")
}
