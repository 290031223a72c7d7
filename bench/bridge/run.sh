#!/usr/bin/env bash
# The bridge's cost (BENCHMARKS.md §13): the default scenario at one
# episode in flight (every round one instant: the round cost shows) and at
# the scenario's own in-flight, on one host and with auv:2 across
# auvsim-bridge between two network namespaces on this machine (a veth
# pair; each side with its own /dev/shm), alternating; then HELICS's
# ZeroMQ core on the lock step of bench/helics (N = 2), in the same session.
# Needs root, iproute2, a release build and (for HELICS) its venv.
#
#   bench/bridge/run.sh [EPISODES] [REPEATS]      -> JSON lines on stdout
set -euo pipefail
cd "$(dirname "$0")/../.."
episodes="${1:-200}"
repeats="${2:-3}"
bin="$PWD/target/release"
tag="auvsim-zbb-$$"
work="$(mktemp -d)"
near="$tag-near" far="$tag-far"
cleanup() {
    ip netns del "$near" 2>/dev/null || true
    ip netns del "$far" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT
ip netns add "$near"
ip netns add "$far"
ip link add "zbb$$a" netns "$near" type veth peer name "zbb$$b" netns "$far"
ip -n "$near" addr add 10.211.250.1/24 dev "zbb$$a"
ip -n "$far" addr add 10.211.250.2/24 dev "zbb$$b"
for ns in "$near" "$far"; do ip -n "$ns" link set lo up; done
ip -n "$near" link set "zbb$$a" up
ip -n "$far" link set "zbb$$b" up
private='mount -t tmpfs tmpfs /dev/shm; r=/tmp/iceoryx2-$(id -u); mkdir -p $r; mount -t tmpfs -o mode=0700 tmpfs $r; exec "$@"'
in_ns() { local ns="$1"; shift; ip netns exec "$ns" unshare -m --propagation private sh -c "$private" sh "$@"; }
row() { # label, out folder
    python3 -c 'import json,sys; s=json.load(open(sys.argv[2]+"/summary.json")); t=s["timing"]
print(json.dumps({"run": sys.argv[1], "in_flight": s["in_flight"], "episodes": s["episodes"], "wall_s": round(s["wall_time_s"],3),
 "episodes_per_s": round(s["episodes"]/s["wall_time_s"],1), "clock_rounds": s["clock_rounds"],
 "round_p50_us": round(t["round_p50_us"],1), "round_p99_us": round(t["round_p99_us"],1), "trace_hash": s["trace_hash"][:8]}))' "$1" "$2"
}
for k in 1 default; do
    flight=(); [[ "$k" == 1 ]] && flight=(--in-flight 1)
    for i in $(seq "$repeats"); do
        in_ns "$near" "$bin/auvsim" run configs/default.toml --episodes "$episodes" "${flight[@]}" --out "$work/one-$k-$i" --quiet
        row "one host" "$work/one-$k-$i"
        in_ns "$far" "$bin/auvsim-bridge" serve --listen tcp/10.211.250.2:7447 --once --work "$work/far" 2>/dev/null &
        serve=$!
        in_ns "$near" "$bin/auvsim" run configs/default.toml --episodes "$episodes" "${flight[@]}" --out "$work/br-$k-$i" --quiet \
            --federate "auv:2=$bin/auvsim-bridge connect tcp/10.211.250.2:7447"
        wait "$serve"
        row "auv:2 across the bridge" "$work/br-$k-$i"
    done
done
py="${HELICS_PYTHON:-.venv/bin/python}"
if "$py" -c 'import helics' 2>/dev/null; then
    for i in $(seq "$repeats"); do
        "$py" bench/helics/lockstep.py --n 2 --steps 2000 --core zmq --json
    done
else
    echo '{"helics": "not installed: PYTHON=.venv/bin/python bash bench/helics/install.sh"}'
fi
