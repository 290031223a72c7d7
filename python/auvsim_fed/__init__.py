"""auvsim_fed: write federates for the auvsim co-simulation in Python.

- `auvsim_fed.wire`: the wire contract (ctypes), checked against docs/protocol/layout.json;
- `auvsim_fed.federate`: the sans-IO `Federate` base class and its `Outbox`;
- `auvsim_fed.host`: the loop that speaks the contract (`host.main(make)`);
- `auvsim_fed.tap`: a reader of a running co-sim's live tap.
"""

from . import wire  # noqa: F401
from .federate import Federate, Outbox, schedule  # noqa: F401
