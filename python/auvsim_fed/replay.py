"""One Python federate run again alone, from what its process received in a
co-sim run made with `--record ROLE` (record.py; docs/PROTOCOL.md §13).

A federate is a sans-IO state machine, so its grants and inbox decide
everything it sends: fed the recorded rounds through the host's own round
(`Host._round`), the same code sends the same messages and reports, and a
federate changed since the run is caught at the first one that differs,
with both sides and the fields that differ. Nothing else runs (no
iceoryx2, no launcher, no clock), so a debugger sees only this federate:

    python -m pdb examples/python/wifi.py --replay runs/x --role wifi

Exit status 0: every message as recorded; 1: a message differs (or the
federate failed); 2: the folder or its record cannot be read.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

from . import record, wire
from .errors import ProtocolError, describe
from .host import Host, Parts, _by_receiver


class Diverged(Exception):
    """A replayed round sent something other than the record."""


def _zero(v) -> bool:
    if isinstance(v, dict):
        return all(_zero(x) for x in v.values())
    if isinstance(v, list):
        return all(_zero(x) for x in v)
    return v == 0


def _show(m) -> str:
    """A wire struct's fields that are not zero (`from` and `to` always),
    a message's body named."""
    if m is None:
        return "(none)"
    fields = record.encode(m)
    shown = [f"{k}={v}" for k, v in fields.items() if not _zero(v) or k in ("from", "to")]
    if isinstance(m, wire.WireEnvelope):
        shown.insert(0, m.name())
    return ", ".join(shown)


def _compare(rec: record.RoundRecord, groups: list, reports: list) -> None:
    where = f"round {rec.round} (granted by {'the clock' if rec.grantor == wire.CLOCK else wire.role_name(rec.grantor)})"
    if rec.handed_over:
        raise Diverged(f"{where}: the recorded process handed slots over, which a Python host never does")
    want = [wire.role_name(to) for to, _ in rec.sent]
    got = [wire.role_name(to) for to, _ in groups]
    if want != got:
        raise Diverged(f"{where}: sent to {got}, recorded {want}")
    for (to, recorded), (_, replayed) in zip(rec.sent, groups):
        for k in range(max(len(recorded), len(replayed))):
            a = recorded[k] if k < len(recorded) else None
            b = replayed[k] if k < len(replayed) else None
            if a is None or b is None or bytes(a) != bytes(b):
                fields = record.differing_fields(a, b) if a is not None and b is not None else []
                raise Diverged(
                    f"{where}: message {k + 1} to {wire.role_name(to)} differs"
                    + (f" in {', '.join(fields)}" if fields else "")
                    + f"\n  recorded: {_show(a)}\n  replayed: {_show(b)}")
    for k in range(max(len(rec.reports), len(reports))):
        a = rec.reports[k] if k < len(rec.reports) else None
        b = reports[k] if k < len(reports) else None
        if a is None or b is None or bytes(a) != bytes(b):
            fields = record.differing_fields(a, b) if a is not None and b is not None else []
            raise Diverged(
                f"{where}: report {k + 1} differs" + (f" in {', '.join(fields)}" if fields else "")
                + f"\n  recorded: {_show(a)}\n  replayed: {_show(b)}")


def replay(run_dir: str, role: str, make) -> str:
    """Replays `role` from `run_dir`'s record with federates from `make`;
    returns the summary line, raises Diverged at the first difference and
    record.BadRecord when the folder or the record cannot be read."""
    try:
        wire.role_id(role)
    except ValueError as e:
        raise record.BadRecord(f"--role: {e}") from None
    rec_path = record.path(run_dir, role)
    if not os.path.exists(os.path.join(run_dir, "campaign.json")):
        raise record.BadRecord(f"{run_dir}: not a run folder (no campaign.json)")
    if not os.path.exists(rec_path):
        raise record.BadRecord(f"{rec_path}: no record (make the run with --record {role} to replay {role})")
    args = argparse.Namespace(run_dir=run_dir, prefix=None, role=role, wait="block", incarnation=0)
    try:
        host = Host(args, make)
    except ProtocolError as e:  # a role the run's team has not (the campaign is read here)
        raise record.BadRecord(f"--role {role}: {e}") from None
    rounds = messages = 0
    # What the federate writes (part files, durable logs) goes to a scratch
    # folder: the run folder is only read.
    with tempfile.TemporaryDirectory(prefix="auvsim-replay-") as scratch:
        host.parts = Parts(run_dir, role, 0, host.tracing, out_dir=scratch)
        host.durable_path = os.path.join(scratch, "durable.json")
        host.tap, host.tap_readers, host.tap_batch, host.recorder = None, False, [], None
        try:
            f = open(rec_path, "rb")
        except OSError as e:
            raise record.BadRecord(f"{rec_path}: {e.strerror}") from None
        with f:
            for n, raw in enumerate(f, 1):
                try:
                    line = raw.decode("utf-8")
                except UnicodeDecodeError:
                    raise record.BadRecord(f"{rec_path}:{n}: not UTF-8") from None
                rec = record.RoundRecord.parse(line, f"{rec_path}:{n}")
                reports, sent = host._round(rec.grantor, rec.entries, rec.inbox)
                groups = _by_receiver(sent)
                _compare(rec, groups, reports)
                rounds += 1
                messages += len(sent)
        host.parts.finish({})
    return f"replayed {role}: {rounds} rounds, {messages} messages sent, every one as recorded"


def main(args, make) -> int:
    """`--replay DIR --role ROLE` of a federate's script: the exit status."""
    try:
        print(replay(args.replay, args.role, make))
        return 0
    except Diverged as e:
        print(f"error: replay of {args.role}: {e}", file=sys.stderr)
        return 1
    except record.BadRecord as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # the federate's own failure, with its file and line
        print(f"error: replay of {args.role}: {describe(e)}", file=sys.stderr)
        return 1
