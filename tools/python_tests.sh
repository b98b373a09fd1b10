#!/usr/bin/env bash
# The Python package's tests: installs ./python (pip builds it with maturin, as a user's
# `pip install ./python` does) with its test extras into a virtual environment under target/,
# then runs pytest on python/tests. No test collected is a failure (pytest's exit code 5).
set -euo pipefail
cd "$(dirname "$0")/.."
. tools/packages.sh
venv=target/python-venv
if [ ! -x "$venv/bin/python" ]; then
    if ! python3 -m venv "$venv" 2>/dev/null; then
        # Debian's python3 without its venv module.
        rm -rf "$venv"
        ensure_packages "the Python tests" python3-venv
        python3 -m venv "$venv"
    fi
fi
"$venv/bin/python" -m pip install -q --upgrade pip
"$venv/bin/python" -m pip install -q "./python[test]"
set +e
# From the root: the installed package is imported, not the source folder python/puma_afc.
"$venv/bin/python" -m pytest -q python/tests "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    echo "python_tests.sh: pytest collected no tests" >&2
fi
exit "$rc"
