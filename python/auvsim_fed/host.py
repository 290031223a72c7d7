"""The host loop of an outside federate: speaks the contract of docs/PROTOCOL.md.

It does what `shared/ipc/src/federate_host.rs` does for the built-in
federates: say hello, wait for each round's grant, hand every entry to the
federate instance of its episode slot with the messages due for it, publish
what the federate sent (one sample per receiver), write the part files, and
report to the clock. Everything the clock or a peer sends is checked on
receipt; anything wrong ends the process with one message naming the field.
"""

import argparse
import ctypes
import hashlib
import json
import os
import sys
import time
from typing import Callable, Dict, List, Optional

import iceoryx2 as iox2

from . import campaign as campaign_file
from . import faults
from . import honours
from . import wire
from .federate import Federate, Outbox
from .tap import TAP, run_config

# Service settings: the same numbers as shared/ipc/src/services.rs (an
# opener's requirements must not exceed what the creator set).
QUEUE = 64
# The services of this protocol version (docs/PROTOCOL.md §2); the tap keeps its name.
V = f"auvsim/v{wire.PROTOCOL_VERSION}"
INITIAL_SLICE = 64
# The tap (shared/ipc/src/tap.rs): at most TAP_SLICE events per sample, in
# memory allocated once.
TAP_SLICE = 256
# The tap's readers and their queue (shared/ipc/src/tap.rs).
TAP_MAX_READERS = 8
TAP_READER_QUEUE = 64
IDLE_CHECK_MS = 50
# How long a federate whose send failed waits for the clock's shutdown grant
# before it fails by itself (the Rust host's CLOCK_WORD).
CLOCK_WORD_S = 2.0


from . import record  # noqa: E402
from .errors import ProtocolError, describe  # noqa: E402  (ProtocolError: re-exported, as before)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments the launcher appends to every federate's command line,
    and `--replay DIR` (with `--role`): run the federate alone from a record
    (replay.py), e.g. under `python -m pdb`."""
    parser.add_argument("--run-dir")
    parser.add_argument("--prefix")
    parser.add_argument("--role", required=True)
    parser.add_argument("--wait", default="block", choices=["block", "spin", "hybrid"])
    parser.add_argument("--incarnation", type=int, default=0)
    parser.add_argument("--replay", metavar="DIR",
                        help="run this federate alone from DIR/parts/<role>.record.jsonl (a run made with "
                             "--record ROLE) and fail at the first message that differs")


def main(make: Callable[[str, "campaign_file.Cell"], Federate], parser: Optional[argparse.ArgumentParser] = None):
    """Parses the launcher's arguments and runs until the clock says shut down.

    `make(role, cell)` builds a fresh federate for an episode slot of `cell`.
    On any failure: one line `error: <role> process: <why>` and exit status 1.
    """
    parser = parser or argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args()
    if args.replay is not None:
        from . import replay  # the federate alone: no iceoryx2, no launcher

        sys.exit(replay.main(args, make))
    if args.run_dir is None or args.prefix is None:
        parser.error("--run-dir and --prefix are required (the launcher passes them), unless --replay DIR")
    try:
        Host(args, make).run()
    except Exception as e:  # every failure is named in one line, never a traceback dump
        why = describe(e)  # a bug in the federate's code: with its file and line (errors.py)
        try:  # for the launcher's message, which quotes it, as the built-in federates do
            stem = args.role.replace(":", "-") + (f".r{args.incarnation}" if args.incarnation else "")
            with open(os.path.join(args.run_dir, "parts", f"{stem}.error"), "w", encoding="utf-8") as f:
                f.write(f"{args.role}: {why}")
        except OSError:  # printed only when the launcher cannot quote it: the error shows once
            print(f"error: {args.role} process: {why}", file=sys.stderr)
        sys.exit(1)


def _interruptible(wait):
    """Runs a listener wait; a wait a signal interrupted (a `pause` fault's
    SIGSTOP/SIGCONT, docs/FAULTS.md) is a wake-up with nothing to read, so it
    returns and the caller looks again. Any other wait error is raised."""
    try:
        return wait()
    except iox2.ListenerWaitError as e:
        if "InterruptSignal" in str(e) or "Interrupt" in repr(e):
            return None
        raise


def _copy_out(sample, t) -> list:
    """Copies a received slice out of shared memory into ctypes values.

    The element count is the sample header's `number_of_elements`: in the
    iceoryx2 0.10.0 Python bindings, `payload().len()` of a slice counts bytes.
    """
    n = sample.header.number_of_elements
    size = ctypes.sizeof(t)
    raw = ctypes.string_at(sample.payload_ptr, n * size) if n else b""
    return [t.from_buffer_copy(raw, k * size) for k in range(n)]


def _by_receiver(sent: list) -> list:
    """(receiver, its messages in the order sent), receivers in id order:
    one inbox sample each, as the Rust host sends."""
    return [(to, [m for m in sent if m.to == to]) for to in sorted({m.to for m in sent})]


class _Slot:
    __slots__ = ("cell", "fed", "outbox", "tapped", "tapped_tracks")

    def __init__(self, cell, fed, outbox):
        self.cell, self.fed, self.outbox, self.tapped, self.tapped_tracks = cell, fed, outbox, 0, 0


def _track_detail(t: dict) -> str:
    """The tap's detail of a track point, as Rust's `TapEvent::of_track`:
    `activity,mode,to_x_km,to_y_km,dx_km,dy_km,partner,until_us`."""
    from .planner import rust_float

    mode = t["mode"] if isinstance(t["mode"], str) else t["mode"]["policy"]
    to, d = t.get("to"), t.get("displaced")
    pair = lambda v: [rust_float(v[0]), rust_float(v[1])] if v is not None else ["", ""]  # noqa: E731
    until = t.get("until_us")
    return ",".join([t["activity"], mode, *pair(to), *pair(d), " ".join(str(a) for a in t.get("partner", [])),
                     "" if until is None else str(until)])


class Parts:
    """The part files of this process, in the format `shared/ipc/src/parts.rs` reads."""

    def __init__(self, run_dir: str, role: str, incarnation: int, tracing: bool, out_dir: Optional[str] = None):
        d = out_dir or os.path.join(run_dir, "parts")
        os.makedirs(d, exist_ok=True)
        stem = role.replace(":", "-") + (f".r{incarnation}" if incarnation else "")
        self.stats = open(os.path.join(d, f"{stem}.stats.jsonl"), "w", encoding="utf-8")
        self.trace = open(os.path.join(d, f"{stem}.trace.jsonl"), "w", encoding="utf-8") if tracing else None
        # Only vehicles have tracks (`<stem>.tracks.jsonl`, Rust `tracks::TrackPoint` a line).
        vehicle = role.startswith("auv:")
        self.tracks = open(os.path.join(d, f"{stem}.tracks.jsonl"), "w", encoding="utf-8") \
            if tracing and vehicle else None
        # Each line is sealed by a checksum chain seeded with the file's name
        # and the SHA-256 of the run's campaign.json (docs/PROTOCOL.md §6).
        with open(os.path.join(run_dir, "campaign.json"), "rb") as f:
            campaign = hashlib.sha256(f.read()).hexdigest()
        self.chains = {"stats": f"{stem}.stats.jsonl:{campaign}", "trace": f"{stem}.trace.jsonl:{campaign}",
                       "tracks": f"{stem}.tracks.jsonl:{campaign}"}
        self.traffic_path = os.path.join(d, f"{stem}.traffic.json")
        self.dirty = False

    def _line(self, which: str, value) -> str:
        """`JSON<TAB>SUM`: SUM is the first 16 hex digits of SHA-256(the
        previous line's SUM, or the chain's seed, then the JSON)."""
        text = json.dumps(value, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
        s = hashlib.sha256((self.chains[which] + text).encode("utf-8")).hexdigest()[:16]
        self.chains[which] = s
        return f"{text}\t{s}\n"

    def episode(self, cell: int, episode: int, stats, trace: list, abandoned: bool, tracks: list = ()) -> None:
        if self.trace is not None:
            for e in trace:
                self.trace.write(self._line("trace", e.to_json()))
        if self.tracks is not None:
            for p in tracks:
                self.tracks.write(self._line("tracks", p))
        if not abandoned:
            self.stats.write(self._line("stats", {"cell": cell, "episode": episode, "stats": stats}))
        self.dirty = True

    def flush(self) -> None:
        """Trace and tracks before stats, so a stats line never precedes them."""
        if self.trace is not None:
            self.trace.flush()
        if self.tracks is not None:
            self.tracks.flush()
        self.stats.flush()
        self.dirty = False

    def finish(self, traffic: dict) -> None:
        self.flush()
        with open(self.traffic_path, "w", encoding="utf-8") as f:
            json.dump(traffic, f)


class Host:
    def __init__(self, args, make):
        self.args = args
        self.make = make
        # Cells whose scenario keys this federate was checked against (honours.py).
        self.honour_checked = set()
        self.role = args.role
        self.me = wire.role_id(args.role)
        self.cells = campaign_file.load(os.path.join(args.run_dir, "campaign.json"))
        self.n_auvs = max((c.n_auvs for c in self.cells), default=0)
        self.n_feds = 4 + self.n_auvs
        if self.me >= self.n_feds:
            raise ProtocolError(f"the campaign's teams have only {self.n_auvs} AUVs")
        # The fault plan's restarts of this role (faults.py): per slot, when
        # its process crashes, and once crashed, when the fresh one takes over.
        self.crash: Dict[int, list] = {}
        # What this process leaves for the one that replaces it, by slot
        # (the federates' durable logs), in the form the Rust hosts write.
        self.durable: Dict[int, object] = {}
        self.durable_path = os.path.join(args.run_dir, "parts", f"{args.role.replace(':', '-')}.durable.json")
        if args.incarnation > 0 and os.path.exists(self.durable_path):
            with open(self.durable_path, encoding="utf-8") as f:
                saved = json.load(f)
            self.durable = {int(k): v for k, v in saved.get("logs", {}).items()}
            restore = getattr(make, "restore_learners", None)  # an AUV's `learned` costs (auv.factory)
            if restore is not None:
                restore(saved.get("learners", {}))
        self.tracing = any(c.tracing for c in self.cells)
        self.slots: Dict[int, _Slot] = {}
        self.mailbox: Dict[int, List[wire.WireEnvelope]] = {}
        self.inbox_messages = 0
        self.busy_s = 0.0
        self.wait_s = 0.0

    # ---- iceoryx2 --------------------------------------------------------

    def _pubsub(self, name: str, t, header, max_publishers: int, max_subscribers: int = 1, buffer: int = QUEUE,
                safe_overflow: bool = False):
        b = self.node.service_builder(iox2.ServiceName.new(name)).publish_subscribe(iox2.Slice[t])
        if header is not None:
            b = b.user_header(header)
        b = (b.max_publishers(max_publishers).max_subscribers(max_subscribers).max_nodes(self.n_feds + 3
             + (TAP_MAX_READERS if name == TAP else 0))
             .subscriber_max_buffer_size(buffer).subscriber_max_borrowed_samples(2).history_size(0)
             .enable_safe_overflow(safe_overflow))
        return b.open_or_create()

    def _event(self, name: str, max_notifiers: int):
        return (self.node.service_builder(iox2.ServiceName.new(name)).event().max_notifiers(max_notifiers)
                .max_listeners(1).max_nodes(self.n_feds + 3).open_or_create())

    @staticmethod
    def _publisher(service):
        return (service.publisher_builder().initial_max_slice_len(INITIAL_SLICE)
                .allocation_strategy(iox2.AllocationStrategy.PowerOfTwo)
                .backpressure_strategy(iox2.BackpressureStrategy.DiscardData).create())

    @staticmethod
    def _send(publisher, header, items: list, t) -> int:
        sample = publisher.loan_slice_uninit(len(items))
        if header is not None:
            ctypes.memmove(sample.user_header_ptr, ctypes.byref(header), ctypes.sizeof(header))
        if items:
            buf = (t * len(items))(*items)
            ctypes.memmove(sample.payload_ptr, buf, ctypes.sizeof(buf))
        return sample.assume_init().send()

    def _connect(self):
        # A peer the fault plan killed leaves a dead node that iceoryx2
        # warns about when it cleans it up; the clock names what matters.
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        cfg = run_config(self.args.prefix)
        self.node = (iox2.NodeBuilder.new().name(iox2.NodeName.new(self.role)).config(cfg)
                     .signal_handling_mode(iox2.SignalHandlingMode.Disabled).create(iox2.ServiceType.Ipc))
        if self.args.incarnation > 0:
            # The process this one replaces was SIGKILLed: free its ports first.
            self.node.blocking_cleanup_dead_nodes(iox2.Duration.from_secs(2))
        slug = self.role.replace(":", "-")
        # Grants come from the clock and, as hand-overs, from other
        # federates (docs/PROTOCOL.md §3): this host answers both, and
        # never hands over itself.
        self.grant_service = self._pubsub(f"{V}/grant/{slug}", wire.WireGrantEntry, wire.GrantHeader, self.n_feds)
        self.grants = self.grant_service.subscriber_builder().create()
        self.grant_event = self._event(f"{V}/grant/{slug}", self.n_feds)
        self.grant_listener = self.grant_event.listener_builder().create()
        self.inbox_service = self._pubsub(f"{V}/inbox/{slug}", wire.WireEnvelope, None, self.n_feds)
        self.inbox = self.inbox_service.subscriber_builder().create()
        self.done_service = self._pubsub(f"{V}/done", wire.WireReport, wire.DoneHeader, self.n_feds)
        self.done = self._publisher(self.done_service)
        self.done_event = self._event(f"{V}/done", self.n_feds)
        self.done_notifier = self.done_event.notifier_builder().create()
        self.outs = {}
        self.tap = None
        if self.tracing:
            tap = self._pubsub(TAP, wire.TapEvent, None, self.n_feds, TAP_MAX_READERS, TAP_READER_QUEUE, True)
            self.tap_service = tap
            self.tap = (tap.publisher_builder().initial_max_slice_len(TAP_SLICE)
                        .allocation_strategy(iox2.AllocationStrategy.Static).create())
        self.tap_readers = False

    def _out(self, to: int):
        if to not in self.outs:
            slug = wire.role_name(to).replace(":", "-")
            service = self._pubsub(f"{V}/inbox/{slug}", wire.WireEnvelope, None, self.n_feds)
            self.outs[to] = (service, self._publisher(service))
        return self.outs[to][1]

    def _report(self, round_: int, reports: list, grantor: int = wire.CLOCK) -> None:
        header = wire.DoneHeader(round=round_, grantor=grantor, protocol=wire.PROTOCOL_VERSION)
        setattr(header, "from", self.me)
        reached = self._send(self.done, header, reports, wire.WireReport)
        if reached != 1:
            raise ProtocolError("the clock did not receive its report (clock gone or queue full)")
        if self.args.wait != "spin":
            self.done_notifier.notify()

    def _wait_grant(self, within_s: float | None = None):
        """The next grant sample as (header, entries); with `within_s`, None
        if none came in that many wall seconds."""
        parent = self._parent
        deadline = None if within_s is None else time.monotonic() + within_s
        while True:
            sample = self.grants.receive()
            if sample is not None:
                header = wire.GrantHeader.from_buffer_copy(ctypes.string_at(sample.user_header_ptr,
                                                                            ctypes.sizeof(wire.GrantHeader)))
                entries = _copy_out(sample, wire.WireGrantEntry)
                return header, entries
            if self.args.wait == "spin":
                continue
            _interruptible(self.grant_listener.try_wait)
            sample = self.grants.receive()
            if sample is not None:
                header = wire.GrantHeader.from_buffer_copy(ctypes.string_at(sample.user_header_ptr,
                                                                            ctypes.sizeof(wire.GrantHeader)))
                return header, _copy_out(sample, wire.WireGrantEntry)
            _interruptible(lambda: self.grant_listener.timed_wait(iox2.Duration.from_millis(IDLE_CHECK_MS)))
            if os.getppid() != parent:
                raise ProtocolError("the launcher is gone, exiting")
            if deadline is not None and time.monotonic() >= deadline:
                return None

    # ---- validation ----------------------------------------------------------

    def _check_message(self, m: wire.WireEnvelope) -> None:
        sender = m.sender
        who = f"a malformed message from federate {sender}"
        if sender >= self.n_feds:
            raise ProtocolError(f"{who}: field `from` = {sender} is not a federate of this team (0..{self.n_feds})")
        who = f"a malformed message from {wire.role_name(sender)}"
        if m.to != self.me:
            raise ProtocolError(f"{who}: field `to` = {m.to} but the message arrived at {self.role} ({self.me})")
        if m.body not in wire.BODY_NAMES:
            raise ProtocolError(f"{who}: field `body` = {m.body} is not a message kind (1..=10)")
        if not (0 <= m.sent_us <= wire.MAX_SIM_US or m.sent_us == wire.NEVER):
            raise ProtocolError(f"{who}: field `sent_us` = {m.sent_us} µs is outside 0..=2^53")

    # ---- the loop --------------------------------------------------------

    def _round(self, grantor: int, entries: list, samples: list) -> tuple:
        """One round, sans I/O: the inbox samples taken, then every entry
        applied. Returns (reports, messages sent); the live loop and the
        replay (replay.py) both run this."""
        for sample in samples:
            for m in sample:
                self._check_message(m)
                self.mailbox.setdefault(m.slot, []).append(m)
        reports, sent = [], []
        for entry in entries:
            at = (entry.at_us, entry.at_micro)
            inbound = []
            if entry.kind in (wire.ADVANCE, wire.REJOIN):
                waiting = self.mailbox.get(entry.slot, [])
                inbound = [m for m in waiting if m.delivery() <= at]
                self.mailbox[entry.slot] = [m for m in waiting if m.delivery() > at]
                inbound.sort(key=wire.WireEnvelope.order_key)
                for m in inbound:
                    if m.delivery() < at:
                        raise ProtocolError(
                            f"a message from {wire.role_name(m.sender)} ({m.name()}) was sent at {m.sent}, "
                            f"before the instant it could reach {self.role} ({at}): field `sent_us` is a time "
                            "in the past")
            self.inbox_messages += len(inbound)
            if grantor != wire.CLOCK and (entry.kind != wire.ADVANCE
                                          or not any(m.sender == grantor for m in inbound)):
                raise ProtocolError(f"protocol violation by {wire.role_name(grantor)}: it handed over slot "
                                    f"{entry.slot} at {at} without a message for it (docs/PROTOCOL.md §3)")
            r = self._apply(entry, inbound, sent)
            if r is not None:
                reports.append(r)
        return reports, sent

    def _apply(self, entry: wire.WireGrantEntry, inbound: list, sent: list):
        slot = entry.slot
        at = (entry.at_us, entry.at_micro)
        if entry.kind in (wire.BEGIN, wire.REJOIN):
            if entry.cell >= len(self.cells):
                raise ProtocolError(f"a grant for cell {entry.cell}: the campaign has {len(self.cells)} cells")
            cell = self.cells[entry.cell]
            inst = self.slots.get(slot)
            if entry.kind == wire.REJOIN or inst is None or inst.cell != entry.cell:
                fed = self.make(self.role, cell)
                if entry.cell not in self.honour_checked:
                    honours.check(self.role, cell.scenario, fed)
                    self.honour_checked.add(entry.cell)
                inst = _Slot(entry.cell, fed, Outbox(self.me, slot, cell.tracing))
                self.slots[slot] = inst
            inst.outbox.begin_episode(entry.cell, entry.episode)
            # Only the episodes the cell traces (`[run] trace_episodes`), as the Rust host.
            inst.outbox.tracing = cell.traces(entry.episode)
            inst.tapped = inst.tapped_tracks = 0
            own = getattr(inst.fed, "plays_own_restart", False)  # an AUV crashes itself (auv.py)
            if entry.kind == wire.BEGIN:
                self.crash[slot] = [None if own else faults.restart_of(cell.scenario, entry.episode, self.role), None]
                inst.fed.begin_episode(entry.episode, inst.outbox)
            else:
                # A fresh process takes over: what the old one left on disk.
                self.crash[slot] = [None, None]
                inst.outbox.now = at
                log = self.durable.pop(slot, None)
                if log is not None:
                    inst.fed.restore(log)
                inst.fed.rejoin(entry.episode, inst.outbox)
        inst = self.slots.get(slot)
        if inst is None:
            raise ProtocolError(f"a grant for slot {slot}, which no BEGIN started")
        restart = False
        crash = self.crash.setdefault(slot, [None, None])
        if entry.kind == wire.ADVANCE:
            inst.outbox.now = at
            if crash[1] is not None:
                pass  # down: the process is being replaced
            elif crash[0] is not None and at[0] >= crash[0]:
                # The fault plan's restart: crashed now, before handling
                # anything due; a fresh process takes over two microsteps on.
                crash[0], crash[1] = None, (at[0], at[1] + 2)
                restart = True
                log = inst.fed.durable_log()
                if log is not None:
                    self.durable[slot] = log
            else:
                inst.fed.advance(inbound, inst.outbox)
                if inst.outbox.restart:  # the federate crashed itself: the clock replaces the process
                    inst.outbox.restart = False
                    restart = True
                    log = inst.fed.durable_log()
                    if log is not None:
                        self.durable[slot] = log
        elif entry.kind in (wire.END, wire.ABANDON):
            abandoned = entry.kind == wire.ABANDON
            stats = "Idle" if abandoned else inst.fed.episode_stats()
            self.parts.episode(inst.cell, inst.outbox.episode, stats, inst.outbox.trace_events, abandoned,
                               inst.outbox.tracks)
            if self.tap_readers and self.role == "planner":
                self._tap_end(inst, at, abandoned)
            inst.outbox.trace_events = []
            inst.outbox.tracks = []
            return None
        elif entry.kind not in (wire.BEGIN, wire.REJOIN):
            raise ProtocolError(f"a malformed grant from the clock: field `kind` = {entry.kind} is not a grant kind")
        if self.tap is not None:
            self._tap_trace(inst)
        nxt = inst.fed.next_event()
        if crash[1] is not None:
            nxt = crash[1]
        elif crash[0] is not None:
            nxt = min(nxt, (crash[0], 0)) if nxt is not None else (crash[0], 0)
        # Nothing reaches a process at the instant it crashes (faults.py).
        cell_scenario = self.cells[inst.cell].scenario
        inst.outbox.messages = [
            m for m in inst.outbox.messages
            if faults.reaches(cell_scenario, inst.outbox.episode, wire.role_name(m.to), inst.outbox.now)]
        # The instant `at` alone, whatever the entry's bound: a chain is
        # allowed, never required (docs/PROTOCOL.md §3).
        report = wire.WireReport(slot=slot, flags=0, at_us=at[0], at_micro=at[1])
        if restart:
            report.flags |= wire.RESTART
            self._write_durable()
        if nxt is not None:
            if tuple(nxt) <= at:
                raise ProtocolError(f"the federate asked for its next event at {tuple(nxt)}, not after {at}")
            report.next_us, report.next_micro = nxt
            report.flags |= wire.HAS_NEXT
        if inst.fed.finished():
            report.flags |= wire.FINISHED
        for m in inst.outbox.messages:
            wire.set_add(report.sent_to, m.to)
        sent.extend(inst.outbox.messages)
        inst.outbox.messages = []
        return report

    def _write_durable(self) -> None:
        """The durable logs, before the report that says this process restarts
        (the clock replaces it next): written whole, then renamed."""
        tmp = self.durable_path + ".tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            learners = getattr(self.make, "durable_learners", None)  # an AUV's `learned` costs (auv.factory)
            json.dump({"logs": {str(k): v for k, v in sorted(self.durable.items())},
                       "learners": learners() if learners is not None else {}}, f)
        os.replace(tmp, self.durable_path)

    def _tap_trace(self, inst: _Slot) -> None:
        if not self.tap_readers:  # nobody reads: nothing to build
            inst.tapped = len(inst.outbox.trace_events)
            inst.tapped_tracks = len(inst.outbox.tracks)
            return
        for e in inst.outbox.trace_events[inst.tapped:]:
            x, y = e.facts.get("point") or (float("nan"), float("nan"))
            t = wire.TapEvent(t_us=e.t_us, t_micro=e.micro, cell=e.cell, episode=e.episode, fed=e.fed,
                              kind=wire.TAP_TRACE, x=x, y=y)
            t.event[:] = bytes(e.event.encode()[:23]).ljust(24, b"\0")
            t.detail[:] = bytes(e.detail.encode()[:199]).ljust(200, b"\0")
            self.tap_batch.append(t)
        inst.tapped = len(inst.outbox.trace_events)
        # An AUV's track points after its trace events, as the Rust tap.
        for p in inst.outbox.tracks[inst.tapped_tracks:]:
            tr = p["track"]
            t = wire.TapEvent(t_us=p["t_us"], t_micro=p["micro"], cell=p["cell"], episode=p["episode"], fed=self.me,
                              kind=wire.TAP_TRACK, x=tr["x"], y=tr["y"])
            t.event[:] = bytes(tr["event"].encode()[:23]).ljust(24, b"\0")
            t.detail[:] = bytes(_track_detail(tr).encode()[:199]).ljust(200, b"\0")
            self.tap_batch.append(t)
        inst.tapped_tracks = len(inst.outbox.tracks)

    def _tap_end(self, inst: _Slot, at, abandoned: bool) -> None:
        t = wire.TapEvent(t_us=at[0], t_micro=at[1], cell=inst.cell, episode=inst.outbox.episode, fed=self.me,
                          kind=wire.TAP_EPISODE_END, x=float("nan"), y=float("nan"))
        t.event[:] = b"episode_end".ljust(24, b"\0")
        t.detail[:] = (b"abandoned" if abandoned else b"completed").ljust(200, b"\0")
        self.tap_batch.append(t)

    def _shut_down(self, header) -> None:
        """The clock's shutdown grant: write what this process has and say done."""
        learned = getattr(self.make, "learned_tables", None)  # an AUV's `learned` costs (auv.factory)
        tables = learned() if learned is not None else {}
        if tables:
            stem = self.role.replace(":", "-") + (f".r{self.args.incarnation}" if self.args.incarnation else "")
            with open(os.path.join(self.args.run_dir, "parts", f"{stem}.learned.json"), "w", encoding="utf-8") as f:
                json.dump(tables, f, separators=(",", ":"), allow_nan=False)
        self.parts.finish({"inbox_messages": self.inbox_messages,
                           "timing": {"name": self.role, "busy_s": self.busy_s, "wait_s": self.wait_s,
                                      "cpu_s": time.process_time()}})
        self._report(header.round, [], getattr(header, "from"))

    def run(self) -> None:
        self._parent = os.getppid()
        self._connect()
        self.parts = Parts(self.args.run_dir, self.role, self.args.incarnation, self.tracing)
        self.recorder = record.Recorder.from_env(self.args.run_dir, self.role, self.args.incarnation)
        self.tap_batch = []
        self._report(wire.HELLO_ROUND, [])
        t_mark = time.perf_counter()
        while True:
            header, entries = self._wait_grant()
            now = time.perf_counter()
            self.wait_s += now - t_mark
            t_mark = now
            grantor = getattr(header, "from")
            if header.protocol != wire.PROTOCOL_VERSION:
                who = "the clock" if grantor == wire.CLOCK else wire.role_name(grantor)
                raise ProtocolError(f"{who} speaks auvsim protocol {header.protocol}, "
                                    f"this federate speaks {wire.PROTOCOL_VERSION}")
            if header.flags & wire.SHUTDOWN:
                self.busy_s += time.perf_counter() - t_mark
                self._shut_down(header)
                return
            samples = []
            while True:
                sample = self.inbox.receive()
                if sample is None:
                    break
                samples.append(_copy_out(sample, wire.WireEnvelope))
            # Whether anybody reads the tap this round (one read of shared memory).
            self.tap_readers = self.tap is not None and self.tap_service.dynamic_config.number_of_subscribers > 0
            reports, sent = self._round(grantor, entries, samples)
            groups = _by_receiver(sent)
            if self.recorder is not None:
                self.recorder.round(header.round, grantor, entries, samples, groups, reports)
            for to, group in groups:
                if self._send(self._out(to), None, group, wire.WireEnvelope) != 1:
                    # The clock may have ended the run (a violation elsewhere)
                    # and shut the receiver down: then the clock names the
                    # cause, and this process ends in order (as the Rust host).
                    late = self._wait_grant(within_s=CLOCK_WORD_S)
                    if late is not None and late[0].flags & wire.SHUTDOWN:
                        self.busy_s += time.perf_counter() - t_mark
                        self._shut_down(late[0])
                        return
                    raise ProtocolError(f"messages to {wire.role_name(to)} were not delivered (inbox full or gone)")
            for k in range(0, len(self.tap_batch), TAP_SLICE):
                self._send(self.tap, None, self.tap_batch[k:k + TAP_SLICE], wire.TapEvent)
            self.tap_batch = []
            if self.parts.dirty:
                self.parts.flush()
            if header.delay_us > 0:
                time.sleep(header.delay_us / 1e6)
            self.busy_s += time.perf_counter() - t_mark
            t_mark = time.perf_counter()
            self._report(header.round, reports, grantor)
