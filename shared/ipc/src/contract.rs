//! The contract's constants in one generated file,
//! `docs/protocol/contract.json`: every tag, flag, special id, bound,
//! service name and size and run-folder file name a federate in another
//! language must use. The Rust test below keeps the file equal to the code
//! (`AUVSIM_BLESS=1` rewrites it); the Python SDK's test
//! (`python/tests/test_contract.py`) checks its own constants against the
//! file, so neither side can drift from the other. Struct layouts are
//! `docs/protocol/layout.json` ([`super::wire::layout_json`]).

use super::services::{grant_name, inbox_name, DONE, INITIAL_SLICE, QUEUE};
use super::tap::{tap_kind, MAX_READERS, READER_QUEUE, TAP, TAP_SLICE};
use super::wire::*;
use auvsim_core::ids::{FedId, Role};
use serde_json::json;

/// The contract file's JSON (pretty, one trailing newline).
pub fn contract_json() -> String {
    let grant_of = |role: Role| grant_name(role.id());
    let doc = json!({
        "protocol": PROTOCOL_VERSION,
        "ids": {
            "CLOCK": CLOCK,
            "OCEAN": Role::Ocean.id().0,
            "PLANNER": Role::Planner.id().0,
            "WIFI": Role::Wifi.id().0,
            "SATELLITE": Role::Satellite.id().0,
            "FIRST_AUV": FedId::auv(1).0,
        },
        "rounds": { "HELLO_ROUND": HELLO_ROUND },
        "time": {
            "NEVER": auvsim_core::time::NEVER,
            "MAX_SIM_US": auvsim_core::time::MAX_SIM_US,
            "LATE_PHASE": auvsim_core::time::LATE_PHASE,
        },
        "grant_flags": { "SHUTDOWN": grant_flags::SHUTDOWN },
        "grant_kind": {
            "BEGIN": grant_kind::BEGIN,
            "ADVANCE": grant_kind::ADVANCE,
            "REJOIN": grant_kind::REJOIN,
            "END": grant_kind::END,
            "ABANDON": grant_kind::ABANDON,
        },
        "entry_flags": { "MAY_HAND_OVER": entry_flags::MAY_HAND_OVER },
        "report_flags": {
            "HAS_NEXT": report_flags::HAS_NEXT,
            "RESTART": report_flags::RESTART,
            "FINISHED": report_flags::FINISHED,
            "HANDED_OFF": report_flags::HANDED_OFF,
        },
        "body_tag": {
            "SURFACING": body_tag::SURFACING,
            "SURFACED": body_tag::SURFACED,
            "LISTEN": body_tag::LISTEN,
            "LINKED": body_tag::LINKED,
            "LISTEN_EXPIRED": body_tag::LISTEN_EXPIRED,
            "SAT_REQUEST": body_tag::SAT_REQUEST,
            "UPLINKED": body_tag::UPLINKED,
            "SESSION_END": body_tag::SESSION_END,
            "REPLY": body_tag::REPLY,
            "CRASHED": body_tag::CRASHED,
        },
        "order_tag": {
            "CONNECT": order_tag::CONNECT,
            "GOTO_CONNECT": order_tag::GOTO_CONNECT,
            "PROCEED_AT": order_tag::PROCEED_AT,
            "GOTO_GO_ON": order_tag::GOTO_GO_ON,
            "FAILED": order_tag::FAILED,
            "RESUME": order_tag::RESUME,
            "CALL_AGAIN": order_tag::CALL_AGAIN,
        },
        "uplink_flags": { "REJOIN": uplink_flags::REJOIN, "HAS_FAILURE": uplink_flags::HAS_FAILURE },
        "rationale_tag": {
            "AT": rationale_tag::AT,
            "NEAR": rationale_tag::NEAR,
            "CANCONNECT": rationale_tag::CANCONNECT,
        },
        "tap_kind": {
            "TRACE": tap_kind::TRACE,
            "EPISODE_END": tap_kind::EPISODE_END,
            "TRACK": tap_kind::TRACK,
        },
        "sets": { "SET_WORDS": auvsim_core::fedset::WORDS },
        "services": {
            "done": DONE,
            // `{slug}`: the role with `:` as `-` (`auv-1`).
            "grant": grant_of(Role::Wifi).replace("wifi", "{slug}"),
            "inbox": inbox_name(Role::Wifi.id()).replace("wifi", "{slug}"),
            "tap": TAP,
            "QUEUE": QUEUE,
            "INITIAL_SLICE": INITIAL_SLICE,
            "TAP_SLICE": TAP_SLICE,
            "TAP_MAX_READERS": MAX_READERS,
            "TAP_READER_QUEUE": READER_QUEUE,
        },
        "run_folder": {
            "campaign": auvsim_core::campaign::FILE,
            "parts": super::parts::PARTS_DIR,
            // `{stem}`: the role's slug, `.r{n}` after it for the n-th restart.
            "stats": "{stem}.stats.jsonl",
            "trace": "{stem}.trace.jsonl",
            // An AUV's track points (only vehicles have tracks).
            "tracks": "{stem}.tracks.jsonl",
            "traffic": "{stem}.traffic.json",
            "error": "{stem}.error",
            "durable": "{slug}.durable.json",
            "record": "{slug}.record.jsonl",
        },
    });
    serde_json::to_string_pretty(&doc).expect("contract serialises") + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The checked-in file is what the code says (regenerate with
    /// `AUVSIM_BLESS=1 cargo test -p auvsim-ipc contract`).
    #[test]
    fn contract_json_in_docs_matches_the_code() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/protocol/contract.json");
        let now = contract_json();
        if std::env::var_os("AUVSIM_BLESS").is_some() {
            std::fs::write(path, &now).unwrap();
        }
        let kept = std::fs::read_to_string(path).unwrap_or_default();
        assert!(kept == now, "docs/protocol/contract.json is stale: rerun with AUVSIM_BLESS=1");
    }

    /// The run-folder names written above are the ones the code uses.
    #[test]
    fn the_run_folder_names_are_the_codes() {
        let dir = std::path::Path::new("/run");
        let wifi = Role::Wifi;
        assert_eq!(super::super::parts::parts_dir(dir), dir.join("parts"));
        assert_eq!(super::super::parts::durable_path(dir, wifi), dir.join("parts/wifi.durable.json"));
        assert_eq!(super::super::record::path(dir, Role::Auv(2)), dir.join("parts/auv-2.record.jsonl"));
        assert_eq!(super::super::parts::federate_error_path(dir, wifi, 1), dir.join("parts/wifi.r1.error"));
        assert_eq!(grant_name(Role::Auv(3).id()), "auvsim/v2/grant/auv-3");
    }
}
