"""The SDK's constants match docs/protocol/contract.json, which a Rust test
(`contract::tests::contract_json_in_docs_matches_the_code`) keeps equal to
the Rust code: tags, flags, ids, bounds, service names and sizes, run-folder
file names. A constant changed on one side only fails here."""

import json
import os
import pathlib

import pytest

from auvsim_fed import host, record, tap, wifi, wire

CONTRACT = json.loads((pathlib.Path(__file__).resolve().parents[2] / "docs" / "protocol" / "contract.json")
                      .read_text())

# (group in the file, name in the file) -> the SDK's value
SDK = {
    ("protocol",): wire.PROTOCOL_VERSION,
    ("ids", "CLOCK"): wire.CLOCK,
    ("ids", "OCEAN"): wire.OCEAN,
    ("ids", "PLANNER"): wire.PLANNER,
    ("ids", "WIFI"): wire.WIFI,
    ("ids", "SATELLITE"): wire.SATELLITE,
    ("ids", "FIRST_AUV"): wire.auv_id(1),
    ("rounds", "HELLO_ROUND"): wire.HELLO_ROUND,
    ("time", "NEVER"): wire.NEVER,
    ("time", "MAX_SIM_US"): wire.MAX_SIM_US,
    ("time", "LATE_PHASE"): wifi.LATE_PHASE,
    ("grant_flags", "SHUTDOWN"): wire.SHUTDOWN,
    ("entry_flags", "MAY_HAND_OVER"): wire.MAY_HAND_OVER,
    ("uplink_flags", "REJOIN"): wire.UPLINK_REJOIN,
    ("uplink_flags", "HAS_FAILURE"): wire.UPLINK_HAS_FAILURE,
    ("tap_kind", "TRACE"): wire.TAP_TRACE,
    ("tap_kind", "EPISODE_END"): wire.TAP_EPISODE_END,
    ("tap_kind", "TRACK"): wire.TAP_TRACK,
    ("sets", "SET_WORDS"): wire.SET_WORDS,
    ("services", "done"): f"{host.V}/done",
    ("services", "grant"): f"{host.V}/grant/{{slug}}",
    ("services", "inbox"): f"{host.V}/inbox/{{slug}}",
    ("services", "tap"): tap.TAP,
    ("services", "QUEUE"): host.QUEUE,
    ("services", "INITIAL_SLICE"): host.INITIAL_SLICE,
    ("services", "TAP_SLICE"): host.TAP_SLICE,
    ("services", "TAP_MAX_READERS"): host.TAP_MAX_READERS,
    ("services", "TAP_READER_QUEUE"): host.TAP_READER_QUEUE,
}
# Groups whose every name is a `wire` constant of the same name.
SAME_NAMES = ["grant_kind", "report_flags", "body_tag", "order_tag", "rationale_tag"]


def value(*path):
    v = CONTRACT
    for k in path:
        v = v[k]
    return v


@pytest.mark.parametrize("path", sorted(SDK), ids=lambda p: ".".join(p))
def test_each_constant_is_the_contracts(path):
    assert SDK[path] == value(*path)


@pytest.mark.parametrize("group", SAME_NAMES)
def test_each_tag_of_a_group_is_the_contracts(group):
    for name, tag in CONTRACT[group].items():
        assert getattr(wire, name) == tag, f"{group}.{name}"


def test_every_constant_of_the_contract_is_checked():
    """A constant added to the contract must be added here too."""
    checked = set(SDK) | {(g, n) for g in SAME_NAMES for n in CONTRACT[g]} | {("run_folder", n) for n in
                                                                                CONTRACT["run_folder"]}
    listed = {(g,) if not isinstance(v, dict) else None for g, v in CONTRACT.items()} - {None}
    listed |= {(g, n) for g, v in CONTRACT.items() if isinstance(v, dict) for n in v}
    assert listed == checked


def test_the_run_folder_names_are_the_contracts(tmp_path):
    names = CONTRACT["run_folder"]
    (tmp_path / names["parts"]).mkdir()
    (tmp_path / names["campaign"]).write_text("[]")
    parts = host.Parts(str(tmp_path), "auv:2", 1, tracing=True)
    parts.finish({})
    wifi = host.Parts(str(tmp_path), "wifi", 0, tracing=True)
    wifi.finish({})
    made = sorted(os.listdir(tmp_path / names["parts"]))
    vehicle = [names[k].replace("{stem}", "auv-2.r1") for k in ("stats", "trace", "tracks", "traffic")]
    gate = [names[k].replace("{stem}", "wifi") for k in ("stats", "trace", "traffic")]  # only vehicles have tracks
    assert made == sorted(vehicle + gate)
    assert record.path(str(tmp_path), "auv:2") == str(tmp_path / names["parts"] / names["record"].replace(
        "{slug}", "auv-2"))
