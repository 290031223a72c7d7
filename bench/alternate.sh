#!/usr/bin/env bash
# Alternates `auvsim experiment all --transport inproc` between two builds,
# for a same-session speed ratio (this machine's speed drifts; see
# BENCHMARKS.md §9). Every run's summary.csv files are checked against
# docs/reproduction/.
#
#   bench/alternate.sh BASE_CHECKOUT NEW_CHECKOUT [PAIRS]
#
# Each checkout must hold a release build (`cargo build --release --workspace`).
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: bench/alternate.sh BASE_CHECKOUT NEW_CHECKOUT [PAIRS]" >&2
    exit 2
fi
base="$1" new="$2" pairs="${3:-5}"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
for dir in "$base" "$new"; do
    [[ -x "$dir/target/release/auvsim" ]] || { echo "error: no release build in $dir (target/release/auvsim)" >&2; exit 2; }
done
[[ "$pairs" =~ ^[1-9][0-9]*$ ]] || { echo "error: PAIRS must be a positive integer, got $pairs" >&2; exit 2; }
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
echo "| time | build | wall (s) | user (s) | sys (s) | load | summaries |"
echo "|---|---|---|---|---|---|---|"
for i in $(seq 1 "$pairs"); do
    for which in base new; do
        dir="$base"; [[ $which == new ]] && dir="$new"
        out="$scratch/$which-$i"
        start=$(date +%s.%N)
        /usr/bin/time -f "%U %S" -o "$scratch/time" "$dir/target/release/auvsim" experiment all --transport inproc --quiet --out "$out" >/dev/null
        end=$(date +%s.%N)
        read -r user sys <"$scratch/time"
        same=matched
        for f in "$here"/docs/reproduction/*.summary.csv; do
            name="$(basename "$f" .summary.csv)"
            cmp -s "$f" "$out/$name/summary.csv" || same="DIFFERENT ($name)"
        done
        printf '| %s | %s | %.2f | %s | %s | %s | %s |\n' "$(date -u +%H:%M:%S)" "$which" "$(echo "$end - $start" | bc)" \
            "$user" "$sys" "$(cut -d' ' -f1 /proc/loadavg)" "$same"
        rm -rf "$out"
    done
done
