"""The tutorial's analysis (docs/TUTORIAL.md): the default scenario with the
built-in wifi gate, with the SDK's copy of it, and with the murky one;
compared in pandas.

    .venv/bin/python examples/python/murky_compare.py [EPISODES]
"""

import pathlib
import sys
import tempfile

import pandas as pd

from auvsim_fed import results

HERE = pathlib.Path(__file__).resolve().parent
PY = sys.executable
episodes = int(sys.argv[1]) if len(sys.argv) > 1 else 40

with tempfile.TemporaryDirectory() as tmp:
    runs = {
        "built-in": [],
        "SDK copy": ["--federate", f"wifi={PY} {HERE / 'wifi.py'}"],
        "murky": ["--federate", f"wifi={PY} {HERE / 'murky_wifi.py'}"],
    }
    rows, hashes = {}, {}
    for name, extra in runs.items():
        r = results.run(episodes=episodes, extra=extra, out=pathlib.Path(tmp) / name.replace(" ", "-"))
        ep = r.episodes
        hashes[name] = r.summary_json["trace_hash"][:12]
        rows[name] = {
            "completion_s": ep.team_completion_s.mean(),
            "wifi_attempts": ep.wifi_attempts.mean(),
            "replans": ep.replans.mean(),
        }
table = pd.DataFrame(rows).T.round(1)
table["trace_hash"] = pd.Series(hashes)
print(table.to_string())
