"""The run's `campaign.json`: every cell's scenario as self-contained TOML."""

import json
import tomllib


class Cell:
    def __init__(self, index: int, label: dict, scenario_toml: str):
        self.index = index
        self.label = label
        self.scenario_toml = scenario_toml
        self.scenario = tomllib.loads(scenario_toml)

    @property
    def n_auvs(self) -> int:
        return len(self.scenario.get("team", {}).get("start", []))

    @property
    def tracing(self) -> bool:
        return bool(self.scenario.get("run", {}).get("trace", True))

    def traces(self, episode: int) -> bool:
        """Whether `episode` is traced (Rust `Scenario::traces`): `[run] trace`,
        and only episodes below `[run] trace_episodes` when it is set."""
        limit = self.scenario.get("run", {}).get("trace_episodes")
        return self.tracing and (limit is None or episode < int(limit))

    @property
    def seed(self) -> int:
        return int(self.scenario.get("seed", 1))


def load(path) -> list:
    with open(path, "rb") as f:
        cells = json.load(f)
    out = []
    for k, c in enumerate(cells):
        if c["index"] != k:
            raise ValueError("campaign cells out of order")
        out.append(Cell(c["index"], c["label"], c["scenario"]))
    return out
