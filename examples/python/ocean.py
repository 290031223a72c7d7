"""The built-in ocean in Python: no current, or a scripted current.

Gives the same bytes (episodes.csv, trace hash) as the Rust ocean
(`shared/core/src/federates/ocean.rs`) on such a scenario:

    ./run.sh run configs/scripted-current.toml \
        --federate ocean=".venv/bin/python examples/python/ocean.py"

The Gaussian current draws from the Rust ChaCha8 stream and is not
reproduced here: a scenario with one is refused, naming the model.
"""

from auvsim_fed.host import main
from auvsim_fed.ocean import Ocean


class ScriptedOcean(Ocean):
    # It reads [current] and refuses every model it cannot play (below).
    honours = frozenset({"current"})

    def __init__(self, scenario: dict):
        super().__init__()
        current = scenario.get("current", {})
        model = current.get("model", "none")
        if model not in ("none", "scripted"):
            raise ValueError(f"ocean.py plays only current models `none` and `scripted`, not `{model}`")
        self.script = {(e["auv"], e["surfacing"]): (e["dx"], e["dy"]) for e in current.get("script", [])}

    def displace(self, m):
        dx, dy = self.script.get((m.sender - 3, m.count), (0.0, 0.0))
        return dx, dy, ""


if __name__ == "__main__":
    main(lambda role, cell: ScriptedOcean(cell.scenario))
