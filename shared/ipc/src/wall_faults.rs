//! The fault plan's wall-clock faults as the clock plays them: a `pause`
//! becomes a line to the launcher (which SIGSTOPs the process), a `slow`
//! a delay the clock adds to its own rounds or sends in a federate's grant
//! header. Each fires once, in the round its episode reaches its time.
//! Wall time only: no result depends on them (docs/FAULTS.md).

use super::control::{ClockLine, ControlOut};
use auvsim_core::campaign::Campaign;
use auvsim_core::clock::{Round, Scheduler};
use auvsim_core::scenario::{FaultTarget, WallFaultKind};
use std::collections::BTreeSet;
use std::time::Duration;

/// The wall-clock faults fired so far and the delays they set.
pub struct WallFaults {
    /// Whether the campaign has any (without, the clock pipelines).
    any: bool,
    /// (cell, index in the cell's `wall_faults`) of those fired.
    fired: BTreeSet<(u32, usize)>,
    /// Per federate, µs added to each of its steps (sent in its grant).
    delays_us: Vec<u64>,
    /// What the clock adds to each of its own rounds.
    clock_delay: Duration,
}

impl WallFaults {
    /// None fired yet, for a co-sim of `n_feds` federates.
    pub(crate) fn new(campaign: &Campaign, n_feds: usize) -> Self {
        WallFaults {
            any: campaign.cells.iter().any(|c| !c.scenario.wall_faults.is_empty()),
            fired: BTreeSet::new(),
            delays_us: vec![0; n_feds],
            clock_delay: Duration::ZERO,
        }
    }

    /// Whether the campaign has any wall-clock fault (without, the clock pipelines).
    pub(crate) fn any(&self) -> bool {
        self.any
    }

    /// The delay federate `index` gets in its grants, µs.
    pub fn delay_us(&self, index: usize) -> u64 {
        self.delays_us[index]
    }

    /// What the clock adds to each of its own rounds (a `slow` of the clock).
    pub(crate) fn clock_delay(&self) -> Duration {
        self.clock_delay
    }

    /// Fires the faults whose episode `round` reaches their time.
    pub fn fire(&mut self, campaign: &Campaign, scheduler: &Scheduler, round: &Round, control: &mut ControlOut) {
        if !self.any {
            return;
        }
        for e in round.entries.iter().flatten() {
            let Some((cell, episode)) = scheduler.slot_of(e.slot) else { continue };
            for (k, f) in campaign.cell(cell).scenario.wall_faults.iter().enumerate() {
                if f.episode != episode || f.at_us > e.at.us || !self.fired.insert((cell, k)) {
                    continue;
                }
                match f.kind {
                    WallFaultKind::Pause { seconds } => {
                        control.send(ClockLine::Pause { target: f.target.to_string(), seconds })
                    }
                    WallFaultKind::Slow { millis } => {
                        let d = Duration::try_from_secs_f64(millis / 1000.0).unwrap_or(Duration::MAX);
                        match f.target {
                            FaultTarget::Clock => self.clock_delay = d,
                            FaultTarget::Federate(r) => {
                                self.delays_us[r.id().index()] = d.as_micros().min(u64::MAX as u128) as u64
                            }
                        }
                    }
                }
            }
        }
    }
}
