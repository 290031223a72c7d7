"""Run a scenario or an experiment through the `auvsim` CLI and read what it
wrote as pandas DataFrames.

    from auvsim_fed import results
    r = results.run("configs/default.toml", episodes=50)
    r.episodes.team_completion_s.describe()
    e = results.experiment("configs/experiments/fig5-ocean-spread.toml", runs=20)
    e.summary.pivot(index="value", columns="policy", values="mean_s")

The CLI does the work (both transports, faults, outside federates: every
flag passes through `extra`); this module only starts it and reads its
out folder, so a folder written earlier loads the same way (`load`).
Loading is strict: a file that cannot be parsed, or an `episodes.csv`
whose rows disagree with the run's own count, raises; nothing is skipped.

pandas is an optional dependency: `pip install "./python[pandas]"`.
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import tempfile
from typing import Any, Dict, List, Optional, Sequence, Union

PathLike = Union[str, "os.PathLike[str]"]


class AuvsimError(Exception):
    """The CLI refused the input (exit 2) or the run failed (exit 1)."""

    def __init__(self, code: int, message: str):
        super().__init__(f"auvsim exited with {code}: {message}")
        self.code = code
        self.message = message


def _pandas():
    try:
        import pandas
    except ImportError as e:  # an optional dependency: say how to get it
        raise ImportError('auvsim_fed.results needs pandas: pip install "./python[pandas]"') from e
    return pandas


def binary() -> str:
    """The `auvsim` CLI: `$AUVSIM_BIN`, else `auvsim` on PATH, else this
    repository's release build (when the SDK is used from a checkout)."""
    if os.environ.get("AUVSIM_BIN"):
        return os.environ["AUVSIM_BIN"]
    on_path = shutil.which("auvsim")
    if on_path:
        return on_path
    checkout = pathlib.Path(__file__).resolve().parents[2] / "target" / "release" / "auvsim"
    if checkout.is_file():
        return str(checkout)
    raise FileNotFoundError(
        "the auvsim binary was not found: build it (cargo build --release --workspace) "
        "and put target/release on PATH, or set AUVSIM_BIN")


class Results:
    """An out folder of `auvsim run` or `auvsim experiment`, read on demand."""

    def __init__(self, folder: PathLike):
        self.folder = pathlib.Path(folder)
        if not self.folder.is_dir():
            raise FileNotFoundError(f"{self.folder}: no such out folder")

    def _file(self, name: str) -> pathlib.Path:
        p = self.folder / name
        if not p.is_file():
            raise FileNotFoundError(f"{p}: not in this out folder")
        return p

    def _json(self, name: str) -> Dict[str, Any]:
        with open(self._file(name), encoding="utf-8") as f:
            return json.load(f)

    def _csv(self, name: str):
        return _pandas().read_csv(self._file(name))

    @property
    def summary_json(self) -> Dict[str, Any]:
        """summary.json as a dict (the run's or the experiment's)."""
        return self._json("summary.json")

    @property
    def episodes(self):
        """episodes.csv: one row per episode (team completion, satellite
        calls, wifi links, replans, per-AUV columns). Checked against the
        count summary.json gives."""
        df = self._csv("episodes.csv")
        expected = self.summary_json.get("episodes")
        if isinstance(expected, int) and len(df) != expected:
            raise ValueError(f"{self.folder}/episodes.csv has {len(df)} rows, summary.json says {expected} episodes")
        return df

    @property
    def summary(self):
        """An experiment's summary.csv (one row per cell and policy); for a
        single run, summary.json's scalar fields as a one-row DataFrame."""
        if (self.folder / "summary.csv").is_file():
            return self._csv("summary.csv")
        s = self.summary_json
        flat = {k: v for k, v in s.items() if isinstance(v, (int, float, str, bool)) or v is None}
        return _pandas().DataFrame([flat])

    @property
    def tracks(self):
        """tracks.csv: every vehicle's track events (traced episodes only)."""
        return self._csv("tracks.csv")

    @property
    def timing(self) -> Dict[str, Any]:
        """timing.json as a dict (round latency histogram, per process, per service)."""
        return self._json("timing.json")

    @property
    def processes(self):
        """timing.json's per-process busy, wait and CPU seconds."""
        return _pandas().DataFrame(self.timing.get("processes", []))

    @property
    def services(self):
        """timing.json's messages and bytes per service."""
        return _pandas().DataFrame(self.timing.get("services", []))

    def __repr__(self) -> str:
        return f"Results({str(self.folder)!r})"


def load(folder: PathLike) -> Results:
    """Reads an out folder written earlier."""
    return Results(folder)


def _call(args: List[str], out: Optional[PathLike], cwd: Optional[PathLike]) -> Results:
    folder = pathlib.Path(out) if out is not None else pathlib.Path(tempfile.mkdtemp(prefix="auvsim-"))
    cmd = [binary(), *args, "--out", str(folder), "--quiet"]
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        lines = [line for line in done.stderr.splitlines() if line.startswith("error")]
        raise AuvsimError(done.returncode, lines[-1] if lines else done.stderr.strip())
    return Results(folder)


def _flags(**options: Any) -> List[str]:
    flags: List[str] = []
    for name, value in options.items():
        if value is not None:
            flags += [f"--{name.replace('_', '-')}", str(value)]
    return flags


def run(scenario: Optional[PathLike] = None, *, episodes: Optional[int] = None, seed: Optional[int] = None,
        transport: Optional[str] = None, out: Optional[PathLike] = None, extra: Sequence[str] = (),
        cwd: Optional[PathLike] = None) -> Results:
    """`auvsim run [scenario]` (the built-in default scenario when None).

    `out`: the out folder (default: a fresh temporary folder, kept);
    `extra`: any other flags, e.g. ["--faults", "configs/faults/kill-auv2.toml"].
    Raises `AuvsimError` (exit 2: the input was refused; 1: the run failed).
    """
    args = ["run", *([str(scenario)] if scenario is not None else [])]
    args += _flags(episodes=episodes, seed=seed, transport=transport) + list(extra)
    return _call(args, out, cwd)


def experiment(config: PathLike, *, runs: Optional[int] = None, seed: Optional[int] = None,
               transport: Optional[str] = None, out: Optional[PathLike] = None, extra: Sequence[str] = (),
               cwd: Optional[PathLike] = None) -> Results:
    """`auvsim experiment CONFIG` (one file; for `all`, load each subfolder)."""
    args = ["experiment", str(config), *_flags(runs=runs, seed=seed, transport=transport), *extra]
    return _call(args, out, cwd)
