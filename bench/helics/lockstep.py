#!/usr/bin/env python3
"""HELICS lock-step peer benchmark: ONE coordinator granting time to N workers.

Pattern (strict lock step, one time grant per federate per step, one
message each way per worker per step):

  worker i, step t = 1..K   (worker times are integers: 1, 2, ..., K)
      at granted time t-1 : send one 32-byte message "step t from i" to the
                            coordinator's endpoint "coord"
      request time t       -> must be granted exactly t
      at granted time t    : receive exactly one 32-byte reply "step t to i"
                            from "coord" (asserted)
  coordinator, step t       (coordinator times are half-integers: 0.5, 1.5, ...)
      request time t-0.5   -> must be granted exactly t-0.5
      at granted time t-0.5: receive exactly N messages for step t, one from
                            each worker (asserted), send one 32-byte reply to
                            each worker
  after step K the coordinator requests K+0.5 once more: that grant is only
  possible after every worker was granted K and finalized, so it marks the
  end of the timed window ("last grant").

Why the half-step offset: in HELICS a message sent by a federate granted time
T carries timestamp T and is visible to the receiver only at a *later* grant
of the receiver.  If coordinator and workers used the same times, a worker
could be granted t in parallel with the coordinator and would only see the
reply at t+1.  With the coordinator on t-0.5, a worker requesting t cannot be
granted until the coordinator has requested t+0.5, i.e. after it has sent the
replies.  All federates are UNINTERRUPTIBLE so that incoming messages never
produce extra (intermediate) grants: every grant equals the requested time,
which is asserted.

Each federate is its own OS process (plus one broker process), except for the
"inproc" core which only works inside one process; there everything runs as
threads of a single process (reported as process_model).

Usage:  python3 lockstep.py --n 4 --steps 1000 --core zmq --json
"""

import argparse
import json
import os
import random
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import traceback

HERE = os.path.abspath(__file__)
MSG_LEN = 32
COORD_EP = "coord"

PER_STEP = (
    "per step t (1..K): each of N workers, at its granted time t-1, sends one "
    "32-byte message to endpoint 'coord' and requests time t; the coordinator "
    "requests time t-0.5, is granted t-0.5, receives exactly N 32-byte messages "
    "(one per worker, all tagged step t), sends one 32-byte reply to each "
    "worker's endpoint and requests t+0.5; each worker is granted t, receives "
    "exactly its one reply for step t, then starts step t+1. => per step: N+1 "
    "time grants (one per federate), N messages worker->coordinator, N "
    "messages coordinator->worker. All federates are uninterruptible message "
    "federates with one global endpoint each."
)

# user spelling -> helics core-type string
CORE_ALIASES = {
    "zmq": "zmq",
    "zmq_ss": "zmq_ss",
    "zmqss": "zmq_ss",
    "tcp": "tcp",
    "tcp_ss": "tcp_ss",
    "tcpss": "tcp_ss",
    "udp": "udp",
    "ipc": "ipc",
    "interprocess": "interprocess",
    "inproc": "inproc",
}
NETWORK_CORES = {"zmq", "zmq_ss", "tcp", "tcp_ss", "udp"}


def emit(obj, as_json):
    if as_json:
        print(json.dumps(obj), flush=True)
    else:
        for k, v in obj.items():
            print(f"{k}: {v}")
        sys.stdout.flush()


def pack(kind, idx, step):
    # kind: 1 = worker->coord, 2 = coord->worker; padded to 32 bytes
    return struct.pack("<IIQ", kind, idx, step).ljust(MSG_LEN, b"\0")


def unpack(b):
    if len(b) != MSG_LEN:
        raise AssertionError(f"message length {len(b)} != {MSG_LEN}")
    return struct.unpack_from("<IIQ", b)


# --------------------------------------------------------------------------
# helics helpers


def free_obj(h, obj, explicit):
    """Free a pyhelics handle exactly once (pyhelics also frees on GC)."""
    fin = getattr(obj, "_finalizer", None)
    if fin is not None and getattr(h.capi, "PYHELICS_FREE_ON_DESTRUCTION", True):
        if fin.alive:
            fin()
    else:
        explicit(obj)


def core_init_string(cfg):
    parts = ["--federates=1", "--loglevel=error"]
    core = cfg["core"]
    if core in NETWORK_CORES:
        parts += [f"--brokerport={cfg['port']}", "--broker_address=127.0.0.1"]
        if core in ("zmq", "tcp", "udp"):
            # local receive port of each core picked by the OS -> no clashes
            parts += ["--localport=os"]
    elif core in ("ipc", "interprocess"):
        # ipc: the broker's queue name is its --local_interface (default
        # "_ipc_broker"); use a unique one so runs never collide
        parts += [f"--broker_address={cfg['broker_name']}"]
    else:  # inproc: find the broker object by name
        parts += [f"--broker={cfg['broker_name']}"]
    return " ".join(parts)


def broker_init_string(cfg):
    parts = [f"--federates={cfg['n'] + 1}", f"--name={cfg['broker_name']}",
             "--loglevel=error"]
    if cfg["core"] in NETWORK_CORES:
        parts += [f"--port={cfg['port']}", "--local_interface=127.0.0.1"]
    elif cfg["core"] in ("ipc", "interprocess"):
        parts += [f"--local_interface={cfg['broker_name']}"]
    return " ".join(parts)


def make_fed(h, cfg, name, half_step):
    fi = h.helicsCreateFederateInfo()
    h.helicsFederateInfoSetCoreTypeFromString(fi, cfg["core"])
    h.helicsFederateInfoSetCoreInitString(fi, core_init_string(cfg))
    # core name prefixed with the (unique) broker name: for ipc this is also
    # the name of the shared-memory queue, so leftovers can be removed by prefix
    h.helicsFederateInfoSetCoreName(fi, f"{cfg['broker_name']}_{name}")
    h.helicsFederateInfoSetFlagOption(fi, h.HELICS_FLAG_UNINTERRUPTIBLE, True)
    h.helicsFederateInfoSetIntegerProperty(fi, h.HELICS_PROPERTY_INT_LOG_LEVEL,
                                          h.HELICS_LOG_LEVEL_ERROR)
    # period 1 (offset 0.5 for the coordinator): grants can only land on the
    # step grid; together with UNINTERRUPTIBLE no intermediate grants exist.
    h.helicsFederateInfoSetTimeProperty(fi, h.HELICS_PROPERTY_TIME_PERIOD, 1.0)
    if half_step:
        h.helicsFederateInfoSetTimeProperty(fi, h.HELICS_PROPERTY_TIME_OFFSET, 0.5)
    fed = h.helicsCreateMessageFederate(name, fi)
    free_obj(h, fi, h.helicsFederateInfoFree)
    return fed


def close_fed(h, fed):
    try:
        h.helicsFederateDisconnect(fed)  # (helicsFederateFinalize is deprecated)
    finally:
        free_obj(h, fed, h.helicsFederateFree)


# --------------------------------------------------------------------------
# roles


def run_coordinator(h, cfg):
    n, k = cfg["n"], cfg["steps"]
    fed = make_fed(h, cfg, "coordinator", half_step=True)
    ep = h.helicsFederateRegisterGlobalEndpoint(fed, COORD_EP, "")
    worker_names = [f"w{i}" for i in range(n)]
    h.helicsFederateEnterExecutingMode(fed)
    pc = time.perf_counter
    t_start = pc()  # all federates have entered executing mode (barrier)
    grant_ts = []
    received = 0
    grants = 0
    for t in range(1, k + 1):
        want = t - 0.5
        g = h.helicsFederateRequestTime(fed, want)
        grant_ts.append(pc())
        grants += 1
        if abs(g - want) > 1e-9:
            raise AssertionError(f"coordinator: requested {want}, granted {g}")
        seen = [False] * n
        cnt = h.helicsEndpointPendingMessageCount(ep)
        if cnt != n:
            raise AssertionError(f"coordinator step {t}: {cnt} pending messages, expected {n}")
        for _ in range(cnt):
            m = h.helicsEndpointGetMessage(ep)
            kind, idx, step = unpack(h.helicsMessageGetBytes(m))
            del m
            if kind != 1 or step != t or not (0 <= idx < n) or seen[idx]:
                raise AssertionError(f"coordinator step {t}: bad msg kind={kind} idx={idx} step={step}")
            seen[idx] = True
        received += cnt
        for i in range(n):
            h.helicsEndpointSendBytesTo(ep, pack(2, i, t), worker_names[i])
    # end barrier: granted only after every worker got grant K and left
    g = h.helicsFederateRequestTime(fed, k + 0.5)
    t_end = pc()
    leftover = h.helicsEndpointPendingMessageCount(ep)
    close_fed(h, fed)
    if leftover:
        raise AssertionError(f"coordinator: {leftover} unexpected messages after step {k}")
    lat = [b - a for a, b in zip(grant_ts, grant_ts[1:] + [t_end])]
    lat_sorted = sorted(lat)

    def pct(p):
        return lat_sorted[min(len(lat_sorted) - 1, int(p * len(lat_sorted)))]

    return {
        "role": "coordinator",
        "t_start": t_start,
        "t_end": t_end,
        "final_grant": g,
        "grants": grants,
        "received": received,
        "lat_p50_us": pct(0.50) * 1e6,
        "lat_p99_us": pct(0.99) * 1e6,
        "lat_max_us": lat_sorted[-1] * 1e6,
    }


def run_worker(h, cfg, idx):
    k = cfg["steps"]
    fed = make_fed(h, cfg, f"worker{idx}", half_step=False)
    ep = h.helicsFederateRegisterGlobalEndpoint(fed, f"w{idx}", "")
    h.helicsFederateEnterExecutingMode(fed)
    replies = 0
    grants = 0
    t_last = None
    for t in range(1, k + 1):
        h.helicsEndpointSendBytesTo(ep, pack(1, idx, t), COORD_EP)
        g = h.helicsFederateRequestTime(fed, float(t))
        t_last = time.perf_counter()
        grants += 1
        if abs(g - t) > 1e-9:
            raise AssertionError(f"worker {idx}: requested {t}, granted {g}")
        cnt = h.helicsEndpointPendingMessageCount(ep)
        if cnt != 1:
            raise AssertionError(f"worker {idx} step {t}: {cnt} pending replies, expected 1")
        m = h.helicsEndpointGetMessage(ep)
        kind, ridx, step = unpack(h.helicsMessageGetBytes(m))
        del m
        if kind != 2 or ridx != idx or step != t:
            raise AssertionError(f"worker {idx} step {t}: bad reply kind={kind} idx={ridx} step={step}")
        replies += 1
    close_fed(h, fed)
    return {"role": "worker", "idx": idx, "grants": grants, "replies": replies,
            "t_last_grant": t_last}


def run_broker(h, cfg, ready_cb=None):
    b = h.helicsCreateBroker(cfg["core"], cfg["broker_name"], broker_init_string(cfg))
    if not h.helicsBrokerIsConnected(b):
        raise RuntimeError("broker did not connect")
    if ready_cb:
        ready_cb()
    return b


def broker_wait_and_free(h, b):
    h.helicsBrokerWaitForDisconnect(b, -1)
    free_obj(h, b, h.helicsBrokerFree)


# --------------------------------------------------------------------------
# child-process entry (--role)


def child_main(args):
    import helics as h
    cfg = json.loads(args.cfg)
    try:
        if args.role == "broker":
            b = run_broker(h, cfg, ready_cb=lambda: print("READY", flush=True))
            broker_wait_and_free(h, b)
            res = {"role": "broker"}
        elif args.role == "coordinator":
            res = run_coordinator(h, cfg)
        else:
            res = run_worker(h, cfg, args.index)
        h.helicsCloseLibrary()
        print("RESULT " + json.dumps(res), flush=True)
        return 0
    except BaseException as e:  # noqa
        sys.stderr.write(f"{args.role}[{args.index}] failed: {e!r}\n{traceback.format_exc()}")
        sys.stderr.flush()
        try:
            h.helicsAbort(-1, f"{args.role} failed: {e}")
        except Exception:
            pass
        os._exit(1)


# --------------------------------------------------------------------------
# supervisor (parent)


def _pdeathsig():
    # child: die with SIGKILL if the supervising parent dies (Linux only)
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:
        pass


def pick_port():
    # a free TCP/UDP port pair with some head room (zmq brokers use port and port+1)
    for _ in range(200):
        p = random.randrange(20000, 60000, 10)
        ok = True
        for q in (p, p + 1):
            for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
                s = socket.socket(socket.AF_INET, kind)
                try:
                    s.bind(("127.0.0.1", q))
                except OSError:
                    ok = False
                finally:
                    s.close()
        if ok:
            return p
    raise RuntimeError("no free port found")


def tail(path, n=1500):
    try:
        with open(path, "rb") as f:
            f.seek(0, 2)
            size = f.tell()
            f.seek(max(0, size - n))
            return f.read().decode(errors="replace")
    except OSError:
        return ""


def result_of(path):
    try:
        with open(path) as f:
            for line in f:
                if line.startswith("RESULT "):
                    return json.loads(line[7:])
    except OSError:
        pass
    return None


def summarize(cfg, coord, workers, process_model):
    n, k = cfg["n"], cfg["steps"]
    errors = []
    if coord is None:
        errors.append("no coordinator result")
    if len(workers) != n:
        errors.append(f"{len(workers)} worker results, expected {n}")
    if coord is not None and coord["received"] != n * k:
        errors.append(f"coordinator received {coord['received']} != N*K={n * k}")
    for w in workers:
        if w["replies"] != k or w["grants"] != k:
            errors.append(f"worker {w['idx']}: replies={w['replies']} grants={w['grants']} != K={k}")
    if errors:
        return {"ok": False, "n": n, "steps": k, "core": cfg["core_arg"], "error": "; ".join(errors)}
    wall = coord["t_end"] - coord["t_start"]
    last_worker = max(w["t_last_grant"] for w in workers) - coord["t_start"]
    return {
        "ok": True,
        "n": n,
        "steps": k,
        "core": cfg["core_arg"],
        "helics_core_type": cfg["core"],
        "process_model": process_model,
        "wall_s": round(wall, 6),
        "time_grants_per_s": round((n + 1) * k / wall, 1),
        "steps_per_s": round(k / wall, 1),
        "mean_step_latency_us": round(wall / k * 1e6, 1),
        "p50_step_latency_us": round(coord["lat_p50_us"], 1),
        "p99_step_latency_us": round(coord["lat_p99_us"], 1),
        "max_step_latency_us": round(coord["lat_max_us"], 1),
        "wall_to_last_worker_grant_s": round(last_worker, 6),
        "messages_to_coordinator": coord["received"],
        "replies_per_worker": k,
        "grants_per_federate": k,
        "message_bytes": MSG_LEN,
        "timed_window": "coordinator perf_counter from return of enterExecutingMode "
                        "(all N+1 federates executing) to its grant of K+0.5 (only "
                        "possible after all workers were granted K and finalized)",
        "per_step": PER_STEP,
    }


def remove_ipc_queues(prefix):
    """After a killed ipc run: remove the boost.interprocess queues this run
    created (/dev/shm/<unique broker name>*); a clean run leaves none."""
    shm = "/dev/shm"
    try:
        names = os.listdir(shm)
    except OSError:
        return
    for nm in names:
        if nm.startswith(prefix):
            try:
                os.unlink(os.path.join(shm, nm))
            except OSError:
                pass


def run_processes(cfg, timeout_s):
    n = cfg["n"]
    tmp = tempfile.mkdtemp(prefix="helics_lockstep_")
    procs = []  # (name, Popen, out_path, err_path)

    def spawn(role, index=0):
        out = os.path.join(tmp, f"{role}{index}.out")
        err = os.path.join(tmp, f"{role}{index}.err")
        cmd = [sys.executable, HERE, "--role", role, "--index", str(index),
               "--cfg", json.dumps(cfg)]
        p = subprocess.Popen(cmd, stdout=open(out, "wb"), stderr=open(err, "wb"),
                             stdin=subprocess.DEVNULL, start_new_session=True,
                             preexec_fn=_pdeathsig, close_fds=True)
        procs.append((f"{role}{index}", p, out, err))
        return p, out

    def kill_all():
        for _, p, _, _ in procs:
            if p.poll() is None:
                try:
                    p.send_signal(signal.SIGTERM)
                except ProcessLookupError:
                    pass
        t_end = time.monotonic() + 2.0
        for _, p, _, _ in procs:
            try:
                p.wait(timeout=max(0.05, t_end - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        for _, p, _, _ in procs:
            if p.poll() is None:
                try:
                    p.kill()
                except ProcessLookupError:
                    pass
                p.wait()

    def failure(msg, kind=None):
        details = {}
        for name, p, out, err in procs:
            t = tail(err, 600)
            if t.strip():
                details[name] = t
        return {"ok": False, "n": cfg["n"], "steps": cfg["steps"], "core": cfg["core_arg"],
                "error": msg, "stderr_tails": details, **({kind: True} if kind else {})}

    deadline = time.monotonic() + timeout_s
    interrupted = {"sig": None}

    def on_signal(signum, _frame):
        interrupted["sig"] = signum

    old_int = signal.signal(signal.SIGINT, on_signal)
    old_term = signal.signal(signal.SIGTERM, on_signal)
    try:
        bp, bout = spawn("broker")
        while True:  # wait until the broker listens
            if interrupted["sig"]:
                kill_all()
                return failure(f"interrupted by signal {interrupted['sig']}", "interrupted")
            if bp.poll() is not None:
                kill_all()
                return failure(f"broker exited early with code {bp.returncode}")
            try:
                with open(bout) as f:
                    if "READY" in f.read():
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                kill_all()
                return failure(f"timeout ({timeout_s}s) waiting for broker", "timeout")
            time.sleep(0.02)
        spawn("coordinator")
        for i in range(n):
            spawn("worker", i)
        while True:
            if interrupted["sig"]:
                kill_all()
                return failure(f"interrupted by signal {interrupted['sig']}", "interrupted")
            states = [(name, p.poll()) for name, p, _, _ in procs]
            bad = [(nm, rc) for nm, rc in states if rc not in (None, 0)]
            if bad:
                kill_all()
                return failure(f"process(es) failed: {bad}")
            if all(rc == 0 for _, rc in states):
                break
            if time.monotonic() > deadline:
                kill_all()
                return failure(f"timeout after {timeout_s}s; killed all processes", "timeout")
            time.sleep(0.02)
        coord = result_of(procs[1][2])
        workers = [r for r in (result_of(o) for _, _, o, _ in procs[2:]) if r]
        return summarize(cfg, coord, workers, "processes: 1 broker + 1 coordinator + N workers, one OS process each")
    finally:
        kill_all()
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        for name, p, out, err in procs:
            for path in (out, err):
                try:
                    os.unlink(path)
                except OSError:
                    pass
        try:
            os.rmdir(tmp)
        except OSError:
            pass
        if cfg["core"] in ("ipc", "interprocess"):
            remove_ipc_queues(cfg["broker_name"])


def run_threads(h, cfg, timeout_s, as_json):
    """inproc core: broker + all federates as threads of this one process."""
    n = cfg["n"]
    results = {}
    errors = []

    def wrap(key, fn, *a):
        try:
            results[key] = fn(h, cfg, *a)
        except BaseException as e:  # noqa
            errors.append(f"{key}: {e!r}")
            try:
                h.helicsAbort(-1, f"{key} failed")
            except Exception:
                pass

    def die(msg, code, kind=None):
        emit({"ok": False, "n": n, "steps": cfg["steps"], "core": cfg["core_arg"], "error": msg,
              **({kind: True} if kind else {}), "helics_version": h.helicsGetVersion()}, as_json)
        os._exit(code)  # threads blocked inside helics cannot be joined

    deadline = time.monotonic() + timeout_s
    try:
        broker = run_broker(h, cfg)
        threads = [threading.Thread(target=wrap, args=("coord", run_coordinator), daemon=True)]
        threads += [threading.Thread(target=wrap, args=(f"w{i}", run_worker, i), daemon=True)
                    for i in range(n)]
        for th in threads:
            th.start()
        for th in threads:
            while th.is_alive():
                th.join(0.05)
                if errors:
                    break
                if time.monotonic() > deadline:
                    die(f"timeout after {timeout_s}s", 3, "timeout")
            if errors:
                break
        if errors:
            # give the remaining threads a moment to notice the abort
            for th in threads:
                th.join(max(0.0, min(2.0, deadline - time.monotonic())))
            if any(th.is_alive() for th in threads):
                die("; ".join(errors) + " (threads still blocked, hard exit)", 1)
            return {"ok": False, "n": n, "steps": cfg["steps"], "core": cfg["core_arg"],
                    "error": "; ".join(errors)}
        h.helicsBrokerWaitForDisconnect(broker, 5000)
        free_obj(h, broker, h.helicsBrokerFree)
        h.helicsCloseLibrary()
    except KeyboardInterrupt:
        die("interrupted (Ctrl-C)", 130, "interrupted")
    workers = [results[f"w{i}"] for i in range(n) if f"w{i}" in results]
    return summarize(cfg, results.get("coord"), workers,
                     "threads: inproc core only works inside one process, so broker, "
                     "coordinator and N workers are threads of ONE process (GIL is released "
                     "inside helics calls)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=4, help="number of worker federates (2..32)")
    ap.add_argument("--steps", type=int, default=1000, help="lock-step steps K")
    ap.add_argument("--core", default="zmq",
                    help="core type: " + ", ".join(sorted(CORE_ALIASES)))
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--timeout-s", type=float, default=120.0,
                    help="kill everything and report an error after this many seconds")
    ap.add_argument("--list-cores", action="store_true",
                    help="print the core types this helics build supports and exit")
    ap.add_argument("--role", choices=["broker", "coordinator", "worker"], help=argparse.SUPPRESS)
    ap.add_argument("--index", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--cfg", help=argparse.SUPPRESS)
    args = ap.parse_args()

    if args.role:
        return child_main(args)

    try:
        import helics as h
    except Exception as e:  # ImportError, or a broken native library
        emit({"skipped": True, "reason": f"import helics failed: {e!r}"}, args.json)
        return 0

    info = h.helicsGetSystemInfo()
    supported = list(info.get("cores", []))
    if args.list_cores:
        emit({"helics_version": h.helicsGetVersion(), "cores": supported}, args.json)
        return 0

    core = CORE_ALIASES.get(args.core.lower())
    if core is None:
        emit({"ok": False, "core": args.core, "error": f"unknown core type; known: {sorted(CORE_ALIASES)}"},
             args.json)
        return 2
    if core.replace("_", "") not in [c.replace("_", "") for c in supported] and core != "interprocess":
        emit({"ok": False, "core": args.core,
              "error": f"core type not in this helics build: {supported}"}, args.json)
        return 2
    if not 2 <= args.n <= 32:
        ap.error("--n must be in 2..32")
    if args.steps < 1:
        ap.error("--steps must be >= 1")

    cfg = {
        "n": args.n,
        "steps": args.steps,
        "core": core,
        "core_arg": args.core,
        "broker_name": f"lsbroker{os.getpid()}x{random.randrange(1 << 30)}",
        "port": pick_port() if core in NETWORK_CORES else 0,
    }
    if core == "inproc":
        res = run_threads(h, cfg, args.timeout_s, args.json)
    else:
        res = run_processes(cfg, args.timeout_s)
    res["helics_version"] = h.helicsGetVersion()
    emit(res, args.json)
    if res.get("ok"):
        return 0
    if res.get("interrupted"):
        return 130
    if res.get("timeout"):
        return 3
    return 1


if __name__ == "__main__":
    sys.exit(main())
