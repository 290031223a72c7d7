//! What a launch may ask for, checked before any folder or file is made:
//! the flags, the size of the campaign, `--live`, and the outside programs
//! (a file runs no code unasked). A refusal is bad input (exit 2).

use crate::args::{ExecArgs, Transport};
use crate::{bad_input, limits, Failure};
use auvsim_core::campaign::Campaign;
use std::collections::BTreeMap;

/// Limits on what a launch may ask for: beyond them a machine runs out of
/// memory or threads long before a result (refused with exit 2).
pub const MAX_THREADS: usize = 256;
/// Episodes per launch; their records are held until the outputs are written.
pub const MAX_EPISODES: u64 = 10_000_000;
/// Traced episodes per launch (`trace.jsonl`, `tracks.csv`: every event is held until written).
pub const MAX_TRACED_EPISODES: u64 = 200_000;
/// Round budget bounds, ms.
pub const ROUND_TIMEOUT_MS: std::ops::RangeInclusive<u64> = 10..=3_600_000;
/// `--rt-factor` bounds: below, a simulated second takes over 11 wall days.
pub const RT_FACTOR: std::ops::RangeInclusive<f64> = 1e-6..=1e12;
/// The longest `--prefix`: it starts every shared-memory file name of the run.
pub const MAX_PREFIX: usize = 64;
/// The longest run of non-blank characters an `error:` line shows whole.
pub const MAX_SHOWN_WORD: usize = 200;
/// The flag that lets a file's `[federates]` commands run.
pub const ALLOW_FEDERATES: &str = "--allow-federates";

/// The outside programs of a run: the scenario's `[federates]` (the same in
/// every cell), then `--federate` flags over them. A command that comes only
/// from a file is refused unless `--allow-federates` asks for it: a file
/// runs no code unasked.
pub fn external_federates(campaign: &Campaign, exec: &ExecArgs) -> Result<BTreeMap<String, String>, Failure> {
    let mut map = campaign.cells.first().map(|c| c.scenario.federates.clone()).unwrap_or_default();
    if campaign.cells.iter().any(|c| c.scenario.federates != map) {
        return Err(bad_input("[federates]: every cell of a campaign must name the same outside programs"));
    }
    let from_file = map.clone();
    let mut explicit = std::collections::BTreeSet::new();
    for flag in &exec.federates {
        let Some((role, command)) = flag.split_once('=') else {
            return Err(bad_input(format!(
                "--federate `{flag}`: expected ROLE=COMMAND (e.g. ocean=\"python3 ocean.py\")"
            )));
        };
        let one = BTreeMap::from([(role.trim().to_string(), command.to_string())]);
        let checked = auvsim_core::scenario::resolve_federates(one, campaign.max_auvs())
            .map_err(|e| bad_input(format!("--federate: {}", e.0)))?;
        explicit.extend(checked.keys().cloned());
        map.extend(checked);
    }
    if !exec.allow_federates {
        // What the command line names is asked for; the rest came from a file.
        if let Some((role, command)) = from_file.iter().find(|(role, _)| !explicit.contains(*role)) {
            return Err(bad_input(format!(
                "federates.{role}: the file would run `{}`; a command from a file runs only with {ALLOW_FEDERATES} (or give it as --federate {role}=COMMAND)",
                auvsim_core::shown::token(command)
            )));
        }
    }
    if !map.is_empty() && exec.transport != Transport::Iceoryx2 {
        let names: Vec<&str> = map.keys().map(String::as_str).collect();
        return Err(bad_input(format!(
            "outside federates ({}) join through iceoryx2; they need --transport iceoryx2",
            names.join(", ")
        )));
    }
    for role in &exec.record {
        if exec.transport != Transport::Iceoryx2 {
            return Err(bad_input("--record: a record is of one process of the co-sim; it needs --transport iceoryx2"));
        }
        if role.id().index() >= 4 + campaign.max_auvs() {
            return Err(bad_input(format!("--record {role}: the team has only {} AUVs", campaign.max_auvs())));
        }
        // An outside program records too when it honours AUVSIM_RECORD
        // (the Python SDK does); the run checks it wrote the record.
    }
    Ok(map)
}

/// Refuses `--live` for a campaign that makes no trace to show.
pub fn check_live(campaign: &Campaign, exec: &ExecArgs) -> Result<(), Failure> {
    if exec.live && !campaign.tracing() {
        return Err(bad_input(
            "--live: the page shows the trace, and this run makes none (`--no-trace`, `[run] trace = false`, or an experiment without --tracks)",
        ));
    }
    Ok(())
}

/// Everything about how a campaign would run that can be refused, checked
/// before any folder or file is created: the flags, the size, `--live`, the
/// outside programs (returned).
pub fn check_campaign(campaign: &Campaign, exec: &ExecArgs) -> Result<BTreeMap<String, String>, Failure> {
    check_exec(exec)?;
    check_size(campaign)?;
    check_live(campaign, exec)?;
    if exec.transport == Transport::Iceoryx2 {
        limits::ensure_open_files(campaign.max_auvs()).map_err(bad_input)?;
    }
    external_federates(campaign, exec)
}

/// Refuses a `--prefix` that iceoryx2 cannot use as the start of a file
/// name in /dev/shm (or that would leave it: `/`, `..`).
pub fn check_prefix(prefix: &str) -> Result<(), Failure> {
    let ok = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
    if prefix.is_empty() || prefix.chars().count() > MAX_PREFIX || !prefix.chars().all(ok) {
        return Err(bad_input(format!(
            "--prefix `{}`: 1 to {MAX_PREFIX} characters of letters, digits, `_` and `-`",
            auvsim_core::shown::token(prefix)
        )));
    }
    Ok(())
}

/// Refuses execution flags that cannot work, before anything is written.
pub fn check_exec(exec: &ExecArgs) -> Result<(), Failure> {
    if let Some(p) = &exec.prefix {
        check_prefix(p)?;
    }
    if let Some(t) = exec.threads {
        if !(1..=MAX_THREADS).contains(&t) {
            return Err(bad_input(format!("--threads: 1 to {MAX_THREADS}, got {t}")));
        }
    }
    if !(1..=u16::MAX as usize).contains(&exec.in_flight) {
        return Err(bad_input(format!("--in-flight: 1 to {}, got {}", u16::MAX, exec.in_flight)));
    }
    if let Some(ms) = exec.round_timeout_ms.filter(|ms| !ROUND_TIMEOUT_MS.contains(ms)) {
        return Err(bad_input(format!(
            "--round-timeout-ms: {} to {} ms, got {ms}",
            ROUND_TIMEOUT_MS.start(),
            ROUND_TIMEOUT_MS.end(),
        )));
    }
    if let Some(f) = exec.rt_factor {
        if !(f.is_finite() && RT_FACTOR.contains(&f)) {
            return Err(bad_input(format!(
                "--rt-factor: a number from {:e} to {:e}, got {f}",
                RT_FACTOR.start(),
                RT_FACTOR.end()
            )));
        }
        if exec.transport != Transport::Iceoryx2 {
            return Err(bad_input("--rt-factor: paces the co-sim's clock; it needs --transport iceoryx2"));
        }
    }
    if exec.live && exec.transport != Transport::Iceoryx2 {
        return Err(bad_input("--live: reads the co-sim's live tap; it needs --transport iceoryx2"));
    }
    Ok(())
}

/// Refuses a campaign too large to hold its results in memory.
pub fn check_size(campaign: &Campaign) -> Result<(), Failure> {
    let episodes = campaign.episodes();
    let traced = campaign.traced_episodes();
    let (n, limit, what) = if traced > MAX_TRACED_EPISODES {
        (traced, MAX_TRACED_EPISODES, "with the trace on (`--no-trace` or `[run] trace = false` allows more)")
    } else {
        (episodes, MAX_EPISODES, "per launch")
    };
    if n > limit {
        return Err(bad_input(format!(
            "episodes: {n} asked for, at most {limit} {what}; split the campaign into several launches (seeds or --shard)"
        )));
    }
    Ok(())
}
