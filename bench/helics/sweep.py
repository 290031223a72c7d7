#!/usr/bin/env python3
"""Run lockstep.py for N in 2,4,8,16,32 and every supported core type.

Prints one JSON list on stdout (progress goes to stderr). Runs that fail are
kept in the list with ok=false and the error; a missing helics gives a single
{"skipped": true, ...} entry.

Steps per N (default) are chosen so that a default sweep of 7 core types x 5
N stays under ~5 minutes on a 2-vCPU machine, process start-up included
(starting the 34 Python processes of N=32 that import helics alone takes
~3-5 s there):
    N:      2     4     8    16    32
    steps: 2000  1500  1000  500   250
zmq_ss runs a quarter of these steps: on this machine it is ~5-10x slower
than the other cores for N >= 4 (and very noisy), and with full steps it alone
took ~2 of the ~4.3 minutes of the first sweep.
--steps-scale multiplies these (e.g. 0.2 for a quick smoke run).

Each entry also gets foreign_cpu_pct: CPU used by processes *outside* this
benchmark during the run (from /proc/stat minus our own children's rusage),
as a percentage of the machine's total CPU capacity, so that runs disturbed by
other load on the box can be recognized. --wait-idle-s S waits up to S seconds
before each run for foreign load to drop below --idle-pct.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
LOCKSTEP = os.path.join(HERE, "lockstep.py")
DEFAULT_NS = [2, 4, 8, 16, 32]
DEFAULT_STEPS = {2: 2000, 4: 1500, 8: 1000, 16: 500, 32: 250}
CORE_STEP_FACTOR = {"zmq_ss": 0.25, "zmqss": 0.25}
# the spellings lockstep.py accepts; "interprocess" is an alias of "ipc" and is
# not swept twice
DEFAULT_CORES = ["zmq", "zmq_ss", "tcp", "tcp_ss", "udp", "ipc", "inproc"]
CLK = os.sysconf("SC_CLK_TCK")
NCPU = os.cpu_count() or 1


def busy_jiffies():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    # user nice system idle iowait irq softirq steal ...
    return v[0] + v[1] + v[2] + v[5] + v[6] + (v[7] if len(v) > 7 else 0)


def children_cpu_s():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def foreign_pct_sample(seconds):
    b0, t0 = busy_jiffies(), time.monotonic()
    time.sleep(seconds)
    b1, t1 = busy_jiffies(), time.monotonic()
    return 100.0 * (b1 - b0) / CLK / ((t1 - t0) * NCPU)


def supported_cores():
    out = subprocess.run([sys.executable, LOCKSTEP, "--list-cores", "--json"],
                         capture_output=True, text=True, timeout=60)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ns", default=",".join(map(str, DEFAULT_NS)))
    ap.add_argument("--cores", default=None,
                    help="comma list; default: " + ",".join(DEFAULT_CORES) +
                         " (intersected with what the helics build reports)")
    ap.add_argument("--steps-scale", type=float, default=1.0)
    ap.add_argument("--timeout-s", type=float, default=90.0, help="per run")
    ap.add_argument("--wait-idle-s", type=float, default=0.0,
                    help="before each run wait up to this long for foreign CPU < --idle-pct")
    ap.add_argument("--idle-pct", type=float, default=10.0)
    ap.add_argument("--out", help="also write the JSON list to this file")
    args = ap.parse_args()

    info = supported_cores()
    if info.get("skipped"):
        print(json.dumps([info]))
        return 0
    build = [c.replace("_", "") for c in info["cores"]]
    wanted = args.cores.split(",") if args.cores else DEFAULT_CORES
    ns = [int(x) for x in args.ns.split(",")]
    results = []
    t_sweep = time.monotonic()
    for core in wanted:
        if core.replace("_", "") not in build and core != "interprocess":
            results.append({"ok": False, "core": core, "error": f"not in this helics build {info['cores']}"})
            continue
        for n in ns:
            steps = max(10, int(DEFAULT_STEPS.get(n, 250) * args.steps_scale
                                * CORE_STEP_FACTOR.get(core, 1.0)))
            waited = 0.0
            if args.wait_idle_s > 0:
                t_w = time.monotonic()
                while time.monotonic() - t_w < args.wait_idle_s:
                    if foreign_pct_sample(1.0) < args.idle_pct:
                        break
                waited = time.monotonic() - t_w
            cmd = [sys.executable, LOCKSTEP, "--n", str(n), "--steps", str(steps),
                   "--core", core, "--json", "--timeout-s", str(args.timeout_s)]
            b0, c0, t0 = busy_jiffies(), children_cpu_s(), time.monotonic()
            try:
                p = subprocess.run(cmd, capture_output=True, text=True,
                                   timeout=args.timeout_s + 30)
                lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
                res = json.loads(lines[-1]) if lines else {
                    "ok": False, "error": f"no JSON (rc={p.returncode}): {p.stderr[-800:]}"}
            except subprocess.TimeoutExpired:
                res = {"ok": False, "error": "lockstep.py did not exit after its own timeout"}
            except KeyboardInterrupt:
                print(json.dumps(results, indent=1))
                return 130
            b1, c1, t1 = busy_jiffies(), children_cpu_s(), time.monotonic()
            total_cpu = (b1 - b0) / CLK
            ours = c1 - c0
            res.setdefault("n", n)
            res.setdefault("steps", steps)
            res.setdefault("core", core)
            res["run_total_s"] = round(t1 - t0, 2)
            res["bench_cpu_s"] = round(ours, 2)
            res["foreign_cpu_pct"] = round(max(0.0, 100.0 * (total_cpu - ours) / ((t1 - t0) * NCPU)), 1)
            if waited:
                res["waited_for_idle_s"] = round(waited, 1)
            res.pop("per_step", None)  # identical for every run; kept once below
            res.pop("timed_window", None)
            results.append(res)
            print(f"[{time.monotonic() - t_sweep:6.1f}s] core={core:7s} n={n:2d} steps={steps:4d} "
                  + (f"ok  grants/s={res['time_grants_per_s']:9.1f} steps/s={res['steps_per_s']:8.1f}"
                     if res.get("ok") else f"FAIL {res.get('error')}")
                  + f"  foreign_cpu={res['foreign_cpu_pct']}%", file=sys.stderr, flush=True)
    meta = {
        "meta": True,
        "helics_version": info.get("helics_version"),
        "helics_cores": info.get("cores"),
        "nproc": NCPU,
        "sweep_total_s": round(time.monotonic() - t_sweep, 1),
        "steps_per_n": {n: max(10, int(DEFAULT_STEPS.get(n, 250) * args.steps_scale)) for n in ns},
        "core_step_factor": CORE_STEP_FACTOR,
    }
    try:
        import lockstep  # noqa: E402 (same folder) -- only for the PER_STEP text
        meta["per_step"] = lockstep.PER_STEP
    except Exception:
        pass
    out = json.dumps(results + [meta], indent=1)
    print(out)
    if args.out:
        with open(args.out, "w") as f:
            f.write(out + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
