//! Issue 23 (figures and timeline): what a reader of the outputs sees.

mod common;

/// The largest integer a JavaScript number (an IEEE double) holds exactly.
const JS_SAFE: u64 = 1 << 53;

/// Every flow id in a real co-sim run's `timeline.json` survives a
/// JavaScript parse: at most 2^53, so Perfetto and the replay page do not
/// merge distinct arrows; and distinct ids stay distinct as doubles.
#[test]
fn timeline_flow_ids_survive_a_javascript_parse() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("tl");
    let o = common::auvsim(&["run", "--episodes", "2", "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("timeline.json")).unwrap()).unwrap();
    let events = doc["traceEvents"].as_array().unwrap();
    let flows: Vec<_> = events.iter().filter(|e| e["ph"] == "s" || e["ph"] == "f").collect();
    assert!(flows.iter().any(|e| e["name"] == "report"), "the run has report flows");
    let ids: Vec<u64> = flows.iter().map(|e| e["id"].as_u64().expect("a flow id is an integer")).collect();
    let too_big: Vec<_> = ids.iter().filter(|&&id| id > JS_SAFE).take(3).collect();
    assert!(
        too_big.is_empty(),
        "{} of {} flow ids exceed 2^53, e.g. {too_big:?}",
        ids.iter().filter(|&&i| i > JS_SAFE).count(),
        ids.len()
    );
    // As doubles (what JSON.parse makes of them) the ids are as many as the integers.
    let exact: std::collections::BTreeSet<u64> = ids.iter().copied().collect();
    let doubles: std::collections::BTreeSet<u64> = ids.iter().map(|&i| (i as f64).to_bits()).collect();
    assert_eq!(exact.len(), doubles.len(), "distinct flow ids collapse when parsed as doubles");
}
