"""The scripted ocean, made to speak for others or flood on purpose (tests/trust_identity.rs).

    impostor_ocean.py --mode MODE [co-sim arguments]

MODE, each at the first surfacing it answers unless said otherwise:
- `linked`: adds one LINKED message (from the ocean) to its SURFACED reply;
- `linked-as-wifi`: the same, every message of the sample with `from` = wifi;
- `flood`: sends 1 000 000 SURFACED messages instead of one;
- `hello-planner`: before its own hello, says hello in the planner's name;
- `done-planner`: after its report, sends a done sample in the planner's name;
- `sent-to`: its first report (the first episodes' BEGIN) names a federate outside
  the team in `sent_to`;
- `handover-silent`: after its first SURFACED reply, hands the other AUV a slot one
  second later without a message for it (docs/PROTOCOL.md §3: a hand-over must carry one);
- `handover-begin`: the same, but the hand-over holds a BEGIN entry (only ADVANCE
  may be handed over).
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "examples", "python"))

from auvsim_fed import wire  # noqa: E402
from auvsim_fed import host  # noqa: E402
from ocean import ScriptedOcean  # noqa: E402

PLANNER = 1
WIFI = 2
MODES = ["linked", "linked-as-wifi", "flood", "hello-planner", "done-planner", "sent-to", "handover-silent",
         "handover-begin"]


class Impostor(ScriptedOcean):
    def __init__(self, scenario, mode):
        super().__init__(scenario)
        self.mode = mode
        self.done = False

    def advance(self, inbox, out):
        super().advance(inbox, out)
        if self.done or not out.messages or self.mode not in ("linked", "linked-as-wifi", "flood"):
            return
        self.done = True
        reply = out.messages[-1]
        if self.mode == "flood":
            out.messages.extend([reply] * 999_999)
            return
        partner = [2 if reply.to == wire.auv_id(1) else 1]
        out.send(reply.to, wire.LINKED, partner=partner, time_us=out.now[0] + 5_000_000_000)
        if self.mode == "linked-as-wifi":
            for m in out.messages:
                setattr(m, "from", WIFI)


class ImpostorHost(host.Host):
    mode = ""
    answered = False

    def _report(self, round_, reports, grantor=wire.CLOCK):
        first_surfacing = round_ != wire.HELLO_ROUND and reports and not self.answered
        if round_ == wire.HELLO_ROUND and self.mode == "hello-planner" and not self.answered:
            self._as(PLANNER, round_, [])
        if self.mode == "sent-to" and round_ != wire.HELLO_ROUND and reports:
            wire.set_add(reports[0].sent_to, 40)
        if first_surfacing and any(any(r.sent_to) for r in reports):
            self.answered = True
        super()._report(round_, reports, grantor)
        if first_surfacing and self.answered and self.mode == "done-planner":
            self._as(PLANNER, round_, [])
        if first_surfacing and self.answered and self.mode.startswith("handover-"):
            self._forge_handover(round_, reports[0])

    def _forge_handover(self, round_, report):
        """A hand-over of the report's slot, a second after its instant, to an
        AUV its reply did not go to (so that no message of the ocean waits for
        it there, and the violation named is always the missing message)."""
        target = 1 if wire.auv_id(1) not in wire.set_ids(report.sent_to) else 2
        self.forged_to = target
        service = self._pubsub(f"{host.V}/grant/auv-{target}", wire.WireGrantEntry, wire.GrantHeader, self.n_feds)
        # Kept: a dropped publisher's samples are gone from the queues.
        self.forged = (service, self._publisher(service))
        publisher = self.forged[1]
        kind = wire.BEGIN if self.mode == "handover-begin" else wire.ADVANCE
        entry = wire.WireGrantEntry(at_us=report.at_us + 1_000_000, at_micro=0, slot=report.slot, kind=kind,
                                    until_us=report.at_us + 2_000_000, until_micro=0)
        header = wire.GrantHeader(round=round_, protocol=wire.PROTOCOL_VERSION)
        setattr(header, "from", wire.OCEAN)
        reached = self._send(publisher, header, [entry], wire.WireGrantEntry)
        if reached != 1:
            raise host.ProtocolError("the forged hand-over reached nobody")
        self._event(f"{host.V}/grant/auv-{target}", self.n_feds).notifier_builder().create().notify()

    def _as(self, fed, round_, reports):
        """A done sample on this process's own publisher, in another federate's name."""
        h = wire.DoneHeader(round=round_, grantor=wire.CLOCK, protocol=wire.PROTOCOL_VERSION)
        setattr(h, "from", fed)
        self._send(self.done, h, reports, wire.WireReport)
        self.done_notifier.notify()


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--mode", required=True, choices=MODES)
    ImpostorHost.mode = parser.parse_known_args()[0].mode
    host.Host = ImpostorHost
    host.main(lambda role, cell: Impostor(cell.scenario, ImpostorHost.mode), parser)
