//! Each policy's path, the two stages of CANCONNECT, and R = 0, read off the
//! trace of scripted episodes (in process: the transports agree, tests/cosim.rs).

mod common;
use auvsim_core::federate::TraceEvent;
use auvsim_core::ids::{FedId, Role};
use common::*;

fn trace(text: &str) -> (Vec<TraceEvent>, auvsim_core::results::EpisodeRecord) {
    let s = scenario(text);
    let mut out = auvsim_inproc::run(&s).expect("episode finishes");
    auvsim_core::results::merge_trace(&mut out.trace);
    (out.trace, out.episodes.remove(0))
}

fn of(events: &[TraceEvent], fed: FedId, event: &str) -> Vec<TraceEvent> {
    events.iter().filter(|e| e.fed == fed && e.event == event).cloned().collect()
}

/// Where a goto/yoyo sends the vehicle (the event's values).
fn target(e: &TraceEvent) -> (f64, f64) {
    let [x, y] = e.facts.point.expect("a move names its target");
    (x, y)
}

const T0_US: i64 = 3_000_000 + 5_524_271_728; // first surfacing: c_w + √50 / v

#[test]
fn r_star_goto_visits_five_points_at_radius_r_farthest_first() {
    // AUV 2 surfaces 0.3 km east of P = (8, 4): too far to link from any star point.
    let (events, _) = trace(&displaced(0.0, 0.3, &["R-STAR-GOTO", "R-SATELLITE"]));
    let auv2 = FedId::auv(2);
    let gotos = of(&events, auv2, "goto");
    assert!(gotos.len() >= 6, "{gotos:?}");
    let centre = (8.3, 4.0);
    let pts: Vec<(f64, f64)> = gotos[..5].iter().map(target).collect();
    for p in &pts {
        let r = ((p.0 - centre.0).powi(2) + (p.1 - centre.1).powi(2)).sqrt();
        assert!((r - 0.1).abs() < 1e-5, "star point {p:?} at radius {r}");
    }
    // Farthest-first on a regular pentagon: every hop is a diagonal, 2R sin 72°.
    let diagonal = 0.2 * (72f64.to_radians()).sin();
    for w in pts.windows(2) {
        let d = ((w[0].0 - w[1].0).powi(2) + (w[0].1 - w[1].1).powi(2)).sqrt();
        assert!((d - diagonal).abs() < 1e-5, "hop {d}");
    }
    // Then back to P, as R-GOTO.
    assert_eq!(target(&gotos[5]), (8.0, 4.0));
    // The attempt before the star and one after each point last c_w = 3 s each.
    let connects = of(&events, auv2, "connect");
    let attempts = connects.iter().filter(|e| e.t_us >= T0_US && e.t_us < gotos[5].t_us).count();
    assert_eq!(attempts, 6);
    let policy = of(&events, auv2, "policy");
    assert_eq!(policy[0].detail, "running R-STAR-GOTO");
    assert_eq!(policy[0].t_us, T0_US, "stage 1: the policy starts at the surfacing");
}

#[test]
fn canconnect_stage_1_fails_at_once_when_far_from_p() {
    let (events, _) = trace(&displaced(0.0, 0.15, &["R-GOTO", "R-SATELLITE"]));
    let failed = of(&events, FedId::auv(2), "rationale_failed");
    assert_eq!(failed[0].t_us, T0_US);
    assert!(failed[0].detail.starts_with("CANCONNECT(1)"), "{}", failed[0].detail);
    // AUV 1, at P, did not fail: it waited, and linked when AUV 2 came back.
    assert!(of(&events, FedId::auv(1), "rationale_failed").is_empty());
}

#[test]
fn canconnect_stage_2_waits_w_when_near_p() {
    // Both within R of P but 0.11 km apart: both wait W, then fail at stage 2.
    let (events, _) = trace(&displaced(-0.06, 0.05, &["R-GOTO", "R-SATELLITE"]));
    for auv in [1, 2] {
        let failed = of(&events, FedId::auv(auv), "rationale_failed");
        assert_eq!(failed[0].t_us, T0_US + 300_000_000, "auv {auv}");
        assert!(failed[0].detail.contains("stage 2"), "{}", failed[0].detail);
    }
}

#[test]
fn wifi_range_zero_never_links_and_the_satellite_synchronises() {
    let text = "[constants]\nwifi_range_km = 0.0\n[replan]\npolicies = [\"R-GOTO-SATELLITE\", \"R-SATELLITE\"]\n";
    let (events, record) = trace(text);
    assert_eq!(record.wifi.links, 0);
    assert!(of(&events, Role::Wifi.id(), "link").is_empty());
    assert!(record.sat.calls >= 14, "every rendezvous is made over the satellite: {}", record.sat.calls);
    assert!(record.team_completion_s() > exact_baseline_s());
    assert!(record.auvs.iter().all(|a| a.completion_us.is_some()));
}

#[test]
fn at_rationale_is_restored_by_going_to_the_location() {
    // A one-AUV survey with an AT on a YOYO, pushed off by the current.
    let text = "[plan]\ninline = \"\"\"\nAUV 1\nINITIAL\nYOYO 2 3; AT(2, 3)\nGOTO 2 4; AT(2, 4)\nEND\n\"\"\"\n\
                [team]\nstart = [[1.0, 3.0]]\n\
                [current]\nmodel = \"scripted\"\n[[current.script]]\nauv = 1\nsurfacing = 1\ndx = 0.0\ndy = 0.05\n\
                [replan]\npolicies = [\"R-GOTO-SATELLITE\", \"R-SATELLITE\"]\n";
    let (events, record) = trace(text);
    let auv1 = FedId::auv(1);
    assert_eq!(record.auvs[0].replans, 1);
    assert_eq!(record.sat.calls, 0, "GOTO restores AT before the satellite is needed");
    let gotos: Vec<(f64, f64)> = of(&events, auv1, "goto").iter().map(target).collect();
    assert_eq!(gotos, vec![(2.0, 3.0), (2.0, 4.0)]);
    // 1 km submerged, 0.05 back, 1 km to (2, 4).
    let expected = (1.0 + 0.05 + 1.0) / V;
    assert!((record.team_completion_s() - expected).abs() < 1e-5);
}

/// Extra team time over the zero-current mission.
fn extra(text: &str) -> f64 {
    inproc_completion(text) - exact_baseline_s()
}

#[test]
fn r_connect_goto_attempts_for_c_w_then_goes_back() {
    // 0.15 km off: the 3 s attempt fails, the way back takes 0.15 / v, AUV 1 is still listening.
    let text = displaced(0.0, 0.15, &["R-CONNECT-GOTO", "R-SATELLITE"]);
    let (events, _) = trace(&text);
    let goto = &of(&events, FedId::auv(2), "goto")[0];
    assert_eq!(goto.t_us, T0_US + 3_000_000);
    assert_eq!(target(goto), (8.0, 4.0));
    assert!((extra(&text) - (3.0 + 0.15 / V)).abs() < 1e-5);
}

#[test]
fn r_goto_satellite_synchronises_both_over_the_satellite() {
    // AUV 2 goes back (117.1875 s) and calls; AUV 1 waits W at P and calls; both
    // reported from P, nobody holding: both proceed when AUV 1's session ends.
    let text = displaced(0.0, 0.15, &["R-GOTO-SATELLITE", "R-SATELLITE"]);
    let (_, record) = trace(&text);
    assert_eq!(record.sat.calls, 2);
    assert_eq!(record.planner.proceeds, 2);
    assert!((extra(&text) - (300.0 + 600.0 - 3.0)).abs() < 1e-5, "{}", extra(&text));
}
