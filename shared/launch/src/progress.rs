//! The progress bar of a run: episodes done, and an ETA only once it rests
//! on measurements.

use indicatif::{ProgressBar, ProgressStyle};

pub(crate) fn progress_bar(episodes: u64, quiet: bool) -> ProgressBar {
    if quiet || episodes < 2 {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(episodes);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} episodes {pos}/{len} [{bar:30}] {per_sec}{honest_eta}")
            .map(|s| s.with_key("honest_eta", honest_eta))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// The progress bar's ETA, from the bar's own counts and clock.
fn honest_eta(state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write) {
    if let Some(eta) = eta_text(state.pos(), state.len(), state.elapsed()) {
        let _ = w.write_str(&eta);
    }
}

/// The ETA text for `done` of `total` episodes after `elapsed`, or `None`
/// until it rests on measurements: at least 2 episodes done and 2 s elapsed
/// (before that any estimate is a guess, e.g. `eta 8m` for a run that takes
/// 1 s). The estimate is the mean time per episode so far times the episodes
/// left. Time comes in as an argument, so it is tested without a clock.
fn eta_text(done: u64, total: Option<u64>, elapsed: std::time::Duration) -> Option<String> {
    const MIN_DONE: u64 = 2;
    const MIN_ELAPSED: std::time::Duration = std::time::Duration::from_secs(2);
    if done < MIN_DONE || elapsed < MIN_ELAPSED {
        return None;
    }
    let left = total?.saturating_sub(done);
    // try_: a campaign too long for a Duration shows no ETA rather than panicking.
    let eta = std::time::Duration::try_from_secs_f64(elapsed.as_secs_f64() * left as f64 / done as f64).ok()?;
    Some(format!(" eta {:#}", indicatif::HumanDuration(eta)))
}

#[cfg(test)]
mod tests {
    use super::eta_text;
    use std::time::Duration;

    #[test]
    fn the_eta_is_hidden_until_two_episodes_and_two_seconds_are_measured() {
        let s = Duration::from_secs;
        // Too few episodes, however long it ran; too short, however many finished.
        for (done, elapsed) in [(0, s(0)), (0, s(100)), (1, s(3600)), (2, Duration::from_millis(1999)), (500, s(1))] {
            assert_eq!(eta_text(done, Some(1000), elapsed), None, "{done} episodes after {elapsed:?}");
        }
        // A bar without a length has nothing to estimate.
        assert_eq!(eta_text(10, None, s(10)), None);
    }

    #[test]
    fn the_eta_is_the_mean_time_per_episode_times_the_episodes_left() {
        let s = Duration::from_secs;
        assert_eq!(eta_text(2, Some(10), s(2)).as_deref(), Some(" eta 8s"));
        assert_eq!(eta_text(10, Some(100), s(20)).as_deref(), Some(" eta 3m"));
        assert_eq!(eta_text(1000, Some(3000), s(1800)).as_deref(), Some(" eta 60m"));
        // Done (or past the length): nothing left.
        assert_eq!(eta_text(20, Some(20), s(5)).as_deref(), Some(" eta 0s"));
        assert_eq!(eta_text(25, Some(20), s(5)).as_deref(), Some(" eta 0s"));
        // Far too long for a Duration: no ETA rather than a panic.
        assert_eq!(eta_text(2, Some(u64::MAX), s(u64::MAX / 4)), None);
    }
}
