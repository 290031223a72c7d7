"""A reader of a running co-sim's live tap (`auvsim/tap`, docs/protocol/tap.md).

The tap is read-only telemetry: every federate process publishes, after each
round in which it traced something, a slice of `wire.TapEvent` (its trace
events of the round; the planner adds one `episode_end` record per episode).
A reader is a subscriber only. Its queue is bounded and overwrites its oldest
samples when it falls behind, so a slow or stuck reader loses events but can
never slow or change the run.

    from auvsim_fed.tap import TapReader, prefix_of

    with TapReader(prefix_of("runs/my-run")) as tap:
        for e in tap:              # until the run ends
            print(e.t_s, e.federate, e.event, e.detail)

The launcher keeps a running co-sim's iceoryx2 prefix in `<out>/prefix`
(an experiment's in `<out>/work/prefix`) and prints it at start.
"""

import ctypes
import math
import os
import stat
import time
from typing import Iterator, List, Optional

import iceoryx2 as iox2

from . import wire

TAP = "auvsim/tap"
PREFIX_FILE = "prefix"
# How often an empty reader polls, and how often it checks whether the run ended.
POLL_S = 0.005
END_CHECK_S = 0.1


class NoRun(Exception):
    """No co-sim with that prefix or folder is running (or it has no tap)."""


def prefix_of(run_dir: str) -> str:
    """The iceoryx2 prefix of the co-sim running in `run_dir` (`auvsim run --out`)."""
    for d in (run_dir, os.path.join(run_dir, "work")):
        path = os.path.join(d, PREFIX_FILE)
        if os.path.exists(path):
            with open(path, encoding="utf-8") as f:
                return f.read().strip()
    if os.path.exists(os.path.join(run_dir, "summary.json")):
        raise NoRun(f"{run_dir}: the run has ended (summary.json is written)")
    raise NoRun(f"{run_dir}: no co-sim is running there (no `prefix` file)")


class Event:
    """One tap record, decoded: the trace's field names; `x`, `y` are None
    when the event names no position."""

    __slots__ = ("cell", "episode", "t_us", "micro", "fed", "federate", "kind", "event", "x", "y", "detail")

    def __init__(self, raw: wire.TapEvent):
        self.cell, self.episode = raw.cell, raw.episode
        self.t_us, self.micro = raw.t_us, raw.t_micro
        self.fed = raw.fed
        self.federate = wire.role_name(raw.fed)
        self.kind = {wire.TAP_EPISODE_END: "episode_end", wire.TAP_TRACK: "track"}.get(raw.kind, "trace")
        self.event = raw.text("event")
        self.detail = raw.text("detail")
        self.x = raw.x if math.isfinite(raw.x) else None
        self.y = raw.y if math.isfinite(raw.y) else None

    @property
    def t_s(self) -> float:
        return self.t_us / 1e6

    def to_json(self) -> dict:
        return {"cell": self.cell, "episode": self.episode, "t_s": self.t_s, "t_us": self.t_us,
                "micro": self.micro, "federate": self.federate, "kind": self.kind, "event": self.event,
                "x": self.x, "y": self.y, "detail": self.detail}

    def __repr__(self) -> str:
        return f"Event(e{self.episode} {self.t_s:.6f} s {self.federate} {self.event}: {self.detail})"


def root_folder() -> str:
    """This user's iceoryx2 root folder, as `shared/ipc/src/ownership.rs` has it."""
    return f"/tmp/iceoryx2-{os.geteuid()}/"


def run_config(prefix: str):
    """The iceoryx2 config of the run with `prefix`: its prefix and this
    user's own root folder (created 0700; one another user made or may
    write is refused), the same as every Rust process of the run."""
    root = root_folder()
    try:
        os.mkdir(root, 0o700)
    except FileExistsError:
        pass
    st = os.lstat(root)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.geteuid() or st.st_mode & 0o022:
        raise RuntimeError(f"iceoryx2's folder {root} belongs to uid {st.st_uid} (mode {st.st_mode & 0o7777:o}), "
                           f"not to this user (uid {os.geteuid()}) alone: remove it")
    cfg = iox2.config.default()
    cfg.global_cfg.prefix = iox2.FileName.new(prefix)
    cfg.global_cfg.root_path = iox2.Path.new(root)
    return cfg


_config = run_config


def _live_nodes(cfg, except_id=None) -> int:
    mine = repr(except_id) if except_id is not None else None
    n = 0
    for state in iox2.Node.list(iox2.ServiceType.Ipc, cfg):
        if isinstance(state, iox2.NodeState.Alive) and repr(state[0].id) != mine:
            n += 1
    return n


class TapReader:
    """Attaches to the tap of the co-sim with iceoryx2 prefix `prefix`.

    Waits up to `startup_s` for a starting run to open its tap; raises
    `NoRun` if no process of the run lives. Iterating yields `Event`s until
    the run ends or `for_s` wall seconds have passed.

    The launcher removes the run's shared memory as the run ends, usually
    before a reader lets go of it, and iceoryx2 then warns that the files
    are gone; with `quiet` (default) iceoryx2's log level is set to errors
    unless the environment variable IOX2_LOG_LEVEL says otherwise.
    """

    def __init__(self, prefix: str, startup_s: float = 20.0, for_s: Optional[float] = None, quiet: bool = True):
        if quiet:
            iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        self.prefix = prefix
        self.cfg = _config(prefix)
        self.for_s = for_s
        self._started = time.monotonic()
        name = iox2.ServiceName.new(TAP)
        while not iox2.Service.does_exist(name, self.cfg, iox2.MessagingPattern.PublishSubscribe,
                                          iox2.ServiceType.Ipc):
            if _live_nodes(self.cfg) == 0:
                raise NoRun(f"no co-sim is running with iceoryx2 prefix {prefix}")
            if time.monotonic() - self._started > startup_s:
                raise NoRun(f"the co-sim with iceoryx2 prefix {prefix} has no tap after {startup_s} s "
                            "(a run that does not trace has none)")
            time.sleep(0.02)
        self.node = (iox2.NodeBuilder.new().name(iox2.NodeName.new("watch")).config(self.cfg)
                     .signal_handling_mode(iox2.SignalHandlingMode.Disabled).create(iox2.ServiceType.Ipc))
        try:
            # Only the payload type is required (its name, size, alignment): the run set the sizes.
            self.service = self.node.service_builder(name).publish_subscribe(iox2.Slice[wire.TapEvent]).open()
        except iox2.PublishSubscribeOpenError as e:
            if e.args and e.args[0] == "DoesNotExist":
                raise NoRun(f"the co-sim with iceoryx2 prefix {prefix} has ended") from None
            raise
        self.subscriber = self.service.subscriber_builder().create()
        self._seen_publisher = False
        self._ended = False
        self._last_check = 0.0

    def drain(self) -> List[Event]:
        """Every event waiting now (never blocks)."""
        out = []
        size = ctypes.sizeof(wire.TapEvent)
        while True:
            sample = self.subscriber.receive()
            if sample is None:
                break
            # In the 0.10.0 bindings a slice's `payload().len()` counts bytes: the
            # element count is the header's.
            n = sample.header.number_of_elements
            raw = ctypes.string_at(sample.payload_ptr, n * size) if n else b""
            del sample
            out.extend(Event(wire.TapEvent.from_buffer_copy(raw, k * size)) for k in range(n))
        out.sort(key=lambda e: (e.cell, e.episode, e.t_us, e.micro, e.fed))
        return out

    def run_ended(self) -> bool:
        """Whether the run is over: the tap's publishers are gone, or no
        iceoryx2 node of the run lives but this reader's."""
        if self.service.dynamic_config.number_of_publishers > 0:
            self._seen_publisher = True
        elif self._seen_publisher:
            return True
        return _live_nodes(self.cfg, self.node.id) == 0

    def __iter__(self) -> Iterator[Event]:
        while True:
            batch = self.drain()
            yield from batch
            if self.for_s is not None and time.monotonic() - self._started >= self.for_s:
                return
            now = time.monotonic()
            if now - self._last_check >= END_CHECK_S:
                self._last_check = now
                if self.run_ended():
                    yield from self.drain()  # what was queued before the end
                    return
            if not batch:
                time.sleep(POLL_S)

    def close(self) -> None:
        for attr in ("subscriber", "service", "node"):
            if hasattr(self, attr):
                delattr(self, attr)

    def __enter__(self) -> "TapReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
