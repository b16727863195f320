#!/usr/bin/env bash
# The one command that passes the tests on a fresh machine (README "Test").
# Sets up what the tests need beyond cargo (a Python venv with pymavlink and
# eclipse-zenoh for the interop checks), then runs the whole workspace's tests.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

venv="${CINEDOME_VENV:-$root/target/py-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c 'import pymavlink' 2>/dev/null; then
    "$venv/bin/pip" install --quiet --disable-pip-version-check pymavlink==2.4.50
fi
export CINEDOME_PYTHON="$venv/bin/python"

cargo test --workspace --locked "$@"
