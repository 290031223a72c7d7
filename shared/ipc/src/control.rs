//! The clock's control channel to the launcher: one line per message on the
//! clock's stdout, written and parsed here only, so the two ends can never
//! disagree. The launcher speaks back with one signal: SIGTERM asks the clock
//! to end the run in order (every federate flushes and exits).

use auvsim_core::ids::Role;
use std::io::Write;

/// What the clock tells the launcher.
#[derive(Clone, Debug, PartialEq)]
pub enum ClockLine {
    /// Its services exist: the federates may start.
    Ready,
    /// It is making progress (sent at least every [`heartbeat`] while it
    /// runs): the launcher's watchdog of the clock itself.
    Alive,
    /// The first rounds (where every process maps its peers' shared
    /// memory) are over: from now on a round's budget applies to the
    /// clock's silence too.
    Running,
    /// This many episodes finished in a round (progress only, never a
    /// result): one line per round, not per episode.
    Episodes(u32),
    /// Every episode of this cell finished.
    Cell(u32),
    /// The fault plan: SIGSTOP this process (`clock` or a role) for wall seconds.
    Pause {
        /// `clock`, or a role (`auv:2`).
        target: String,
        /// How long, wall seconds.
        seconds: f64,
    },
    /// The fault plan: SIGKILL the role's process and start a fresh one.
    Restart(Role),
    /// The fault plan: the role is lost; kill its process for good.
    Kill(Role),
    /// The rounds are over (at the end or after a failure): the clock now
    /// tells every federate to shut down. A federate that exits before this
    /// line, whatever its status, ended the run by itself.
    Ending,
}

impl std::fmt::Display for ClockLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ClockLine::Ready => write!(f, "READY"),
            ClockLine::Alive => write!(f, "ALIVE"),
            ClockLine::Running => write!(f, "RUNNING"),
            ClockLine::Episodes(n) => write!(f, "EPISODES {n}"),
            ClockLine::Cell(c) => write!(f, "CELL {c}"),
            ClockLine::Pause { target, seconds } => write!(f, "FAULT pause {target} {seconds}"),
            ClockLine::Restart(r) => write!(f, "FAULT restart {r}"),
            ClockLine::Kill(r) => write!(f, "FAULT kill {r}"),
            ClockLine::Ending => write!(f, "ENDING"),
        }
    }
}

impl std::str::FromStr for ClockLine {
    type Err = String;
    fn from_str(line: &str) -> Result<Self, String> {
        let words: Vec<&str> = line.split_whitespace().collect();
        let role = |s: &str| s.parse::<Role>().map_err(|e| format!("clock line `{line}`: {e}"));
        match words.as_slice() {
            ["READY"] => Ok(ClockLine::Ready),
            ["ALIVE"] => Ok(ClockLine::Alive),
            ["RUNNING"] => Ok(ClockLine::Running),
            ["ENDING"] => Ok(ClockLine::Ending),
            ["EPISODES", n] => {
                n.parse().map(ClockLine::Episodes).map_err(|_| format!("clock line `{line}`: bad count"))
            }
            ["CELL", c] => c.parse().map(ClockLine::Cell).map_err(|_| format!("clock line `{line}`: bad cell")),
            ["FAULT", "pause", target, secs] => match secs.parse::<f64>() {
                Ok(seconds) if seconds.is_finite() && seconds >= 0.0 => {
                    Ok(ClockLine::Pause { target: target.to_string(), seconds })
                }
                _ => Err(format!("clock line `{line}`: bad pause duration")),
            },
            ["FAULT", "restart", r] => role(r).map(ClockLine::Restart),
            ["FAULT", "kill", r] => role(r).map(ClockLine::Kill),
            _ => Err(format!("unknown clock line `{line}`")),
        }
    }
}

/// How often the clock says [`ClockLine::Alive`] for a round budget: five
/// times per budget, so one late line never trips the watchdog.
pub fn heartbeat(round_budget: std::time::Duration) -> std::time::Duration {
    (round_budget / 5).clamp(std::time::Duration::from_millis(1), std::time::Duration::from_millis(200))
}

/// The clock's end of the channel. A launcher that is gone cannot be told
/// anything: writes then fail quietly and the clock's parent check ends the
/// run in order.
pub struct ControlOut {
    out: std::io::Stdout,
    every: std::time::Duration,
    last: std::time::Instant,
}

impl ControlOut {
    /// The channel on stdout, with the heartbeat of `round_budget` ([`heartbeat`]).
    pub(crate) fn new(round_budget: std::time::Duration) -> Self {
        ControlOut { out: std::io::stdout(), every: heartbeat(round_budget), last: std::time::Instant::now() }
    }

    /// Writes one line and flushes it (a write to a gone launcher fails quietly).
    pub(crate) fn send(&mut self, line: ClockLine) {
        let mut out = self.out.lock();
        let _ = writeln!(out, "{line}").and_then(|_| out.flush());
        self.last = std::time::Instant::now();
    }

    /// Says `Alive` if nothing was said for a heartbeat.
    pub fn alive(&mut self) {
        if self.last.elapsed() >= self.every {
            self.send(ClockLine::Alive);
        }
    }

    /// How often it says [`ClockLine::Alive`].
    pub(crate) fn heartbeat(&self) -> std::time::Duration {
        self.every
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_line_parses_back_to_itself() {
        let lines = [
            ClockLine::Ready,
            ClockLine::Alive,
            ClockLine::Running,
            ClockLine::Episodes(1),
            ClockLine::Episodes(4096),
            ClockLine::Cell(7),
            ClockLine::Pause { target: "clock".into(), seconds: 1.5 },
            ClockLine::Pause { target: "auv:2".into(), seconds: 0.25 },
            ClockLine::Restart(Role::Auv(3)),
            ClockLine::Kill(Role::Planner),
            ClockLine::Ending,
        ];
        for l in lines {
            assert_eq!(l.to_string().parse::<ClockLine>(), Ok(l.clone()), "{l}");
        }
        assert!("FAULT pause wifi inf".parse::<ClockLine>().is_err());
        assert!("FAULT kill auv:x".parse::<ClockLine>().is_err());
        assert!("HELLO".parse::<ClockLine>().is_err());
    }
}
