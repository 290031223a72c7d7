#!/usr/bin/env bash
# Install the HELICS Python package (PyPI "helics", which bundles the native
# library and helics_broker) for bench/helics/lockstep.py.
#
# Idempotent: exits 0 at once if `import helics` already works.
# Exits non-zero with a message if it cannot be installed.
#
#   PYTHON=python3            interpreter to install into (default: python3)
#   HELICS_PIP_SPEC=helics==3.6.1   what to pip-install (default: the version
#                                   the README numbers were measured with)
set -u

PY="${PYTHON:-python3}"
SPEC="${HELICS_PIP_SPEC:-helics==3.6.1}"

log() { echo "[helics-install] $*" >&2; }
fail() { log "ERROR: $*"; exit 1; }

command -v "$PY" >/dev/null 2>&1 || fail "no '$PY' interpreter on PATH (set PYTHON=...)"

have_helics() {
    "$PY" -c 'import helics, sys; sys.stdout.write(helics.helicsGetVersion())' 2>/dev/null
}

if v="$(have_helics)"; then
    log "helics already importable with $PY: $v"
    exit 0
fi

# 1. make sure pip exists: pip -> ensurepip -> apt python3-pip
if ! "$PY" -m pip --version >/dev/null 2>&1; then
    log "pip missing; trying '$PY -m ensurepip --upgrade'"
    "$PY" -m ensurepip --upgrade >/dev/null 2>&1 || true
fi
if ! "$PY" -m pip --version >/dev/null 2>&1; then
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
        log "ensurepip failed; trying 'apt-get install -y python3-pip'"
        apt-get update >/dev/null 2>&1 || true
        DEBIAN_FRONTEND=noninteractive apt-get install -y python3-pip >/dev/null 2>&1 || true
    fi
fi
"$PY" -m pip --version >/dev/null 2>&1 || fail "pip is not available for $PY (tried ensurepip and apt-get python3-pip)"

# 2. install helics from PyPI
log "running: $PY -m pip install --disable-pip-version-check $SPEC"
out="$("$PY" -m pip install --disable-pip-version-check "$SPEC" 2>&1)"
rc=$?
if [ $rc -ne 0 ]; then
    echo "$out" | tail -20 >&2
    if echo "$out" | grep -qi "externally-managed"; then
        fail "this Python is 'externally managed' (PEP 668). Use a venv: python3 -m venv .venv && PYTHON=.venv/bin/python bash $0"
    fi
    fail "pip install $SPEC failed (rc=$rc); is PyPI reachable?"
fi

# 3. verify
if v="$(have_helics)"; then
    log "installed; helics $v importable with $PY"
    exit 0
fi
"$PY" -c 'import helics' 2>&1 | tail -5 >&2
fail "pip reported success but 'import helics' still fails with $PY"
