"""auvsim_fed: write federates for the auvsim co-simulation in Python.

- `auvsim_fed.wire`: the wire contract (ctypes), checked against docs/protocol/layout.json;
- `auvsim_fed.federate`: the sans-IO `Federate` base class and its `Outbox`;
- `auvsim_fed.host`: the loop that speaks the contract (`host.main(make)`);
- `auvsim_fed.ocean`, `auvsim_fed.planner`, `auvsim_fed.wifi`,
  `auvsim_fed.satellite`: base classes of the roles; the planner and the
  gates are the built-in ones (same bytes, docs/PROTOCOL.md §10-§12);
- `auvsim_fed.auv`: the built-in AUV (same bytes, docs/PROTOCOL.md §14),
  with `auvsim_fed.plan` (the plan as an AUV reads it) and
  `auvsim_fed.policies` (policy programs, the `predicted` cost, and the
  `Policy` base class of your own replan policy, put into Algorithm 1 by
  an `Auv` subclass's `custom_policies`; docs/TUTORIAL.md §6), and
  `auvsim_fed.chacha` (the Rust core's random streams, for R-STAR-GOTO)
  and `auvsim_fed.learning` (`learned` costs);
- `auvsim_fed.tap`: a reader of a running co-sim's live tap;
- `auvsim_fed.record`, `auvsim_fed.replay`: a process's record (`--record
  ROLE`) and the federate run again alone from it (`FEDERATE.py --replay
  DIR --role ROLE`, under pdb if you like);
- `auvsim_fed.results`: run a scenario or an experiment through the CLI and
  read its out folder as pandas DataFrames (extra `pandas`);
- `auvsim_fed.errors`, `auvsim_fed.honours`: how a federate's failures are
  named, and the scenario keys it must act on or refuse.

Install: `pip install ./python` (add `[pandas]` for results).
"""

from . import wire  # noqa: F401
from .federate import Federate, Outbox, schedule  # noqa: F401
