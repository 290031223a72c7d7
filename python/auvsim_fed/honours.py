"""Scenario keys a role's federate must act on, or the run is refused.

The built-in ocean reads `[current]`; an outside ocean that ignores it would
give results for a calm sea while the scenario says otherwise, and nobody
would know. So every federate class says which such keys it reads
(`Federate.honours`), and the host checks, the first time it builds a
federate for a cell, that each key the cell sets for the role is among
them. `docs/PROTOCOL.md` §9 lists the keys per role.
"""

from .errors import ScenarioKeyError

# What the cell sets, per role: (key, what it says) for each key in force.
_ZERO_GAUSSIAN = ("mean_x", "mean_y", "sd_x", "sd_y")


def keys_in_force(role: str, scenario: dict) -> list:
    """The keys of `scenario` that `role`'s federate must honour, with what they set."""
    if role == "ocean":
        current = scenario.get("current", {})
        model = current.get("model", "none")
        if model == "none":
            return []
        if model == "gaussian":
            set_ = {k: current.get(k, 0.0) for k in _ZERO_GAUSSIAN if current.get(k, 0.0)}
            if not set_:
                return []  # a Gaussian of zero spread and mean moves nothing
            detail = ", ".join(f"{k} {v}" for k, v in set_.items())
            return [("current", f"model gaussian, {detail}")]
        return [("current", f"model {model}")]
    if role == "planner" and scenario.get("readings", {}).get("eq5_hold") == "satellite":
        return [("readings", "eq5_hold = \"satellite\"")]
    # The channel faults act inside the gates (the Rust gates draw drops from
    # the ChaCha8 stream): a gate must act on them or refuse them.
    channel_kinds = {"satellite": ("outage", "drop"), "wifi": ("blackout", "drop")}.get(role, ())
    faults = [f for f in scenario.get("faults", []) if f.get("target") == role and f.get("kind") in channel_kinds]
    if faults:
        return [("faults", ", ".join(f"a {role} {f['kind']}" for f in faults))]
    return []


def check(role: str, scenario: dict, fed) -> None:
    """Raises `ScenarioKeyError` naming the first key `fed` would drop."""
    honoured = getattr(fed, "honours", frozenset())
    for key, what in keys_in_force(role, scenario):
        if key not in honoured:
            name = type(fed).__name__
            raise ScenarioKeyError(
                f"the scenario's [{key}] ({what}) would be silently dropped: {name} does not list "
                f"\"{key}\" in its `honours`. Run a scenario without it{_WITHOUT.get(key, '')}, "
                f"or make {name} act on it and declare honours = frozenset({{\"{key}\"}})")


# Where to find a scenario without the key, for the message.
_WITHOUT = {"current": " (configs/calm.toml has no current)", "faults": " (or the built-in federate)"}
