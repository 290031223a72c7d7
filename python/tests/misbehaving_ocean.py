"""The scripted ocean, made to break the contract on purpose (tests/federation.rs).

    misbehaving_ocean.py --mode MODE [co-sim arguments]

MODE, each at the first surfacing unless said otherwise:
- `die`: the process SIGKILLs itself;
- `hang`: it stops answering (sleeps for an hour);
- `nan`: its reply carries a position of NaN;
- `tag`: its reply carries an unknown message tag;
- `version`: it speaks protocol 99 from its hello on;
- `v1`: it is a federate of protocol 1: its hello goes to protocol 1's done
  service with protocol 1's report layout (24 bytes, `sent_to` a 64-bit mask);
- `arity`: its `displace` returns two values instead of three (a bug in
  the author's code the SDK names with the hook's file and line);
- `raise`: its `displace` raises (a bug the SDK names with the line).

tests/federation.rs finds the lines by their `BUG(...)` markers.
"""

import argparse
import ctypes
import os
import signal
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "examples", "python"))

from auvsim_fed import wire  # noqa: E402
from auvsim_fed import host  # noqa: E402
from ocean import ScriptedOcean  # noqa: E402


class Misbehaving(ScriptedOcean):
    def __init__(self, scenario, mode):
        super().__init__(scenario)
        self.mode = mode

    def advance(self, inbox, out):
        surfacing = any(m.body == wire.SURFACING for m in inbox)
        if surfacing and self.mode == "die":
            os.kill(os.getpid(), signal.SIGKILL)
        if surfacing and self.mode == "hang":
            time.sleep(3600)
        super().advance(inbox, out)
        for m in out.messages:
            if self.mode == "nan":
                m.pos.x = float("nan")
            if self.mode == "tag":
                m.body = 77


    def displace(self, m):  # BUG(arity): the hook whose answer has the wrong shape
        if self.mode == "arity":
            return 0.0, 0.0
        if self.mode == "raise":
            return self.drift_per_surfacing(m)
        return super().displace(m)

    def drift_per_surfacing(self, m):
        surfacings_so_far = 0
        return 1.0 / surfacings_so_far, 0.0, ""  # BUG(raise): divides by zero


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--mode", required=True, choices=["die", "hang", "nan", "tag", "version", "v1", "arity", "raise"])
    mode = parser.parse_known_args()[0].mode
    if mode == "version":
        wire.PROTOCOL_VERSION = 99
    if mode == "v1":
        class V1Report(wire._Named):
            _type_name = "auvsim::Report"
            _fields_ = [("next_us", ctypes.c_int64), ("next_micro", ctypes.c_uint32), ("slot", ctypes.c_uint16),
                        ("flags", ctypes.c_uint16), ("sent_to", ctypes.c_uint64)]
        wire.PROTOCOL_VERSION = 1
        wire.WireReport = V1Report
        host.V = "auvsim"
    host.main(lambda role, cell: Misbehaving(cell.scenario, mode), parser)
