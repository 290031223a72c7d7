//! Telling the CPU which slot comes next.
//!
//! A co-sim process handles a few hundred episode slots per round out of
//! thousands in flight, and eight other processes run on the same cores in
//! between: the slot's federate is rarely still in cache. A profile of an
//! AUV process (BENCHMARKS.md §12) put three quarters of `Auv::advance` on
//! its first load of the federate. The grant lists every slot of the round
//! up front, so the host can ask for the next slots' memory while it works
//! on this one. A hint only: it changes no result and is a no-op where the
//! CPU has no such instruction.

/// Which part of an episode slot's state to ask for: its record in the
/// slots' array first (address arithmetic, no load), then, a few entries
/// later when the record is near, what the record points at.
#[derive(Clone, Copy, Debug)]
pub enum Stage {
    /// The slot's record in the slots' array.
    Record,
    /// What the record points at.
    Contents,
}

/// How many entries (or reports) ahead of the one being handled a slot is
/// asked for: about one entry's work is a DRAM load's latency. 4 and 8
/// measured alike on fig. 5 (BENCHMARKS.md §12).
pub const AHEAD: usize = 4;

/// Bytes of one cache line on the CPUs this runs on.
const LINE: usize = 64;

/// Starts loading `lines` cache lines from `p` (a hint; never faults).
#[inline(always)]
pub fn lines<T: ?Sized>(p: *const T, lines: usize) {
    let p = p as *const u8;
    for i in 0..lines {
        hint(p.wrapping_add(i * LINE));
    }
}

#[inline(always)]
fn hint(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: PREFETCH loads nothing architecturally and never faults,
    // whatever the address; SSE is part of every x86_64 CPU.
    unsafe {
        core::arch::x86_64::_mm_prefetch(p as *const i8, core::arch::x86_64::_MM_HINT_T0)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
