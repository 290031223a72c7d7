//! Wall and CPU time of a process, for the timing record (never a result).
//! This reads the OS clock, so it lives with the transports, not in the core.

use auvsim_core::timing::ProcessTiming;

/// CPU seconds (user + system) this process has used so far, at
/// microsecond resolution (`getrusage`; /proc's ticks are 10 ms, too coarse
/// for short runs).
pub fn cpu_seconds() -> Option<f64> {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes the struct it is given and nothing else.
    let ok = unsafe { libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr()) } == 0;
    // SAFETY: zero-initialised, and filled in by getrusage on success.
    let u = unsafe { usage.assume_init() };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 / 1e6;
    ok.then(|| secs(u.ru_utime) + secs(u.ru_stime))
}

/// Busy and waiting wall time of a process's loop, accumulated. Shared
/// borrows suffice (the clock waits inside closures it calls many times).
#[derive(Clone, Debug)]
pub struct BusyWait {
    started: std::time::Instant,
    wait: std::cell::Cell<std::time::Duration>,
}

impl Default for BusyWait {
    fn default() -> Self {
        BusyWait { started: std::time::Instant::now(), wait: Default::default() }
    }
}

impl BusyWait {
    /// Runs `f` counting its wall time as waiting.
    pub fn waiting<T>(&self, f: impl FnOnce() -> T) -> T {
        let t0 = std::time::Instant::now();
        let out = f();
        self.add_wait(t0.elapsed());
        out
    }

    /// Counts time spent waiting elsewhere (the clock's real-time pacing).
    pub fn add_wait(&self, d: std::time::Duration) {
        self.wait.set(self.wait.get() + d);
    }

    /// The process's timing so far, as `name`: busy = wall time since it started − waiting.
    pub(crate) fn report(&self, name: &str) -> ProcessTiming {
        let wait = self.wait.get();
        ProcessTiming {
            name: name.to_string(),
            busy_s: self.started.elapsed().saturating_sub(wait).as_secs_f64(),
            wait_s: wait.as_secs_f64(),
            cpu_s: cpu_seconds(),
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn cpu_time_has_microsecond_resolution() {
        let t0 = super::cpu_seconds().expect("getrusage");
        // About 3 ms of work: visible at µs resolution, zero at /proc's 10 ms ticks.
        let until = std::time::Instant::now() + std::time::Duration::from_millis(3);
        let mut x = 0u64;
        while std::time::Instant::now() < until {
            x = x.wrapping_add(1);
        }
        let t1 = super::cpu_seconds().unwrap();
        assert!(t1 > t0 && x > 0, "{t0} → {t1}");
        assert!(t1 - t0 < 1.0);
    }
}
