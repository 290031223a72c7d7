//! The `[readings]` switches (docs/DECISIONS.md 59–61): each one's semantics
//! pinned on a deterministic scenario, the default left exactly as MODEL.md
//! says, invalid values refused with exit 2 and a named message.

mod common;
use auvsim_core::current::CurrentModel;
use auvsim_core::policy::{PolicyInput, PolicyKind};
use auvsim_core::predict::predicted_cost_s;
use common::*;
use glam::DVec2;

/// R-STAR-GOTO's walk on a circle of radius `r` around P, returning to P:
/// out to the first point (r), four long diagonals of the pentagon
/// (2 r sin 72° each), back to P (r).
fn star_walk_s(r: f64) -> f64 {
    (2.0 * r + 4.0 * 2.0 * r * (std::f64::consts::TAU / 5.0).sin()) / V
}

/// R = 0 (no link can ever form), no current, R-STAR-GOTO then R-SATELLITE.
/// Both AUVs reach every rendezvous at once and run the star, wait W at its
/// end, then sync over the satellite; they are symmetric, so the star walk
/// lies on the critical path of each of the 7 rendezvous.
const STAR_AT_R0: &str = "[constants]\nwifi_range_km = 0.0\n[replan]\npolicies = [\"R-STAR-GOTO\", \"R-SATELLITE\"]\n";

#[test]
fn star_radius_reading_adds_the_walk_at_r_zero() {
    let default = inproc_completion(STAR_AT_R0);
    let fixed = inproc_completion(&format!("{STAR_AT_R0}[readings]\nstar_radius_km = 0.1\n"));
    // Default: the circle has radius R = 0, no travel at all. Each rendezvous:
    // 6 c_w (the star's attempts) + W (its last listen) + S (both report from
    // P, proceed at the session end); no link, so no c_w. The first one (a plan
    // CONNECT with no carrying rationale) also waits W first; at the other six
    // CANCONNECT fails at once, because distance 0 is not below R = 0 (§5).
    let per_rendezvous = 6.0 * 3.0 + 300.0 + 600.0;
    let legs = exact_baseline_s() - 21.0;
    assert!((default - (legs + 300.0 + 7.0 * per_rendezvous)).abs() < 0.01, "default {default}");
    // The reading: the same, plus the walk on a 0.1 km circle at each of the 7.
    let expected = 7.0 * star_walk_s(0.1);
    assert!((fixed - default - expected).abs() < 0.01, "reading adds {} s, expected {expected}", fixed - default);
}

#[test]
fn star_radius_reading_equal_to_r_is_the_default() {
    // At R = 0.1 a fixed radius of 0.1 is exactly MODEL.md's radius R.
    let text = displaced(0.0, 0.5, &["R-STAR-GOTO", "R-SATELLITE"]);
    let default = inproc_completion(&text);
    assert_eq!(default, inproc_completion(&format!("{text}[readings]\nstar_radius_km = 0.1\n")));
    // …and another radius changes the run.
    assert_ne!(default, inproc_completion(&format!("{text}[readings]\nstar_radius_km = 0.3\n")));
}

#[test]
fn predicted_cost_follows_the_star_geometry() {
    let s = scenario("[constants]\nwifi_range_km = 0.3\n[readings]\nstar_radius_km = 0.1\n");
    assert_eq!(s.star_radius_km(), 0.1);
    assert_eq!(scenario("[constants]\nwifi_range_km = 0.3\n").star_radius_km(), 0.3);
    let p = DVec2::new(8.0, 4.0);
    let input = PolicyInput {
        target: p,
        partner: auvsim_core::plan::Partners::one(2),
        position: p,
        star_phase: 0.0,
        star_first: 0,
        star_radius_km: s.star_radius_km(),
    };
    // 7 listens of c_w (the first attempt, one per point, the final link), the walk.
    let expected = 7.0 * 3.0 + star_walk_s(0.1);
    let got = predicted_cost_s(PolicyKind::StarGoto, &input, &s.params);
    assert!((got - expected).abs() < 1e-9, "{got} vs {expected}");
}

#[test]
fn variance_reading_reads_sd_keys_as_km_squared() {
    let gauss = |text: &str| match scenario(text).current.clone() {
        CurrentModel::Gaussian { mean, sd } => (mean, sd),
        other => panic!("{other:?}"),
    };
    let read = gauss("[current]\nmean_x = 1.0\nsd_x = 0.04\nsd_y = 0.25\n[readings]\nvariance_as = \"variance\"\n");
    assert_eq!(read.1, DVec2::new(0.2, 0.5));
    assert_eq!(read.0, DVec2::new(1.0, 0.0), "the mean is not a spread");
    assert_eq!(gauss("[current]\nsd_x = 0.04\n").1, DVec2::new(0.04, 0.0), "default: sd");
    assert_eq!(gauss("[current]\nsd_x = 0.04\n[readings]\nvariance_as = \"sd\"\n").1, DVec2::new(0.04, 0.0));
    // An explicit variance key is km² under either reading.
    let v = gauss("[current]\nvariance_x = 0.04\n[readings]\nvariance_as = \"variance\"\n");
    assert_eq!(v.1, DVec2::new(0.2, 0.0));
}

#[test]
fn variance_reading_runs_as_the_square_root_sd() {
    let a = "episodes = 3\n[current]\nsd_x = 0.04\nsd_y = 0.04\n[readings]\nvariance_as = \"variance\"\n";
    let b = "episodes = 3\n[current]\nsd_x = 0.2\nsd_y = 0.2\n";
    let run = |t: &str| {
        let out = auvsim_inproc::run(&scenario(t)).expect("runs");
        out.episodes.iter().map(|e| e.team_completion_s()).collect::<Vec<f64>>()
    };
    let ra = run(a);
    assert_eq!(ra, run(b));
    assert_ne!(ra, run("episodes = 3\n[current]\nsd_x = 0.04\nsd_y = 0.04\n"));
}

#[test]
fn readings_round_trip_and_the_default_is_not_echoed() {
    for text in [
        "[current]\nsd_x = 0.3\n[readings]\nvariance_as = \"variance\"\nstar_radius_km = 0.1\n",
        "[current]\nsd_x = 0.07\nsd_y = 0.11\n[readings]\nvariance_as = \"variance\"\n",
        "[readings]\nstar_radius_km = 0.25\n",
        "[readings]\neq5_hold = \"satellite\"\n",
        "[readings]\neq5_hold = \"satellite\"\nstar_radius_km = 0.1\n",
    ] {
        let s = scenario(text);
        let again = scenario(&s.to_toml());
        assert_eq!(*s, *again, "{text}");
        assert!(s.to_toml().contains("[readings]"), "{}", s.to_toml());
    }
    let default = scenario("[readings]\nvariance_as = \"sd\"\neq5_hold = \"connect\"\n");
    assert!(!default.to_toml().contains("readings"), "the default echoes no [readings]");
    assert_eq!(default.to_toml(), scenario("").to_toml());
}

#[test]
fn invalid_readings_are_refused_with_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, table, needle) in [
        ("zero", "star_radius_km = 0.0", "readings.star_radius_km: must be a positive number of km, got 0"),
        ("negative", "star_radius_km = -0.1", "readings.star_radius_km: must be a positive"),
        ("nan", "star_radius_km = nan", "readings.star_radius_km: must be a positive"),
        ("huge", "star_radius_km = 1e9", "readings.star_radius_km"),
        ("word", "variance_as = \"km\"", "readings.variance_as: `km` (expected sd or variance)"),
        ("hold", "eq5_hold = \"wait\"", "readings.eq5_hold: `wait` (expected connect or satellite)"),
        ("hold2", "eq5_hold = 1", "readings.eq5_hold"),
        ("unknown", "star_radius = 0.1", "unknown field `star_radius`"),
    ] {
        let path = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&path, format!("[readings]\n{table}\n")).unwrap();
        let o = auvsim(&["check", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{name}: {}", stderr(&o));
    }
    // A variance reading checks the km² bound on an sd key.
    let path = tmp.path().join("bound.toml");
    std::fs::write(&path, "[current]\nsd_x = 1.5e8\n[readings]\nvariance_as = \"variance\"\n").unwrap();
    let o = auvsim(&["check", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("current.sd_x (read as a variance): 150000000 km²"), "{}", stderr(&o));
}

/// MODEL.md §8's eq. 5 / eq. 6 rows and R-GOTO's way back under the star and
/// variance readings (they use scripted currents and R-SATELLITE / R-GOTO, so
/// neither reading may change them: the claim of docs/REPRODUCTION.md, tested).
/// The eq5_hold reading changes some by design: its own test is below.
#[test]
fn model_numbers_hold_under_each_reading() {
    let readings = ["[readings]\nstar_radius_km = 0.1\n", "[readings]\nvariance_as = \"variance\"\n"];
    let check = |text: String, expected: f64| {
        let extra = inproc_completion(&text) - exact_baseline_s();
        assert!((extra - expected).abs() < 0.01, "expected {expected}, got {extra} for\n{text}");
    };
    for r in readings {
        for (t1, extra) in [(100.0, 900.0), (450.0, 1050.0), (650.0, 650.0 + 1497.0), (1200.0, 1800.0)] {
            check(format!("{}{r}", displaced(0.0, t1 * V, &["R-SATELLITE"])), extra);
        }
        for ((t1, t2), extra) in [((100.0, 200.0), 800.0), ((100.0, 500.0), 1997.0), ((100.0, 1000.0), 1600.0)] {
            check(format!("{}{r}", displaced(t1 * V, -t2 * V, &["R-SATELLITE"])), extra);
        }
        check(format!("{}{r}", displaced(0.0, 200.0 * V, &["R-GOTO", "R-SATELLITE"])), 200.0);
    }
}

#[test]
fn reading_experiment_files_carry_their_reading_to_every_cell() {
    use auvsim_core::experiment::Experiment;
    use auvsim_core::scenario::{Eq5Hold, VarianceAs};
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/experiments/readings");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap().flatten() {
        let path = e.path();
        if path.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let exp = Experiment::load(&path).unwrap();
        let (reading, figure) = name.split_at(name.find("-fig").unwrap());
        let plain = Experiment::load(&dir.join(format!("../{}.toml", &figure[1..]))).unwrap();
        assert_eq!(exp.file.runs, plain.file.runs, "{name}: the paper's run counts");
        let (cells, plain_cells) = (exp.campaign(None, None).unwrap().cells, plain.campaign(None, None).unwrap().cells);
        assert_eq!(cells.len(), plain_cells.len(), "{name}");
        for (c, p) in cells.iter().zip(&plain_cells) {
            let r = c.scenario.readings;
            let expected = match reading {
                "star" => (Some(0.1), VarianceAs::Sd, Eq5Hold::Connect),
                "satellite" => (None, VarianceAs::Sd, Eq5Hold::Satellite),
                "star-satellite" => (Some(0.1), VarianceAs::Sd, Eq5Hold::Satellite),
                "variance" => (None, VarianceAs::Variance, Eq5Hold::Connect),
                other => panic!("{name}: unknown reading {other}"),
            };
            assert_eq!((r.star_radius_km, r.variance_as, r.eq5_hold), expected, "{name}");
            if reading != "variance" {
                assert_eq!(c.scenario.current, p.scenario.current, "{name}");
            } else {
                let (CurrentModel::Gaussian { sd, .. }, CurrentModel::Gaussian { sd: psd, .. }) =
                    (&c.scenario.current, &p.scenario.current)
                else {
                    panic!("{name}: gaussian currents")
                };
                assert_eq!(*sd, DVec2::new(psd.x.sqrt(), psd.y.sqrt()), "{name}");
            }
        }
        n += 1;
    }
    assert_eq!(n, 16, "Figs. 4-7 under four readings (star, variance, satellite, star + satellite)");
}

const SATELLITE_HOLD: &str = "[readings]\neq5_hold = \"satellite\"\n";

/// One in-process episode: (extra over the zero-current mission, s; satellite
/// calls; satellite seconds; wifi links).
fn episode(text: &str) -> (f64, u32, f64, u32) {
    let out = auvsim_inproc::run(&scenario(text)).expect("episode finishes");
    let e = &out.episodes[0];
    (e.team_completion_s() - exact_baseline_s(), e.sat.calls, e.sat.busy_us as f64 / 1e6, e.wifi.links)
}

fn assert_episode(text: &str, extra: f64, calls: u32, sat_s: f64) {
    let (got, got_calls, got_sat_s, _) = episode(text);
    assert!((got - extra).abs() < 0.01, "expected extra {extra} s, got {got} s for\n{text}");
    assert_eq!(got_calls, calls, "satellite calls for\n{text}");
    assert!((got_sat_s - sat_s).abs() < 1e-6, "expected {sat_s} satellite s, got {got_sat_s} for\n{text}");
}

/// `eq5_hold = "satellite"` on MODEL.md §8's set-ups (docs/DECISIONS.md 61,
/// every number derived by hand there before the reading was built).
/// S = 600, W = 300, c_w = 3.
#[test]
fn satellite_hold_reading_on_model_numbers() {
    // Eq. 5: AUV 1 at P listens W (plan CONNECT) and calls (S): AUV 2 has not
    // reported from P, so it calls again. AUV 2 calls from afar (S), goes back
    // (T1) and listens W in vain (AUV 1 is on the satellite), then calls from P:
    // AUV 1's second call is answered then, both proceed at the end of AUV 2's
    // call: S + T1 + W + S, no link (− c_w). Four calls; channel time 4 S plus
    // the wait of AUV 1's open line past its end (W + 2S) until AUV 2 reports
    // (S + T1 + W), when T1 > S.
    for t1 in [100.0, 299.0, 450.0, 599.0, 650.0, 899.0, 900.0, 1200.0] {
        let open_wait = f64::max(0.0, t1 - 600.0);
        assert_episode(
            &format!("{}{SATELLITE_HOLD}", displaced(0.0, t1 * V, &["R-SATELLITE"])),
            t1 + 1200.0 + 300.0 - 3.0,
            4,
            2400.0 + open_wait,
        );
    }
    // Eq. 6 without a hold: unchanged (max + S with a link; (100, 500): AUV 1's
    // call from P ends after AUV 2 has reported from P).
    for ((t1, t2), extra, calls) in
        [((100.0, 200.0), 800.0, 2), ((150.0, 400.0), 1000.0, 2), ((100.0, 500.0), 1997.0, 4)]
    {
        assert_episode(
            &format!("{}{SATELLITE_HOLD}", displaced(t1 * V, -t2 * V, &["R-SATELLITE"])),
            extra,
            calls,
            calls as f64 * 600.0,
        );
    }
    // (100, 1000): AUV 1 reports from P at 1000 s, its call ends at 1600 before
    // AUV 2 (back at 1600) has reported: it calls again (1600-2200); AUV 2
    // listens until 1900, calls from P until 2500. max + 2S + W − c_w = 2497;
    // five calls, no open wait (AUV 2 reported at 1900, before 2200).
    assert_episode(
        &format!("{}{SATELLITE_HOLD}", displaced(100.0 * V, -1000.0 * V, &["R-SATELLITE"])),
        2497.0,
        5,
        3000.0,
    );
    // R-GOTO never calls: unchanged.
    assert_episode(
        &format!("{}{SATELLITE_HOLD}", displaced(0.0, 200.0 * V, &["R-GOTO", "R-SATELLITE"])),
        200.0,
        0,
        0.0,
    );
    // And the default is MODEL.md's: a wifi hold (eq. 5, T1 = 100: W + S, two calls).
    assert_episode(&displaced(0.0, 100.0 * V, &["R-SATELLITE"]), 900.0, 2, 1200.0);
    assert_episode(
        &format!("{}[readings]\neq5_hold = \"connect\"\n", displaced(0.0, 100.0 * V, &["R-SATELLITE"])),
        900.0,
        2,
        1200.0,
    );
}

/// S = 0: the second call is a session of length zero, answered only once the
/// partner has reported, so the same instant never repeats.
#[test]
fn satellite_hold_at_s_zero_terminates_with_bounded_calls() {
    let s0 = "[constants]\nsatellite_cost_s = 0.0\n";
    // T1 = 400: AUV 1 listens 0-300, calls at 300 and again at 300, and
    // waits on the line; AUV 2 calls at 0, is back at 400, listens until 700,
    // calls: both proceed at 700 (T1 + W − c_w = 697). Four calls; AUV 1's
    // line is open 300-700 (400 s). Under MODEL.md's hold, AUV 2 meets AUV 1's
    // wifi hold at 400 (extra T1, two calls).
    assert_episode(&format!("{}{s0}{SATELLITE_HOLD}", displaced(0.0, 400.0 * V, &["R-SATELLITE"])), 697.0, 4, 400.0);
    assert_episode(&format!("{}{s0}", displaced(0.0, 400.0 * V, &["R-SATELLITE"])), 400.0, 2, 0.0);
    // T1 = 1200: the line stays open 300-1500; still four calls.
    assert_episode(&format!("{}{s0}{SATELLITE_HOLD}", displaced(0.0, 1200.0 * V, &["R-SATELLITE"])), 1497.0, 4, 1200.0);
    // Random currents at S = 0: every episode ends, and no AUV calls more than
    // three times per rendezvous (from afar, from P, once again): 3 × 2 × 7.
    for policies in ["\"R-SATELLITE\"", "\"R-GOTO-SATELLITE\"", "\"R-GOTO\", \"R-SATELLITE\""] {
        let text = format!(
            "episodes = 40\n{s0}[current]\nsd_x = 0.3\nsd_y = 0.3\n[replan]\npolicies = [{policies}]\n{SATELLITE_HOLD}"
        );
        let out = auvsim_inproc::run(&scenario(&text)).expect("every episode finishes");
        assert_eq!(out.episodes.len(), 40);
        let calls: Vec<u32> = out.episodes.iter().map(|e| e.sat.calls).collect();
        assert!(calls.iter().all(|c| *c <= 42), "{policies}: {calls:?}");
        assert!(calls.iter().any(|c| *c > 0), "{policies}: the current makes them call");
        let waits = out.trace.iter().filter(|t| t.event == "call_waits").count();
        assert!(waits > 0, "{policies}: some second call waits for its partner");
    }
}

/// A partner lost to a fault releases a waiting second call at the loss.
#[test]
fn satellite_hold_waiting_call_is_released_when_the_partner_is_lost() {
    // Eq. 5, T1 = 650: AUV 1's second call ends at 7027.27 s and waits; AUV 2
    // (back at P at 6777.27, listening until 7077.27) is killed at 7050 s.
    let text = format!(
        "{}{SATELLITE_HOLD}[run]\non_vehicle_loss = \"continue\"\n\
         [[faults]]\ntarget = \"auv:2\"\nat = \"7050s\"\nkind = \"kill\"\n",
        displaced(0.0, 650.0 * V, &["R-SATELLITE"])
    );
    let out = auvsim_inproc::run(&scenario(&text)).expect("the survivor finishes");
    let replies: Vec<(i64, String)> = out
        .trace
        .iter()
        .filter(|t| t.event == "reply" && t.detail.starts_with("to auv:1"))
        .map(|t| (t.t_us, t.detail.clone()))
        .collect();
    assert!(replies.contains(&(7_050_000_000, "to auv:1: proceed at 7050 s".to_string())), "{replies:#?}");
    assert_eq!(out.episodes[0].lost_auvs(), 1);
}

/// The reading through the 7-process iceoryx2 co-sim: the same bytes as in process.
#[test]
fn satellite_hold_is_byte_identical_on_both_transports() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, text) in [
        ("eq5", format!("{}{SATELLITE_HOLD}", displaced(0.0, 650.0 * V, &["R-SATELLITE"]))),
        (
            "noisy",
            format!(
                "seed = 3\nepisodes = 30\n[current]\nsd_x = 0.1\nsd_y = 0.1\n[replan]\npolicies = [\"R-SATELLITE\"]\n{SATELLITE_HOLD}"
            ),
        ),
        (
            "s0",
            format!(
                "episodes = 10\n[constants]\nsatellite_cost_s = 0.0\n[current]\nsd_x = 0.15\n[replan]\npolicies = [\"R-SATELLITE\"]\n{SATELLITE_HOLD}"
            ),
        ),
    ] {
        let ipc = run_scenario(tmp.path(), name, &text, &[]);
        let inproc = run_scenario(tmp.path(), &format!("{name}-inproc"), &text, &["--transport", "inproc"]);
        let csv = |d: &std::path::Path| std::fs::read(d.join("episodes.csv")).unwrap();
        assert_eq!(csv(&ipc), csv(&inproc), "{name}");
        assert_eq!(summary(&ipc)["trace_hash"], summary(&inproc)["trace_hash"], "{name}");
        assert!(std::fs::read_to_string(ipc.join("trace.jsonl")).unwrap().contains("call the satellite again"), "{name}");
    }
}
