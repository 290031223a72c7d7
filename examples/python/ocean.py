"""The built-in ocean in Python: no current, or a scripted current.

Gives the same bytes (episodes.csv, trace hash) as the Rust ocean
(`shared/core/src/federates/ocean.rs`) on such a scenario:

    ./run.sh run configs/scenarios/scripted-current.toml \
        --federate ocean=".venv/bin/python examples/python/ocean.py"

The Gaussian current draws from the Rust ChaCha8 stream and is not
reproduced here: a scenario with one is refused, naming the model.
"""

from auvsim_fed import Federate, wire
from auvsim_fed.host import main


class ScriptedOcean(Federate):
    def __init__(self, scenario: dict):
        current = scenario.get("current", {})
        model = current.get("model", "none")
        if model not in ("none", "scripted"):
            raise ValueError(f"ocean.py plays only current models `none` and `scripted`, not `{model}`")
        self.script = {(e["auv"], e["surfacing"]): (e["dx"], e["dy"]) for e in current.get("script", [])}
        self.surfacings = 0

    def begin_episode(self, episode, out):
        self.surfacings = 0

    def advance(self, inbox, out):
        for m in inbox:
            if m.body != wire.SURFACING or m.sender < 4:
                continue
            auv, count = m.sender - 3, m.count
            dx, dy = self.script.get((auv, count), (0.0, 0.0))
            self.surfacings += 1
            out.trace("current", lambda: f"auv:{auv} surfacing #{count} displaced by ({dx:.6f}, {dy:.6f}) km")
            out.send(m.sender, wire.SURFACED, pos=(m.pos.x + dx, m.pos.y + dy))

    def episode_stats(self):
        return {"Ocean": {"surfacings": self.surfacings}}


if __name__ == "__main__":
    main(lambda role, cell: ScriptedOcean(cell.scenario))
