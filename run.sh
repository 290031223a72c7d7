#!/usr/bin/env bash
# The co-simulation's front door.
#
#   ./run.sh [SCENARIO.toml] [--episodes N] [--seed S] [--transport iceoryx2|inproc] [--out DIR]
#       builds (release) if needed, then runs the scenario (default: configs/default.toml)
#   ./run.sh bench [--episodes N] [--wait block,hybrid]   measures, see BENCHMARKS.md
#   ./run.sh check SCENARIO.toml                          validates a scenario
#   ./run.sh experiment (CONFIG | all) [--runs N] [--seed S] [--transport T] [--out DIR] [--shard I/N] [--resume]
#   ./run.sh merge SHARD_DIR... --out DIR                 merges experiment shards
#   ./run.sh slurm submit CONFIG --shards N --out DIR [--wait] | status DIR [--wait] | resubmit DIR [--wait]
#                                                         an experiment as a Slurm job array (docs/DISTRIBUTED.md)
#   ./run.sh recover RUN_DIR                              rebuilds the results of a run whose launcher was killed
#   ./run.sh watch RUN_DIR [--json] [--for S]             prints a running co-sim's events live
#   ./run.sh show RUN_DIR --episode N                     draws the mission map of a traced episode
#   ./run.sh explore [SCENARIO.toml] [--schedules N] [--wall-s S] [--seed S] [--out DIR]   searches fault schedules (docs/FAULTS.md)
#   ./run.sh test                                          the test suite (same as the README)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"

# The Python SDK's venv (.venv), for federates written in Python
# (docs/PROTOCOL.md); the Rust co-sim runs without it.
python_venv() {
    [[ -n "${AUVSIM_NO_PYTHON:-}" ]] && return 0
    "$here/python/setup-venv.sh" --quiet ||
        echo "warning: could not set up the Python venv (.venv); Python federates and their tests are unavailable" >&2
}

if [[ "${1:-}" == "test" ]]; then
    shift
    cd "$here"
    python_venv
    exec cargo test --workspace --release "$@"
fi

python_venv

(cd "$here" && cargo build --release --workspace --bins --quiet)
bin="$here/target/release/auvsim"
case "${1:-}" in
    bench) shift; exec "$here/target/release/auvsim-bench" "$@" ;;
    run | check | experiment | merge | slurm | recover | watch | show | explore | help | --help | -h | --version | -V) exec "$bin" "$@" ;;
    *) exec "$bin" run "$@" ;;
esac
