#!/usr/bin/env bash
# Makes the project's Python environment at .venv (idempotent): a virtual
# environment with the federate SDK (python/, editable), its dependency
# PyPI's iceoryx2==0.10.0, and its extras `pandas` (auvsim_fed.results)
# and `test` (pytest). Used by ./run.sh and .ci/run.
#
#   python/setup-venv.sh [--quiet]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$here/.venv"
quiet=()
[[ "${1:-}" == "--quiet" ]] && quiet=(--quiet)
if [[ -x "$venv/bin/python" ]] && "$venv/bin/python" -c "import iceoryx2, auvsim_fed, pandas, pytest" 2>/dev/null; then
    exit 0
fi
python="${PYTHON:-python3}"
"$python" -c 'import sys; assert sys.version_info >= (3, 11), "Python 3.11 or newer is needed (tomllib)"'
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install "${quiet[@]}" --disable-pip-version-check -e "$here/python[pandas,test]"
"$venv/bin/python" -c "import iceoryx2, auvsim_fed, pandas, pytest"
