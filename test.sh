#!/usr/bin/env bash
# The tests, on a fresh machine: installs the tools they need (tools/packages.sh), then runs
# `cargo test --workspace --release` and the Python package's tests (tools/python_tests.sh);
# with arguments, only `cargo test --workspace --release ARGS` (e.g. ./test.sh -p afc).
# A missing tool is installed or named here, never turned into a skipped test.
set -euo pipefail
cd "$(dirname "$0")"
. tools/packages.sh
if ! command -v cargo >/dev/null 2>&1; then
    echo "test.sh: cargo not found; this project needs the Rust toolchain (rustup, stable >= 1.89)" >&2
    exit 1
fi
ensure_packages "the tests" "${TEST_PACKAGES[@]}"
if [ $# -gt 0 ]; then
    exec cargo test --workspace --release "$@"
fi
cargo test --workspace --release
# The Python package (python/): built and installed as a user's pip does, then pytest.
tools/python_tests.sh
