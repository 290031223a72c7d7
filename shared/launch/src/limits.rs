//! The machine's limits a co-sim team needs, checked before anything starts.
//!
//! A co-sim process holds file descriptors per federate of the team: the
//! clock a grant service (pub/sub and event) per federate and a connection
//! to every federate's done publisher, a gate or the planner an inbox
//! publisher per AUV, the launcher a pipe per child. A team too large for
//! `ulimit -n` would fail mid start-up with an iceoryx2 error far from the
//! cause; instead the launcher raises its soft limit to the hard one (the
//! children inherit it), as a shell's `ulimit -n $(ulimit -Hn)` would, and
//! refuses a team the hard limit cannot hold, naming the limit.

/// Descriptors a process of the run needs beyond those per federate (its
/// own node, the done and tap services, stdio, the run's files), measured
/// with a margin (BENCHMARKS.md §4).
pub const FDS_BASE: u64 = 64;

/// Descriptors per federate of the team in the process that holds most,
/// measured with a margin (BENCHMARKS.md §4).
pub const FDS_PER_FEDERATE: u64 = 8;

/// Descriptors the busiest process of a co-sim of `n_auvs` needs.
pub fn fds_needed(n_auvs: usize) -> u64 {
    FDS_BASE + FDS_PER_FEDERATE * auvsim_core::ids::Role::all(n_auvs).len() as u64
}

/// The largest team `limit` descriptors per process allow.
pub fn max_auvs_for(limit: u64) -> usize {
    let feds = limit.saturating_sub(FDS_BASE) / FDS_PER_FEDERATE;
    (feds as usize).saturating_sub(auvsim_core::ids::Role::FIXED.len())
}

/// Raises the soft open-file limit to the hard one if the team needs more,
/// and refuses (the message) a team the hard limit cannot hold.
pub fn ensure_open_files(n_auvs: usize) -> Result<(), String> {
    let need = fds_needed(n_auvs);
    use nix::sys::resource::{getrlimit, setrlimit, Resource};
    let Ok((soft, hard)) = getrlimit(Resource::RLIMIT_NOFILE) else {
        return Ok(()); // unknown: the run names whatever fails
    };
    if soft >= need {
        return Ok(());
    }
    if hard < need {
        return Err(format!(
            "open files: a co-sim of {n_auvs} AUVs needs about {need} file descriptors per process, but the hard \
             limit (`ulimit -Hn`, RLIMIT_NOFILE) is {hard}, which allows at most {} AUVs; raise it, use a smaller \
             team, or run in process (`--transport inproc`)",
            max_auvs_for(hard)
        ));
    }
    if let Err(e) = setrlimit(Resource::RLIMIT_NOFILE, need.max(soft), hard) {
        return Err(format!(
            "open files: a co-sim of {n_auvs} AUVs needs about {need} file descriptors per process; the soft \
             limit (`ulimit -n`) is {soft} and could not be raised: {e}"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limit_and_the_largest_team_agree() {
        for n in [2, 60, 250] {
            assert!(max_auvs_for(fds_needed(n)) >= n);
            assert!(max_auvs_for(fds_needed(n) - 1) < n);
        }
        assert_eq!(max_auvs_for(0), 0);
    }
}
