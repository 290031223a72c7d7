#!/usr/bin/env python3
"""Turn a sweep.py JSON list into Markdown tables (N x core).

usage: python3 table.py results/sweep.json
"""
import json
import sys


def main():
    rows = json.load(open(sys.argv[1]))
    runs = [r for r in rows if not r.get("meta") and "n" in r]
    cores = []
    for r in runs:
        if r["core"] not in cores:
            cores.append(r["core"])
    ns = sorted({r["n"] for r in runs})
    cell = {(r["core"], r["n"]): r for r in runs}

    def fmt(r, key):
        if r is None:
            return "-"
        if not r.get("ok"):
            return "FAIL"
        v = f"{r[key]:,.0f}"
        if r.get("foreign_cpu_pct", 0) >= 10:
            v += "*"
        return v

    for title, key in (("time grants/s = (N+1)*K / wall_s", "time_grants_per_s"),
                       ("steps/s = K / wall_s", "steps_per_s"),
                       ("mean step latency, us", "mean_step_latency_us"),
                       ("p99 step latency, us", "p99_step_latency_us")):
        print(f"**{title}**\n")
        print("| N | " + " | ".join(cores) + " |")
        print("|---:|" + "---:|" * len(cores))
        for n in ns:
            print(f"| {n} | " + " | ".join(fmt(cell.get((c, n)), key) for c in cores) + " |")
        print()
    print("**steps K per cell / foreign CPU % during the run**\n")
    print("| N | " + " | ".join(cores) + " |")
    print("|---:|" + "---:|" * len(cores))
    for n in ns:
        out = []
        for c in cores:
            r = cell.get((c, n))
            out.append("-" if r is None else f"{r.get('steps')} / {r.get('foreign_cpu_pct', '?')}")
        print(f"| {n} | " + " | ".join(out) + " |")
    print()
    fails = [r for r in runs if not r.get("ok")]
    for r in fails:
        tails = r.get("stderr_tails", {})
        first = next((v.strip().splitlines()[0] for k, v in tails.items() if k.startswith("coord")), "")
        print(f"- FAIL {r['core']} N={r['n']}: {r.get('error')} {first}")


if __name__ == "__main__":
    main()
