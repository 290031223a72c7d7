"""Watch a running co-sim from Python: one line per tap event, until the run ends.

    .venv/bin/python examples/python/watch.py RUN_DIR [--for SECONDS] [--json]
    .venv/bin/python examples/python/watch.py --prefix PREFIX

RUN_DIR is the run's out folder (`auvsim run --out RUN_DIR`); the launcher
keeps the run's iceoryx2 prefix there while the co-sim runs. The last line,
on stderr, counts what was seen. The same as `auvsim watch`, through the SDK.
"""

import argparse
import json
import sys

from auvsim_fed.tap import NoRun, TapReader, prefix_of


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", nargs="?")
    p.add_argument("--prefix")
    p.add_argument("--for", dest="for_s", type=float)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    if (args.run_dir is None) == (args.prefix is None):
        p.error("give a run folder or --prefix, not both")
    events = ends = 0
    try:
        with TapReader(args.prefix or prefix_of(args.run_dir), for_s=args.for_s) as tap:
            for e in tap:
                events += 1
                ends += e.kind == "episode_end"
                if args.json:
                    print(json.dumps(e.to_json()), flush=True)
                else:
                    at = f"({e.x:.4f}, {e.y:.4f})" if e.x is not None else "-"
                    print(f"e{e.episode:<4} {e.t_s:>14.6f} s  {e.federate:<10} {e.event:<18} {at:<20} {e.detail}",
                          flush=True)
    except NoRun as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"watch.py: {events} events, {ends} episode ends; stopped", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    print(f"watch.py: {events} events, {ends} episode ends; the run ended", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
