//! The fault plan: a vehicle killed at a simulated time, with the survivors
//! finishing the plan (or the run ending, with `abort`), the same on both
//! transports, and nothing left behind.

mod common;
use auvsim_ipc::cleanup::files_with_prefix;
use common::*;

const KILL_AUV2: &str = "episodes = 3\n[current]\nsd_x = 0.05\nsd_y = 0.05\n\
                         [[faults]]\ntarget = \"auv:2\"\nat = \"12000s\"\nkind = \"kill\"\n";

#[test]
fn a_killed_auv_is_lost_and_the_survivor_finishes_the_plan() {
    let tmp = tempfile::tempdir().unwrap();
    let text = format!("{KILL_AUV2}[run]\non_vehicle_loss = \"continue\"\n");
    let prefix = format!("auvsimtest_fault_{}_", std::process::id());
    let ipc = run_scenario(tmp.path(), "kill", &text, &["--prefix", &prefix]);
    let inproc = run_scenario(tmp.path(), "kill-inproc", &text, &["--transport", "inproc"]);
    assert_eq!(std::fs::read(ipc.join("episodes.csv")).unwrap(), std::fs::read(inproc.join("episodes.csv")).unwrap());
    assert_eq!(summary(&ipc)["trace_hash"], summary(&inproc)["trace_hash"]);
    assert_eq!(files_with_prefix(&prefix), Vec::<std::path::PathBuf>::new());
    assert_eq!(processes_mentioning(&prefix), Vec::<u32>::new());

    let csv = std::fs::read_to_string(ipc.join("episodes.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for line in csv.lines().skip(1) {
        let row: Vec<&str> = line.split(',').collect();
        assert_eq!(row[col("lost_auvs")], "1", "{line}");
        assert!(!row[col("auv1_completion_s")].is_empty(), "the survivor reaches END: {line}");
        assert!(row[col("auv2_completion_s")].is_empty(), "the lost AUV does not: {line}");
        // Without its partner, the survivor synchronises over the satellite.
        assert!(row[col("sat_calls")].parse::<u32>().unwrap() >= 1, "{line}");
    }
    // Episode 0 loses AUV 2 at 12 000 s: it links before, never after; its
    // own trace died with its process (on both transports alike).
    let trace = std::fs::read_to_string(ipc.join("trace.jsonl")).unwrap();
    let t_of = |l: &str| -> f64 { l.split("\"t_s\":").nth(1).unwrap().split(',').next().unwrap().parse().unwrap() };
    let links: Vec<f64> = trace
        .lines()
        .filter(|l| l.contains("\"episode\":0,") && l.contains("\"event\":\"link\"") && l.contains("auv:2"))
        .map(t_of)
        .collect();
    assert!(!links.is_empty() && links.iter().all(|t| *t < 12_000.0), "{links:?}");
    assert!(!trace.contains("\"federate\":\"auv:2\""));
}

#[test]
fn with_abort_a_lost_vehicle_ends_the_run_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    // The loss comes in episode 1: episode 0's results are kept and flushed.
    let path = tmp.path().join("abort.toml");
    std::fs::write(&path, format!("{KILL_AUV2}episode = 1\n")).unwrap();
    let out = tmp.path().join("out");
    let o = auvsim(&["run", path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("auv:2 was lost") && err.contains("simulated time 12000 s of cell 0 episode 1"), "{err}");
    assert_eq!(summary(&out)["complete"], false);
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect::<Vec<_>>(), ["0"], "{csv}");
}

#[test]
fn unsupported_faults_are_refused_naming_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, fault, needle) in [
        ("restart", "target = \"clock\"\nat = 10\nkind = \"restart\"", "the clock cannot be restarted"),
        ("restart0", "target = \"auv:1\"\nat = 0\nkind = \"restart\"", "faults[0].at: a restart must come after 0 s"),
        ("unknown", "target = \"auv:1\"\nat = 10\nkind = \"reboot\"", "faults[0].kind: unknown fault `reboot`"),
        ("pause", "target = \"auv:1\"\nat = 10\nkind = \"pause\"", "faults[0].duration_s: required"),
        ("drop", "target = \"wifi\"\nkind = \"drop\"\nprobability = 1.0", "faults[0].probability"),
        ("window", "target = \"wifi\"\nkind = \"blackout\"\nat = 10\nuntil = 5", "faults[0].until"),
        ("ocean", "target = \"ocean\"\nat = 10\nkind = \"kill\"", "faults[0].target"),
        ("nobody", "target = \"auv:7\"\nat = 10\nkind = \"kill\"", "no AUV 7"),
        ("when", "target = \"auv:1\"\nat = \"soon\"\nkind = \"kill\"", "faults[0].at"),
    ] {
        let path = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&path, format!("[[faults]]\n{fault}\n")).unwrap();
        let o = auvsim(&["check", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{name}: {}", stderr(&o));
    }
}

#[test]
fn pausing_and_slowing_processes_changes_wall_time_only() {
    let tmp = tempfile::tempdir().unwrap();
    let base = "episodes = 3\n[current]\nsd_x = 0.08\nsd_y = 0.08\n";
    let faults = "[[faults]]\ntarget = \"auv:1\"\nkind = \"pause\"\nat = 12000\nduration_s = 0.4\n\
                  [[faults]]\ntarget = \"wifi\"\nkind = \"slow\"\nat = \"5000s\"\ndelay_ms = 2\n\
                  [[faults]]\ntarget = \"clock\"\nkind = \"pause\"\nat = 20000\nduration_s = 0.2\nepisode = 1\n";
    let plain = run_scenario(tmp.path(), "plain", base, &[]);
    let faulted = run_scenario(tmp.path(), "faulted", &format!("{base}{faults}"), &["--round-timeout-ms", "5000"]);
    let (a, b) = (summary(&plain), summary(&faulted));
    assert_eq!(a["trace_hash"], b["trace_hash"]);
    assert_eq!(a["episodes_csv_hash"], b["episodes_csv_hash"]);
    let (wa, wb) = (a["wall_time_s"].as_f64().unwrap(), b["wall_time_s"].as_f64().unwrap());
    assert!(wb > wa + 0.3, "the pauses cost wall time: {wa} s without, {wb} s with");
}

#[test]
fn a_satellite_outage_delays_the_calls_made_inside_it() {
    // MODEL.md §8's eq. 5 row T1 = 100 (extra 900 s), with the satellite out
    // until 6000 s: both calls wait for its end; AUV 2 is back at P at 6700 s
    // and links with AUV 1, which holds from 6600 s.
    let mut text = displaced(0.0, 100.0 * V, &["R-SATELLITE"]);
    text.push_str("[[faults]]\ntarget = \"satellite\"\nkind = \"outage\"\nat = 0\nuntil = 6000\nmode = \"wait\"\n");
    let extra = inproc_completion(&text) - exact_baseline_s();
    assert!((extra - (6700.0 - 5527.271728)).abs() < 1e-5, "{extra}");
    // In `fail` mode the calls inside it fail after S, and the AUVs call again.
    let failing = text.replace("mode = \"wait\"", "mode = \"fail\"");
    let s = scenario(&failing);
    let out = auvsim_inproc::run(&s).unwrap();
    assert!(out.episodes[0].sat.failed >= 2, "{:?}", out.episodes[0].sat);
    assert!(out.episodes[0].team_completion_s() > exact_baseline_s() + 900.0);
}

#[test]
fn a_wifi_blackout_holds_links_until_it_ends() {
    // No current: the first YOYO's rendezvous (both at P at 5527.27 s) waits
    // for the blackout to end at 6000 s, through one R-GOTO retry.
    let text = "[[faults]]\ntarget = \"wifi\"\nkind = \"blackout\"\nat = 5000\nuntil = 6000\n";
    let extra = inproc_completion(text) - exact_baseline_s();
    assert!((extra - (6000.0 - 5527.271728)).abs() < 1e-5, "{extra}");
}

#[test]
fn seeded_drops_reproduce_and_agree_across_transports() {
    let tmp = tempfile::tempdir().unwrap();
    let text = "episodes = 10\nseed = 3\n[current]\nsd_x = 0.05\n\
                [[faults]]\ntarget = \"wifi\"\nkind = \"drop\"\nprobability = 0.3\n\
                [[faults]]\ntarget = \"satellite\"\nkind = \"drop\"\nprobability = 0.3\n";
    let ipc = run_scenario(tmp.path(), "drops", text, &[]);
    let inproc = run_scenario(tmp.path(), "drops-inproc", text, &["--transport", "inproc"]);
    let again = run_scenario(tmp.path(), "drops-again", text, &["--transport", "inproc"]);
    let csv = |d: &std::path::Path| std::fs::read(d.join("episodes.csv")).unwrap();
    assert_eq!(csv(&ipc), csv(&inproc));
    assert_eq!(csv(&inproc), csv(&again));
    let trace = std::fs::read_to_string(ipc.join("trace.jsonl")).unwrap();
    assert!(trace.contains("\"event\":\"dropped\""), "some links or sessions were dropped");
    let other = run_scenario(tmp.path(), "drops-seed", text, &["--transport", "inproc", "--seed", "4"]);
    assert_ne!(csv(&inproc), csv(&other));
}

#[test]
fn a_kill_runs_one_episode_in_flight_and_the_summary_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let text = format!("{KILL_AUV2}[run]\non_vehicle_loss = \"continue\"\n");
    let out = run_scenario(tmp.path(), "kill-k", &text, &["--in-flight", "16"]);
    assert_eq!(summary(&out)["in_flight"], 1);
    let plain = run_scenario(tmp.path(), "plain-k", "episodes = 2\n", &["--in-flight", "16"]);
    assert_eq!(summary(&plain)["in_flight"], 16);
}

#[test]
fn a_restarted_auv_rejoins_over_the_satellite_and_the_team_finishes() {
    // No current: AUV 2's mission computer goes down 700 s into its first
    // YOYO. The fresh process asks the planner for its plan and position (one
    // session, S = 600 s) and flies on from where the hull stopped; the team
    // finishes exactly S later than MODEL.md §8's 33 166.630368 s.
    let tmp = tempfile::tempdir().unwrap();
    let text = "[[faults]]\ntarget = \"auv:2\"\nat = \"700s\"\nkind = \"restart\"\n";
    let prefix = format!("auvsimtest_restart_{}_", std::process::id());
    let ipc = run_scenario(tmp.path(), "restart", text, &["--prefix", &prefix]);
    let inproc = run_scenario(tmp.path(), "restart-inproc", text, &["--transport", "inproc"]);
    assert_eq!(std::fs::read(ipc.join("episodes.csv")).unwrap(), std::fs::read(inproc.join("episodes.csv")).unwrap());
    assert_eq!(summary(&ipc)["trace_hash"], summary(&inproc)["trace_hash"]);
    assert_eq!(files_with_prefix(&prefix), Vec::<std::path::PathBuf>::new());
    assert_eq!(processes_mentioning(&prefix), Vec::<u32>::new());
    assert!(ipc.join("parts/auv-2.r1.stats.jsonl").exists(), "the fresh process wrote its own parts");

    let s = summary(&ipc);
    assert_eq!(s["complete"], true);
    let completion = s["team_completion_s"]["mean"].as_f64().unwrap();
    assert!((completion - (exact_baseline_s() + 600.0)).abs() < 1e-5, "{completion}");
    let trace = std::fs::read_to_string(ipc.join("trace.jsonl")).unwrap();
    let hull = "resume at step 2 at (1.883193, 3.126170)";
    assert!(trace.contains(hull), "the planner hands back where the hull stopped");
    assert!(trace.contains("\"federate\":\"auv:2\",\"event\":\"rejoined\""));
}

#[test]
fn restarts_inside_sessions_listens_and_moves_agree_across_transports() {
    // A noisy run restarted at times that fall inside each kind of activity,
    // in a later episode too: both transports give the same bytes.
    let tmp = tempfile::tempdir().unwrap();
    for (k, at) in [5000, 11300, 16690, 33000].iter().enumerate() {
        let text = format!(
            "episodes = 2\n[current]\nsd_x = 0.05\nsd_y = 0.05\n\
             [[faults]]\ntarget = \"auv:{}\"\nat = {at}\nkind = \"restart\"\nepisode = {}\n",
            1 + k % 2,
            k % 2
        );
        let ipc = run_scenario(tmp.path(), &format!("r{at}"), &text, &[]);
        let inproc = run_scenario(tmp.path(), &format!("r{at}-inproc"), &text, &["--transport", "inproc"]);
        let csv = std::fs::read_to_string(ipc.join("episodes.csv")).unwrap();
        assert_eq!(csv, std::fs::read_to_string(inproc.join("episodes.csv")).unwrap(), "restart at {at}");
        assert_eq!(summary(&ipc)["trace_hash"], summary(&inproc)["trace_hash"], "restart at {at}");
        assert_eq!(csv.lines().count(), 3, "both episodes complete: {csv}");
    }
}

/// The seed-3 noisy mission with R-SATELLITE only: in episode 0, auv:2's
/// session is open from 22 187.3 s to 22 787.3 s and auv:1's from 22 458.9 s
/// to 23 058.9 s; auv:1 listens at (1, 5) from 11 059.1 s until auv:2 comes
/// at 11 078.6 s.
const SESSIONS: &str =
    "seed = 3\nepisodes = 2\n[current]\nsd_x = 0.05\nsd_y = 0.05\n[replan]\npolicies = [\"R-SATELLITE\"]\n";

fn restart_of(role: &str, at: f64) -> String {
    format!("{SESSIONS}[[faults]]\ntarget = \"{role}\"\nkind = \"restart\"\nat = {at}\nepisode = 0\n")
}

fn team_completions(out: &std::path::Path) -> Vec<String> {
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    csv.lines().skip(1).map(|l| l.split(',').nth(2).unwrap().to_string()).collect()
}

#[test]
fn every_process_restarts_and_both_transports_give_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    for (role, at) in [("ocean", 700.0), ("planner", 22500.0), ("wifi", 11070.0), ("satellite", 22500.0)] {
        let text = restart_of(role, at);
        let prefix = format!("auvsimtest_prestart_{role}_{}_", std::process::id());
        let ipc = run_scenario(tmp.path(), &format!("{role}-ipc"), &text, &["--prefix", &prefix]);
        let inproc = run_scenario(tmp.path(), &format!("{role}-inproc"), &text, &["--transport", "inproc"]);
        let bytes = |d: &std::path::Path| std::fs::read(d.join("episodes.csv")).unwrap();
        assert_eq!(bytes(&ipc), bytes(&inproc), "{role}");
        assert_eq!(summary(&ipc)["trace_hash"], summary(&inproc)["trace_hash"], "{role}");
        assert_eq!(summary(&ipc)["complete"], true, "{role}: the team finishes");
        assert_eq!(files_with_prefix(&prefix), Vec::<std::path::PathBuf>::new(), "{role}");
        assert_eq!(processes_mentioning(&prefix), Vec::<u32>::new(), "{role}");
        assert!(ipc.join(format!("parts/{role}.r1.stats.jsonl")).exists(), "{role}: a fresh process wrote its parts");
        let trace = std::fs::read_to_string(ipc.join("trace.jsonl")).unwrap();
        assert!(trace.contains(&format!("\"federate\":\"{role}\",\"event\":\"rejoined\"")), "{role}");
    }
}

#[test]
fn a_restarted_wifi_gate_or_ocean_costs_nothing_when_the_auvs_ask_again() {
    // The wifi gate dies while auv:1 listens at (1, 5): its listen is lost,
    // the fresh gate's hello makes it listen again (same deadline), and the
    // link forms when auv:2 arrives, as without the fault. The ocean dies at
    // an instant an AUV surfaces: it asks again and gets the same current.
    let tmp = tempfile::tempdir().unwrap();
    let plain = run_scenario(tmp.path(), "plain", SESSIONS, &["--transport", "inproc"]);
    let wifi = run_scenario(tmp.path(), "wifi", &restart_of("wifi", 11070.0), &["--transport", "inproc"]);
    assert_eq!(team_completions(&wifi), team_completions(&plain));
    let trace = std::fs::read_to_string(wifi.join("trace.jsonl")).unwrap();
    assert!(trace.contains("\"event\":\"resend\",\"detail\":\"listen to the restarted wifi\""), "a listen is resent");
    // The first surfacing of episode 0, to the microsecond.
    let plain_trace = std::fs::read_to_string(plain.join("trace.jsonl")).unwrap();
    let line = plain_trace.lines().find(|l| l.contains("\"event\":\"surfaced\"")).unwrap();
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    let at = v["t_us"].as_i64().unwrap() as f64 / 1e6;
    let ocean = run_scenario(tmp.path(), "ocean", &restart_of("ocean", at), &["--transport", "inproc"]);
    assert_eq!(team_completions(&ocean), team_completions(&plain));
    let trace = std::fs::read_to_string(ocean.join("trace.jsonl")).unwrap();
    assert!(trace.contains("to the restarted ocean"), "the surfacing AUV asks again");
}

#[test]
fn a_restarted_satellite_gate_loses_its_sessions_and_the_auvs_call_again() {
    // Both sessions are open at 22 500 s: the fresh gate has none, the AUVs
    // call again on its hello and pay S again; episode 1 is untouched.
    let tmp = tempfile::tempdir().unwrap();
    let plain = run_scenario(tmp.path(), "plain", SESSIONS, &["--transport", "inproc"]);
    let sat = run_scenario(tmp.path(), "sat", &restart_of("satellite", 22500.0), &["--transport", "inproc"]);
    let (p, s) = (team_completions(&plain), team_completions(&sat));
    assert!(s[0].parse::<f64>().unwrap() > p[0].parse::<f64>().unwrap(), "{s:?} {p:?}");
    assert_eq!(s[1], p[1]);
    let trace = std::fs::read_to_string(sat.join("trace.jsonl")).unwrap();
    assert_eq!(trace.matches("sat_request to the restarted satellite").count(), 2, "both AUVs call again");
}

#[test]
fn a_restarted_planner_rebuilds_from_resent_uplinks_and_every_invariant_holds() {
    // The planner dies with both sessions open: the satellite gate sends
    // their uplinks again on its hello; no vehicle is released while its
    // partner can still come, none waits forever (explore --replay checks
    // every invariant, through the co-sim too).
    let tmp = tempfile::tempdir().unwrap();
    for at in [22500.0, 22800.0, 23000.0] {
        let path = tmp.path().join(format!("planner-{at}.toml"));
        std::fs::write(&path, restart_of("planner", at)).unwrap();
        let o = auvsim(&["explore", "--replay", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{at}: {}{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
    }
    let out = run_scenario(tmp.path(), "p", &restart_of("planner", 22500.0), &["--transport", "inproc"]);
    let trace = std::fs::read_to_string(out.join("trace.jsonl")).unwrap();
    assert!(trace.contains("open session to the restarted planner"), "the gate resends the open uplinks");
}

#[test]
fn a_restart_with_learned_costs_keeps_the_learned_table() {
    // The fresh AUV process reads its host's learners back from the durable
    // log: learned.json and every byte agree across transports.
    let tmp = tempfile::tempdir().unwrap();
    let text = "episodes = 24\nseed = 5\n[current]\nsd_x = 0.1\nsd_y = 0.1\n\
                [replan]\ncost = \"learned\"\nbatch = 4\nexplore_episodes = 12\n\
                [[faults]]\ntarget = \"auv:1\"\nkind = \"restart\"\nat = 20000\nepisode = 9\n\
                [[faults]]\ntarget = \"planner\"\nkind = \"restart\"\nat = 17000\nepisode = 10\n";
    let ipc = run_scenario(tmp.path(), "ipc", text, &[]);
    let inproc = run_scenario(tmp.path(), "inproc", text, &["--transport", "inproc"]);
    let bytes = |d: &std::path::Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(bytes(&ipc, "learned.json"), bytes(&inproc, "learned.json"));
    assert_eq!(bytes(&ipc, "episodes.csv"), bytes(&inproc, "episodes.csv"));
    assert_eq!(summary(&ipc)["trace_hash"], summary(&inproc)["trace_hash"]);
    let file: auvsim_core::learning::LearnedFile = serde_json::from_slice(&bytes(&ipc, "learned.json")).unwrap();
    let n: u32 = file.cells[&0][&1].arms.values().flatten().map(|a| a.n).sum();
    assert!(n > 24, "auv:1 learned from the episodes before its restart too: {n} samples");
}
