//! The scenario's checks, each refusal naming its key.

use super::*;
use crate::time::MAX_SIM_SECS;

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml(text, Path::new("."))
}

#[test]
fn empty_scenario_is_table1_with_paper_constants() {
    let s = parse("").unwrap();
    assert_eq!(s.params, Params::default());
    assert_eq!(s.starts, vec![DEFAULT_START; 2]);
    assert_eq!(s.current, CurrentModel::None);
    assert_eq!(s.policies.len(), 2);
}

#[test]
fn round_trips_through_its_file_form() {
    let s = parse(
        "seed = 9\n[current]\nmean_x = 1.0\nsd_x = 0.02\n[replan]\npolicies = [\"R-STAR-GOTO\", \"R-SATELLITE\"]\n",
    )
    .unwrap();
    let again = parse(&s.to_toml()).unwrap();
    assert_eq!(s, again);
}

#[test]
fn refusals_name_their_key() {
    let cases = [
        ("bogus = 1", "bogus"),
        ("[constants]\nspeed_km_s = -1.0", "constants.speed_km_s"),
        ("[constants]\nwifi_range_km = nan", "constants.wifi_range_km"),
        ("[constants]\nspeed = 1.0", "speed"),
        ("[current]\nsd_x = 0.1\nvariance_x = 0.01", "never both"),
        ("[replan]\npolicies = [\"R-FLY\"]", "R-FLY"),
        ("[replan]\npolicies = [\"R-GOTO\"]", "no satellite policy"),
        ("[current]\nmodel = \"storm\"", "current.model"),
        ("[plan]\ninline = \"AUV 1\\nINITIAL\\nCONNECT 2\\nEND\\nAUV 2\\nINITIAL\\nEND\"", "plan"),
        ("[constants]\nspeed_km_s = \"fast\"", "speed_km_s"),
        ("episodes = 0", "episodes"),
    ];
    for (text, needle) in cases {
        let e = parse(text).unwrap_err();
        assert!(e.0.contains(needle), "`{text}` gave `{e}`, expected it to mention `{needle}`");
    }
}

#[test]
fn variance_is_read_as_km_squared() {
    let s = parse("[current]\nvariance_x = 0.25").unwrap();
    assert_eq!(s.current, CurrentModel::Gaussian { mean: DVec2::ZERO, sd: DVec2::new(0.5, 0.0) });
}

fn refused(text: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("`{text}` was accepted"),
        Err(e) => e.0,
    }
}

#[test]
fn a_start_is_exactly_two_numbers() {
    let e = refused("[team]\nstart = [[1.0, 3.0], [1.0, 3.0, 5.0]]");
    assert!(e.starts_with("team.start[1]: a position is two numbers [x, y] in km, got 3"), "{e}");
    assert!(refused("[team]\nstart = [[1.0], [1.0, 3.0]]").starts_with("team.start[0]:"));
    let s = parse("[team]\nstart = [[1, 3], [2.5, -4.0]]").unwrap();
    assert_eq!(s.starts, vec![DVec2::new(1.0, 3.0), DVec2::new(2.5, -4.0)]);
    assert_eq!(parse(&s.to_toml()).unwrap(), s);
}

/// A valid fault of each kind, with only the fields it needs.
const FAULT_OF: [(&str, &str); 7] = [
    ("kill", "target = \"auv:2\"\nkind = \"kill\"\nat = 10"),
    ("restart", "target = \"auv:2\"\nkind = \"restart\"\nat = 10"),
    ("pause", "target = \"wifi\"\nkind = \"pause\"\nat = 10\nduration_s = 0.1"),
    ("slow", "target = \"clock\"\nkind = \"slow\"\nat = 10\ndelay_ms = 1"),
    ("outage", "target = \"satellite\"\nkind = \"outage\"\nat = 10\nuntil = 20"),
    ("blackout", "target = \"wifi\"\nkind = \"blackout\"\nat = 10\nuntil = 20"),
    ("drop", "target = \"wifi\"\nkind = \"drop\"\nprobability = 0.1"),
];

/// Each optional field with a value valid for the kinds that use it.
const FIELD_VALUES: [(&str, &str); 7] = [
    ("at", "at = 5"),
    ("until", "until = 30"),
    ("episode", "episode = 0"),
    ("duration_s", "duration_s = 0.2"),
    ("delay_ms", "delay_ms = 2"),
    ("mode", "mode = \"fail\""),
    ("probability", "probability = 0.2"),
];

#[test]
fn a_fault_field_its_kind_does_not_use_is_refused() {
    let fault = |body: &str| format!("episodes = 2\n[[faults]]\n{body}\n");
    for (kind, body) in FAULT_OF {
        let uses = FaultKind::parse(kind).unwrap().fields();
        parse(&fault(body)).unwrap_or_else(|e| panic!("{kind}: {e}"));
        for (field, value) in FIELD_VALUES {
            // The kind's own field, given again or for the first time, is fine.
            let without: String =
                body.lines().filter(|l| !l.starts_with(&format!("{field} "))).collect::<Vec<_>>().join("\n");
            let text = fault(&format!("{without}\n{value}"));
            if uses.contains(&field) {
                parse(&text).unwrap_or_else(|e| panic!("{kind} with {field}: {e}"));
            } else {
                let e = refused(&text);
                let want = format!("faults[0].{field}: not used by kind `{kind}`");
                assert!(e.starts_with(&want), "{kind} with {field}: `{e}`, expected `{want}`");
            }
        }
    }
    // The table and `given` cover every kind and every optional field of FaultFile.
    let all = FaultFile {
        target: "wifi".into(),
        kind: "drop".into(),
        at: Some(toml::Value::Integer(1)),
        until: Some(toml::Value::Integer(2)),
        episode: Some(0),
        duration_s: Some(1.0),
        delay_ms: Some(1.0),
        mode: Some("wait".into()),
        probability: Some(0.1),
    };
    let table = toml::Table::try_from(&all).unwrap();
    let mut keys: Vec<&str> = table.keys().map(String::as_str).filter(|k| !["target", "kind"].contains(k)).collect();
    let mut given: Vec<&str> = all.given().collect();
    keys.sort();
    given.sort();
    assert_eq!(keys, given);
    let kinds: Vec<&str> = FaultKind::ALL.iter().map(|k| k.name()).collect();
    assert_eq!(kinds, FAULT_OF.map(|(k, _)| k));
    assert!(refused("[[faults]]\ntarget = \"wifi\"\nkind = \"reboot\"\nprobability = 0.1")
        .starts_with("faults[0].kind: unknown fault `reboot`"));
}

#[test]
fn a_second_drop_on_one_channel_is_refused() {
    let drop = |t: &str| format!("[[faults]]\ntarget = \"{t}\"\nkind = \"drop\"\nprobability = 0.1\n");
    let e = refused(&format!("{}{}", drop("wifi"), drop("wifi")));
    assert_eq!(e, "faults[1]: the wifi channel already has a drop fault (faults[0])");
    let zero = |t: &str| format!("[[faults]]\ntarget = \"{t}\"\nkind = \"drop\"\nprobability = 0.0\n");
    assert!(refused(&format!("{}{}", zero("satellite"), drop("satellite"))).starts_with("faults[1]:"));
    parse(&format!("{}{}", drop("wifi"), drop("satellite"))).unwrap();
}

#[test]
fn a_fault_in_an_episode_beyond_the_run_is_refused_also_after_an_override() {
    let kill = "[[faults]]\ntarget = \"auv:2\"\nkind = \"kill\"\nat = 10\nepisode = 2\n";
    let e = refused(&format!("episodes = 2\n{kill}"));
    assert!(e.starts_with("faults[0].episode: episode 2 is beyond a run of 2 episode(s)"), "{e}");
    assert!(refused(kill).starts_with("faults[0].episode: episode 2 is beyond a run of 1 episode(s)"));
    let mut s = parse(&format!("episodes = 3\n{kill}")).unwrap();
    assert_eq!(s.episodes(), 3);
    let e = s.set_episodes(2).unwrap_err();
    assert!(e.0.starts_with("faults[0].episode"), "{e}");
    assert_eq!(s.episodes(), 3, "a refused override changes nothing");
    assert!(s.set_episodes(0).unwrap_err().0.starts_with("episodes:"));
    s.set_episodes(7).unwrap();
    assert_eq!(s.episodes(), 7);
    // A channel window too; without `episode` it applies to every episode.
    let window = "[[faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = 10\nuntil = 20\n";
    assert!(refused(&format!("{window}episode = 1\n")).starts_with("faults[0].episode"));
    parse(window).unwrap().set_episodes(100).unwrap();
}

#[test]
fn a_fault_after_the_time_limit_is_refused_naming_both_values() {
    let e =
        refused("[run]\nmax_sim_time_s = 50000\n[[faults]]\ntarget = \"auv:1\"\nkind = \"kill\"\nat = \"60000s\"\n");
    assert_eq!(e, "faults[0].at: 60000 s is after run.max_sim_time_s = 50000 s, so the fault could never fire");
    let e = refused("[[faults]]\ntarget = \"satellite\"\nkind = \"outage\"\nat = 2e7\nuntil = 3e7\n");
    assert!(e.starts_with("faults[0].at: 20000000 s is after run.max_sim_time_s = 10000000 s"), "{e}");
    // At the limit itself, and a window running past it, are fine.
    parse("[[faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = 1e7\nuntil = 3e7\n").unwrap();
}

#[test]
fn simulated_times_must_be_representable() {
    for (text, key) in [
        ("[constants]\nsatellite_cost_s = 1e300", "constants.satellite_cost_s"),
        ("[constants]\nwifi_attempt_cost_s = 1e10", "constants.wifi_attempt_cost_s"),
        ("[constants]\nmax_wifi_wait_s = 1e16", "constants.max_wifi_wait_s"),
        ("[run]\nmax_sim_time_s = 1e300", "run.max_sim_time_s"),
        ("[[faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = 10\nuntil = 1e300", "faults[0].until"),
        ("[[faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = \"1e300s\"\nuntil = 20", "faults[0].at"),
    ] {
        let e = refused(text);
        assert!(
            e.starts_with(&format!("{key}: ")) && e.contains("beyond the simulated time range"),
            "`{text}` gave `{e}`"
        );
    }
    parse(&format!("[constants]\nmax_wifi_wait_s = {MAX_SIM_SECS}\n[run]\nmax_sim_time_s = {MAX_SIM_SECS}")).unwrap();
}

#[test]
fn wall_clock_fault_values_are_bounded() {
    let e = refused("[[faults]]\ntarget = \"wifi\"\nkind = \"pause\"\nat = 10\nduration_s = 1e300");
    assert!(e.starts_with("faults[0].duration_s: 1e300 s is more than the 86400 s allowed"), "{e}");
    let e = refused("[[faults]]\ntarget = \"wifi\"\nkind = \"slow\"\nat = 10\ndelay_ms = 60001");
    assert!(e.starts_with("faults[0].delay_ms: 60001 ms is more than the 60000 ms allowed"), "{e}");
    parse("[[faults]]\ntarget = \"wifi\"\nkind = \"pause\"\nat = 10\nduration_s = 86400").unwrap();
}

#[test]
fn a_speed_too_slow_for_the_longest_leg_is_refused() {
    // Table I's legs are sqrt(50) km (7.07 km), the start's first leg too.
    let e = refused("[constants]\nspeed_km_s = 1e-12");
    assert!(e.starts_with("constants.speed_km_s: at 1e-12 km/s the plan's longest leg (7.0710678118654755 km"), "{e}");
    assert!(e.contains("AUV 1, plan line"), "{e}");
    // A start far away makes the first leg the longest.
    let far = "[team]\nstart = [[1.0, 3.0], [1.0e6, 3.0]]\n[constants]\nspeed_km_s = 1e-4";
    assert!(refused(far).contains("AUV 2"), "{}", refused(far));
    parse("[constants]\nspeed_km_s = 1e-9").unwrap();
}

#[test]
fn positions_and_the_current_are_bounded() {
    for (text, key) in [
        ("[team]\nstart = [[1.0, 3.0], [1.0, 2e6]]", "team.start[1]: [1, 2000000] is beyond ±1000000 km"),
        ("[current]\nsd_x = 1e300", "current.sd_x: 1e300 km is beyond the ±10000 km"),
        ("[current]\nmean_y = -2e4", "current.mean_y: -20000 km is beyond"),
        ("[current]\nvariance_y = 1.5e8", "current.variance_y: 150000000 km² is beyond"),
        (
            "[current]\nmodel = \"scripted\"\n[[current.script]]\nauv = 1\nsurfacing = 1\ndx = 0\ndy = 1e5",
            "current.script[0].dy: 100000 km is beyond",
        ),
        ("[plan]\ninline = \"AUV 1\\nINITIAL\\nGOTO 1 2e6\\nEND\"", "plan: plan line 3, column 8: `2e6` is beyond"),
    ] {
        let e = refused(text);
        assert!(e.starts_with(key), "`{text}` gave `{e}`, expected `{key}`");
    }
    parse("[current]\nsd_x = 1e4\nvariance_y = 1e8\n[team]\nstart = [[-1e6, 1e6], [1, 3]]").unwrap();
}

#[test]
fn a_rendezvous_order_that_can_never_complete_is_refused() {
    let text = "[plan]\ninline = \"\"\"\nAUV 1\nINITIAL\nCONNECT 2\nCONNECT 3\nEND\n\
                AUV 2\nINITIAL\nCONNECT 3\nCONNECT 1\nEND\nAUV 3\nINITIAL\nCONNECT 1\nCONNECT 2\nEND\n\"\"\"\n";
    assert_eq!(
        refused(text),
        "plan: the rendezvous can never complete: AUV 1 waits (line 3) for AUV 2, \
         which waits (line 8) for AUV 3, which waits (line 13) for AUV 1"
    );
    for n in [2, 3, 8, 60] {
        parse(&format!("[plan]\nauvs = {n}")).unwrap();
    }
}

proptest::proptest! {
    #[test]
    fn loader_never_panics(text in "(?s).{0,200}") {
        let _ = parse(&text);
    }
}
