//! The timing record (timing.json, timing.png, the printed summary) on both
//! transports, and real-time pacing with `--rt-factor`.

mod common;
use auvsim_core::timing::TimingReport;
use common::*;

fn timing(out: &std::path::Path) -> TimingReport {
    serde_json::from_slice(&std::fs::read(out.join("timing.json")).unwrap()).unwrap()
}

#[test]
fn timing_is_recorded_and_well_formed_on_both_transports() {
    let tmp = tempfile::tempdir().unwrap();
    let text = "episodes = 6\n[current]\nsd_x = 0.05\nsd_y = 0.05\n";
    for (name, extra) in [("ipc", vec![]), ("inproc", vec!["--transport", "inproc"])] {
        let out = run_scenario(tmp.path(), name, text, &extra);
        let t = timing(&out);
        let s = summary(&out);
        assert_eq!(t.transport, s["transport"].as_str().unwrap());
        let names: Vec<&str> = t.processes.iter().map(|p| p.name.as_str()).collect();
        if name == "ipc" {
            assert_eq!(names[0], "clock");
            assert_eq!(names.len(), 7, "{names:?}");
            assert_eq!(t.round_latency_us.count, t.clock_rounds, "one latency per clock round");
        } else {
            assert_eq!(names.len(), 1, "{names:?}");
            assert!(names[0].starts_with("auvsim (in process"));
            // In process one round in ROUND_SAMPLE is timed.
            let sampled = t.round_latency_us.count;
            assert!(sampled > 0 && sampled <= t.clock_rounds / auvsim_inproc::ROUND_SAMPLE + 1, "{sampled}");
        }
        for p in &t.processes {
            assert!(p.busy_s >= 0.0 && p.wait_s >= 0.0 && p.busy_s + p.wait_s <= t.wall_time_s + 1.0, "{p:?}");
            assert!(p.cpu_s.is_some(), "{p:?}");
        }
        let r = &t.round_latency_us;
        assert!(r.p50_us <= r.p90_us && r.p90_us <= r.p99_us && r.p99_us <= r.max_us * 1.0001, "{r:?}");
        assert_eq!(r.histogram.iter().map(|b| b.count).sum::<u64>(), r.count);
        assert!(t.simulated_time_s > 6.0 * 33_000.0 && t.sim_to_wall > 1.0, "{t:?}");
        let grant = t.services.iter().find(|s| s.name == "grant").unwrap();
        assert_eq!(grant.bytes, grant.messages * std::mem::size_of::<auvsim_core::clock::GrantEntry>() as u64);
        let inbox = t.services.iter().find(|s| s.name == "inbox/auv:1").unwrap();
        assert_eq!(inbox.bytes, inbox.messages * std::mem::size_of::<auvsim_core::msg::Envelope>() as u64);
        assert!(out.join("timing.png").metadata().unwrap().len() > 10_000);
        assert!(out.join("timing.svg").exists());
        assert!(s["timing"]["round_p99_us"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn rt_factor_keeps_simulated_time_in_step_with_wall_time() {
    // The calm mission takes 33 166.630368 s; at F = that / 2 it should take 2 s.
    let tmp = tempfile::tempdir().unwrap();
    let f = 33_166.630368 / 2.0;
    let out = run_scenario(tmp.path(), "rt", "name = \"rt\"\n", &["--rt-factor", &f.to_string()]);
    let rt = timing(&out).realtime.expect("paced");
    assert!((rt.target_wall_s - 2.0).abs() < 1e-6, "{rt:?}");
    let off = (rt.paced_wall_s - rt.target_wall_s) / rt.target_wall_s;
    assert!(off > -0.01 && off < 0.05, "paced {} s for a {} s target: {rt:?}", rt.paced_wall_s, rt.target_wall_s);
    assert_eq!(summary(&out)["in_flight"], 1, "pacing keeps one episode in flight");

    for (bad, needle) in [
        (vec!["--rt-factor", "0"], "--rt-factor: a number from"),
        (vec!["--rt-factor", "2", "--transport", "inproc"], "iceoryx2"),
    ] {
        let path = tmp.path().join("rt.toml");
        let out = tmp.path().join("refused");
        let mut args = vec!["run", path.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()];
        args.extend(bad);
        let o = auvsim(&args);
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains(needle), "{}", stderr(&o));
        assert!(!out.exists(), "a refused run writes nothing");
    }
}

/// `timeline.json` is a Chrome trace Perfetto opens: a named track per
/// process, spans, and every grant and report flow with both ends.
#[test]
fn a_traced_cosim_run_leaves_a_perfetto_timeline() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("tl");
    let o = common::auvsim(&["run", "--episodes", "3", "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("timeline.json")).unwrap()).unwrap();
    let events = doc["traceEvents"].as_array().unwrap();
    let of = |ph: &str| events.iter().filter(|e| e["ph"] == ph).collect::<Vec<_>>();
    let mut names: Vec<String> = of("M").iter().map(|e| e["args"]["name"].as_str().unwrap().to_string()).collect();
    names.sort();
    assert_eq!(names, ["auv:1", "auv:2", "clock", "ocean", "planner", "satellite", "wifi"]);
    let rounds = common::summary(&out)["clock_rounds"].as_u64().unwrap();
    let clock_spans = of("X").iter().filter(|e| e["pid"] == 0 && e["cat"] == "round").count() as u64;
    assert_eq!(clock_spans, rounds, "one clock span per round");
    let ids = |ph: &str| of(ph).iter().map(|e| e["id"].as_u64().unwrap()).collect::<std::collections::BTreeSet<_>>();
    assert!(!ids("s").is_empty());
    assert_eq!(ids("s"), ids("f"), "every flow has both ends");
    assert!(of("X").iter().all(|e| e["dur"].as_f64().unwrap() >= 0.0 && e["ts"].as_f64().unwrap() >= 0.0));
    // No timeline without a trace, and none in process.
    let quiet = tmp.path().join("nt");
    let o = common::auvsim(&["run", "--episodes", "2", "--no-trace", "--out", quiet.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success());
    assert!(!quiet.join("timeline.json").exists());
}
