"""The fault plan's process deaths, as the Rust core reads them
(`Scenario::restart_of`, `lost_at`, `reaches`, `reaches_process`;
docs/FAULTS.md).

- A restart of the ocean, the planner or a gate: its process crashes at
  `at` (microstep 0, before it handles anything due then), and a fresh one
  takes over two microsteps later, from its durable log.
- A kill of an AUV: the vehicle is lost from `at` of its episode on, and
  from 0 s in every later episode; nothing reaches it once lost.
- A restart of an AUV: its process crashes at `at` (it tells the planner
  and the gates, with its mission log), and a fresh one asks the planner
  for its plan and position. The Python AUV (auv.py) plays its own
  crash and rejoin (`plays_own_restart`: the host leaves the crash to
  it); the planner and the gates here play their part (planner.py,
  wifi.py, satellite.py), and the Python AUV resends its request to a
  restarted ocean or gate.

A message sent to a process at the instant it crashes does not reach it
(its sender drops it), nor one sent to a lost vehicle.
"""

from typing import Optional

from .federate import secs_to_us


def sim_seconds(v) -> float:
    """A fault's `at` as written: seconds, or a string like `"12000s"`
    (the launcher has checked it; Rust `sim_seconds`)."""
    if isinstance(v, str):
        text = v.strip()
        return float(text[:-1].strip() if text.endswith("s") else text)
    return float(v)


def _at_us(f: dict) -> int:
    return secs_to_us(sim_seconds(f["at"]))


def restart_of(scenario: dict, episode: int, role: str) -> Optional[int]:
    """When (µs) the fault plan restarts `role`'s process in `episode`, if it does."""
    for f in scenario.get("faults", []):
        if f.get("kind") == "restart" and f.get("target") == role and int(f.get("episode", 0)) == episode:
            return _at_us(f)
    return None


def lost_at(scenario: dict, episode: int, auv: int) -> Optional[int]:
    """From when (µs) AUV `auv` is lost in `episode`: a kill in this episode
    at its `at`, in an earlier one from 0 s; None if it is not lost."""
    times = [0 if int(f.get("episode", 0)) < episode else _at_us(f)
             for f in scenario.get("faults", [])
             if f.get("kind") == "kill" and f.get("target") == f"auv:{auv}" and int(f.get("episode", 0)) <= episode]
    return min(times, default=None)


def is_lost(scenario: dict, episode: int, auv: int, t_us: int) -> bool:
    """Whether AUV `auv` is lost at `t_us` of `episode`."""
    at = lost_at(scenario, episode, auv)
    return at is not None and at <= t_us


def reaches(scenario: dict, episode: int, role: str, at) -> bool:
    """Whether a message sent to `role` at instant `at` reaches it: not at
    the instant its process crashes, nor once it is a lost vehicle."""
    if role.startswith("auv:") and is_lost(scenario, episode, int(role[4:]), at[0]):
        return False
    t = restart_of(scenario, episode, role)
    return t is None or tuple(at) != (t, 0)
