//! Greedy shrinking of a failing schedule: fewest faults, fewest episodes,
//! earliest times, shortest windows, each step kept only if the schedule
//! still fails the same invariant.

use super::schedule::{at_s, secs, until_s, Schedule};
use auvsim_core::scenario::FaultKind;

/// Shrinks `s` while `fails` holds, calling it at most `budget` times.
pub fn shrink(s: &Schedule, budget: usize, fails: &mut dyn FnMut(&Schedule) -> bool) -> (Schedule, usize) {
    let mut best = s.clone();
    let mut calls = 0usize;
    let mut try_it = |cand: Schedule, best: &mut Schedule, calls: &mut usize| -> bool {
        if *calls >= budget || cand == *best {
            return false;
        }
        *calls += 1;
        if fails(&cand) {
            *best = cand;
            true
        } else {
            false
        }
    };
    // 1. Fewest faults: drop one at a time until none can go.
    let mut changed = true;
    while changed {
        changed = false;
        let mut k = 0;
        while k < best.faults.len() {
            let mut cand = best.clone();
            cand.faults.remove(k);
            if try_it(cand, &mut best, &mut calls) {
                changed = true;
            } else {
                k += 1;
            }
        }
    }
    // 2. Fewest episodes: everything in episode 0 of a one-episode run, else
    //    only as many episodes as the faults need.
    if best.episodes > 1 {
        let mut cand = best.clone();
        cand.episodes = 1;
        for f in &mut cand.faults {
            if f.episode.is_some() {
                f.episode = Some(0);
            }
        }
        if !try_it(cand, &mut best, &mut calls) {
            let lowest = best.faults.iter().filter_map(|f| f.episode).min().unwrap_or(0);
            let mut cand = best.clone();
            for f in &mut cand.faults {
                if let Some(e) = f.episode.as_mut() {
                    *e -= lowest;
                }
            }
            let needed = cand.faults.iter().filter_map(|f| f.episode).max().map_or(1, |e| e + 1);
            cand.episodes = cand.episodes.min(needed.max(1));
            try_it(cand, &mut best, &mut calls);
        }
    }
    // 3. Earliest times (a window keeps its length), then shortest windows.
    for k in 0..best.faults.len() {
        let Some(at) = at_s(&best.faults[k]) else { continue };
        let low = if best.faults[k].kind() == Some(FaultKind::Restart) { 1 } else { 0 };
        let moved = |best: &Schedule, to: u64| {
            let mut cand = best.clone();
            let f = &mut cand.faults[k];
            let length = until_s(f).map(|u| u - at_s(f).unwrap_or(0));
            f.at = Some(secs(to));
            if let Some(len) = length {
                f.until = Some(secs(to + len));
            }
            cand
        };
        if at > low && !try_it(moved(&best, low), &mut best, &mut calls) {
            // It fails at `hi`, not at `lo`.
            let (mut lo, mut hi) = (low, at);
            while hi - lo > 1 && calls < budget {
                let mid = lo + (hi - lo) / 2;
                if try_it(moved(&best, mid), &mut best, &mut calls) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
        }
        let Some(until) = until_s(&best.faults[k]) else { continue };
        let at = at_s(&best.faults[k]).unwrap_or(0);
        let (mut lo, mut hi) = (at + 1, until);
        while hi > lo && calls < budget {
            let mid = lo + (hi - lo) / 2;
            let mut cand = best.clone();
            cand.faults[k].until = Some(secs(mid));
            if try_it(cand, &mut best, &mut calls) {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
    }
    (best, calls)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::schedule::{generate, Space};

    fn space() -> Space {
        Space {
            n_auvs: 2,
            horizon_s: 34_000.0,
            satellite: true,
            restarts: true,
            max_episodes: 3,
            max_faults: 5,
            restartable: Vec::new(),
        }
    }

    #[test]
    fn schedules_derive_from_seed_and_index_only() {
        let sp = space();
        assert_eq!(generate(7, 3, &sp), generate(7, 3, &sp));
        assert_ne!(generate(7, 3, &sp).faults, generate(7, 4, &sp).faults);
        assert_ne!(generate(7, 3, &sp).faults, generate(8, 3, &sp).faults);
    }

    #[test]
    fn shrinking_keeps_the_failing_fault_at_its_earliest_time_in_one_episode() {
        // The "bug": a kill of auv:2 at 1000 s or later, in any episode.
        let mut k = 0;
        let s = loop {
            let s = generate(1, k, &space());
            if s.faults.len() >= 3
                && s.episodes > 1
                && s.faults.iter().any(|f| f.kind() == Some(FaultKind::Kill) && at_s(f) >= Some(1000))
            {
                break s;
            }
            k += 1;
        };
        let mut fails = |c: &Schedule| {
            c.faults
                .iter()
                .any(|f| f.kind() == Some(FaultKind::Kill) && f.target == s_target(&s) && at_s(f).unwrap_or(0) >= 1000)
        };
        let (min, runs) = shrink(&s, 200, &mut fails);
        assert_eq!(min.faults.len(), 1, "{min:?}");
        assert_eq!(at_s(&min.faults[0]), Some(1000), "{min:?}");
        assert_eq!((min.episodes, min.faults[0].episode), (1, Some(0)), "{min:?}");
        assert!(runs <= 200);
    }

    fn s_target(s: &Schedule) -> String {
        s.faults.iter().find(|f| f.kind() == Some(FaultKind::Kill) && at_s(f) >= Some(1000)).unwrap().target.clone()
    }
}
