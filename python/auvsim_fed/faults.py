"""The fault plan's process restarts, as the Rust core reads them
(`Scenario::restart_of`, `reaches_process`; docs/FAULTS.md).

A restart of the ocean, the planner or a gate: its process crashes at `at`
(microstep 0, before it handles anything due then), and a fresh one takes
over two microsteps later, from its durable log. A message sent to it at
the instant it crashes does not reach it (its sender drops it).

The SDK plays restarts of these roles; kills and restarts of AUVs (lost
vehicles, mission logs) it does not yet, and such a scenario is refused.
"""

from typing import Optional

from .federate import secs_to_us


def restart_of(scenario: dict, episode: int, role: str) -> Optional[int]:
    """When (µs) the fault plan restarts `role`'s process in `episode`, if it does."""
    for f in scenario.get("faults", []):
        if f.get("kind") == "restart" and f.get("target") == role and int(f.get("episode", 0)) == episode:
            return secs_to_us(float(f["at"]))
    return None


def reaches(scenario: dict, episode: int, role: str, at) -> bool:
    """Whether a message sent to `role` at instant `at` reaches it."""
    t = restart_of(scenario, episode, role)
    return t is None or tuple(at) != (t, 0)


def unsupported(scenario: dict) -> Optional[str]:
    """The first fault the SDK cannot play, described, or None."""
    for k, f in enumerate(scenario.get("faults", [])):
        target = str(f.get("target", ""))
        if f.get("kind") == "kill" or (f.get("kind") == "restart" and target.startswith("auv:")):
            return f"faults[{k}] ({f.get('kind')} of {target})"
    return None
