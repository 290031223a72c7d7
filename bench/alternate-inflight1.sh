#!/bin/bash
# Alternating lock-step measurement (BENCHMARKS.md §11): the default scenario at
# --in-flight 1 through the co-sim, a baseline checkout and this one in turn.
# Usage: BASE=/path/to/old/checkout EP=300 bench/alternate-inflight1.sh (both built --release).
EP=${EP:-300}
HERE="$(cd "$(dirname "$0")/.." && pwd)"
: "${BASE:?set BASE to the baseline checkout}"
for i in 1 2 3; do
  for which in base main; do
    if [ $which = base ]; then B=$BASE/target/release/auvsim; C=$BASE/configs/default.toml; else B=$HERE/target/release/auvsim; C=$HERE/configs/default.toml; fi
    rm -rf /tmp/alt-$which
    $B run $C --episodes $EP --in-flight 1 --out /tmp/alt-$which --quiet >/dev/null 2>&1 || echo "$which failed"
    python3 -c "
import json;s=json.load(open('/tmp/alt-$which/summary.json'))
print('$which', $i, 'wall', round(s['wall_time_s'],3), 'ep/s', round($EP/s['wall_time_s'],1), 'rounds', s['clock_rounds'], 'rounds/ep', round(s['clock_rounds']/$EP,1), s['trace_hash'][:12])"
  done
done
