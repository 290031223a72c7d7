//! The trace's values (`federate::Facts`) say what its words say. Readers
//! (the tap, the explorer, the Python SDK) read only the values; the text
//! is for people. Here, and only here, the text is read back, to check that
//! the two agree on every event of runs that exercise every event kind:
//! the default scenario, a 4-AUV team with a policy mix and a strong
//! current, and the fault configs (restarts of an AUV and of the planner and
//! gates, a kill).

mod common;
use auvsim_core::federate::TraceEvent;
use auvsim_core::ids::Role;
use auvsim_core::msg::OrderKind;
use auvsim_core::scenario::Scenario;
use common::*;
use std::collections::BTreeSet;
use std::sync::Arc;

/// The first "(x, y)" pair of two numbers in `detail` that is not a
/// displacement ("by (dx, dy)"): the place the words name, if any.
fn place_in_words(detail: &str) -> Option<[f64; 2]> {
    let mut from = 0;
    while let Some(open) = detail[from..].find('(').map(|k| from + k) {
        from = open + 1;
        let close = open + detail[open..].find(')')?;
        if detail[..open].ends_with("by ") {
            continue;
        }
        let mut parts = detail[open + 1..close].split(',');
        let (Some(x), Some(y), None) = (parts.next(), parts.next(), parts.next()) else { continue };
        if let (Ok(x), Ok(y)) = (x.trim().parse(), y.trim().parse()) {
            return Some([x, y]);
        }
    }
    None
}

/// The AUV ids the words name ("auv:3").
fn vehicles_in_words(detail: &str) -> BTreeSet<u16> {
    detail.split("auv:").skip(1).filter_map(|x| x.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok()).collect()
}

fn events_of(s: Scenario) -> Vec<TraceEvent> {
    let mut out = auvsim_inproc::run(&Arc::new(s)).expect("the run finishes");
    auvsim_core::results::merge_trace(&mut out.trace);
    out.trace
}

fn check(name: &str, events: &[TraceEvent], seen: &mut BTreeSet<String>) {
    assert!(!events.is_empty(), "{name}: traced nothing");
    for e in events {
        seen.insert(e.event.clone());
        let f = &e.facts;
        let at =
            || format!("{name}: episode {} t = {} µs {} {}: {:?} / {f:?}", e.episode, e.t_us, e.fed, e.event, e.detail);
        match (place_in_words(&e.detail), f.point) {
            // Words round to 6 decimals; the values are exact.
            (Some(w), Some(p)) => assert!((w[0] - p[0]).abs() <= 5e-7 && (w[1] - p[1]).abs() <= 5e-7, "{}", at()),
            (Some(_), None) => panic!("the words name a place the values do not: {}", at()),
            // A listen says where the vehicle listens only in its values.
            (None, Some(_)) => assert_eq!(e.event, "connect", "a place only in the values: {}", at()),
            (None, None) => assert_ne!(e.event, "connect", "a listen without its place: {}", at()),
        }
        let named: BTreeSet<u16> = f.vehicles.iter().collect();
        match (Role::of(e.fed), e.event.as_str()) {
            (Role::Auv(_), "connect" | "connected")
            | (Role::Wifi, "link" | "dropped")
            | (Role::Planner, "reply" | "lost") => {
                assert_eq!(named, vehicles_in_words(&e.detail), "vehicles: {}", at())
            }
            _ => assert!(named.is_empty(), "vehicles the words do not name: {}", at()),
        }
        let reply = matches!(
            (Role::of(e.fed), e.event.as_str()),
            (Role::Planner, "reply") | (Role::Auv(_), "orders" | "rejoin_failed")
        );
        assert_eq!(f.order.is_some(), reply, "an order: {}", at());
        if reply {
            assert_eq!(f.order == Some(OrderKind::ProceedAt), e.detail.contains("proceed at "), "{}", at());
        }
    }
}

#[test]
fn the_values_of_every_trace_event_say_what_its_words_say() {
    let mut seen = BTreeSet::new();
    for config in [
        "configs/default.toml",
        "configs/faults/restart-auv1.toml",
        "configs/faults/restart-planner-and-gates.toml",
        "configs/faults/kill-auv2.toml",
        "configs/faults/satellite-outage.toml",
    ] {
        let s = Scenario::load(&repo().join(config)).expect(config);
        check(config, &events_of(s), &mut seen);
    }
    // A 4-AUV team, every policy, a strong current, lossy channels: gos,
    // holds, releases, star points, dropped links.
    let team = "seed = 5\nepisodes = 12\n[plan]\nauvs = 4\n[current]\nsd_x = 0.1\nsd_y = 0.1\n\
                [replan]\npolicies = [\"R-STAR-GOTO\", \"R-CONNECT-GOTO\", \"R-GOTO\", \"R-GOTO-SATELLITE\", \"R-SATELLITE\"]\n\
                [[faults]]\ntarget = \"wifi\"\nkind = \"drop\"\nprobability = 0.2\n";
    check("team of four", &events_of(Scenario::from_toml(team, std::path::Path::new(".")).unwrap()), &mut seen);
    for kind in [
        "connect",
        "surfaced",
        "goto",
        "yoyo",
        "reply",
        "orders",
        "link",
        "dropped",
        "rejoined",
        "end",
        "rationale_failed",
    ] {
        assert!(seen.contains(kind), "no `{kind}` event was checked (seen: {seen:?})");
    }
}
