//! The invariants the explorer checks, as a type: a violation names one,
//! the report lists them all (docs/FAULTS.md).

use serde::Serialize;
use std::fmt;

/// One invariant; written by its kebab-case name (`release-safe`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Invariant {
    /// the generated fault plan is accepted by the scenario checks
    ValidSchedule,
    /// no federate, host or scheduler panics
    NoPanic,
    /// the run never passes run.max_sim_time_s (simulated time stays bounded)
    NoLivelock,
    /// a run that fails ends with a failure the fault plan explains: `abort` after a kill, or every vehicle killed
    NamedFailure,
    /// every vehicle that is not lost reaches END in every finished episode
    ReachesEnd,
    /// a vehicle is lost only in or after the episode of a kill of it
    LossExplained,
    /// the planner releases a vehicle (`proceed`) only once every partner it waits for has listened at the rendezvous or is lost (holding one forever for a lost partner is `no-livelock`)
    ReleaseSafe,
    /// the statistics agree with the trace: wifi links and drops, satellite calls, replans, policy runs, planner releases
    Counters,
    /// no federate handles a message or timer its state does not expect (`unexpected` trace events)
    NoUnexpected,
    /// without current, no surviving vehicle finishes before it does without faults
    ZeroCurrentBound,
    /// the same schedule gives the same episodes.csv and trace twice (1 and 2 threads)
    Deterministic,
    /// the iceoryx2 co-sim gives the same exit status, episodes.csv and trace bytes as in process
    CosimIdentical,
    /// the co-sim leaves no process and no shared-memory file of the run behind
    CosimClean,
}

impl Invariant {
    /// Every invariant, in the order the report lists them.
    pub const ALL: [Invariant; 13] = [
        Invariant::ValidSchedule,
        Invariant::NoPanic,
        Invariant::NoLivelock,
        Invariant::NamedFailure,
        Invariant::ReachesEnd,
        Invariant::LossExplained,
        Invariant::ReleaseSafe,
        Invariant::Counters,
        Invariant::NoUnexpected,
        Invariant::ZeroCurrentBound,
        Invariant::Deterministic,
        Invariant::CosimIdentical,
        Invariant::CosimClean,
    ];

    /// The invariant's kebab-case name, as the report and reproducers write it.
    pub fn name(self) -> &'static str {
        match self {
            Invariant::ValidSchedule => "valid-schedule",
            Invariant::NoPanic => "no-panic",
            Invariant::NoLivelock => "no-livelock",
            Invariant::NamedFailure => "named-failure",
            Invariant::ReachesEnd => "reaches-end",
            Invariant::LossExplained => "loss-explained",
            Invariant::ReleaseSafe => "release-safe",
            Invariant::Counters => "counters",
            Invariant::NoUnexpected => "no-unexpected",
            Invariant::ZeroCurrentBound => "zero-current-bound",
            Invariant::Deterministic => "deterministic",
            Invariant::CosimIdentical => "cosim-identical",
            Invariant::CosimClean => "cosim-clean",
        }
    }

    /// What it asks, in words (the report's list).
    pub fn what(self) -> &'static str {
        match self {
            Invariant::ValidSchedule => "the generated fault plan is accepted by the scenario checks",
            Invariant::NoPanic => "no federate, host or scheduler panics",
            Invariant::NoLivelock => "the run never passes run.max_sim_time_s (simulated time stays bounded)",
            Invariant::NamedFailure => "a run that fails ends with a failure the fault plan explains: `abort` after a kill, or every vehicle killed",
            Invariant::ReachesEnd => "every vehicle that is not lost reaches END in every finished episode",
            Invariant::LossExplained => "a vehicle is lost only in or after the episode of a kill of it",
            Invariant::ReleaseSafe => "the planner releases a vehicle (`proceed`) only once every partner it waits for has listened at the rendezvous or is lost (holding one forever for a lost partner is `no-livelock`)",
            Invariant::Counters => "the statistics agree with the trace: wifi links and drops, satellite calls, replans, policy runs, planner releases",
            Invariant::NoUnexpected => "no federate handles a message or timer its state does not expect (`unexpected` trace events)",
            Invariant::ZeroCurrentBound => "without current, no surviving vehicle finishes before it does without faults",
            Invariant::Deterministic => "the same schedule gives the same episodes.csv and trace twice (1 and 2 threads)",
            Invariant::CosimIdentical => "the iceoryx2 co-sim gives the same exit status, episodes.csv and trace bytes as in process",
            Invariant::CosimClean => "the co-sim leaves no process and no shared-memory file of the run behind",
        }
    }
}

impl fmt::Display for Invariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_serialized_form_and_unique() {
        let mut seen = std::collections::BTreeSet::new();
        for i in Invariant::ALL {
            assert_eq!(serde_json::to_string(&i).unwrap(), format!("\"{}\"", i.name()));
            assert!(seen.insert(i.name()), "{i} twice");
        }
    }
}
