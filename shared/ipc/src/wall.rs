//! Wall and CPU time of a process, for the timing record (never a result).
//! This reads the OS clock, so it lives with the transports, not in the core.

use auvsim_core::timing::ProcessTiming;

/// CPU seconds (user + system) this process has used so far, if /proc says.
pub fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which may hold spaces) start after ')'.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // USER_HZ is 100 on every Linux this runs on.
    Some((utime + stime) / 100.0)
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

    pub fn report(&self, name: &str) -> ProcessTiming {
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
    fn cpu_time_is_read_from_proc() {
        let t = super::cpu_seconds().expect("Linux /proc");
        assert!(t >= 0.0);
    }
}
