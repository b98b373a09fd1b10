#!/usr/bin/env bash
# Runs the trio (plant emulator, 1 kHz controller, monitor) over iceoryx2 and leaves the
# summary (JSON), histograms (.hgrm), recordings (trace.csv, run.mcap) and the processes' logs in an
# output folder.
#
#   ./run.sh [OPTIONS]          ./run.sh --help lists them (the launcher's own help; the
#                               README's table of options is kept equal to it by a test)
#
# This script builds the launcher and hands over to it (target/release/puma-launch, crate
# launcher/), which builds the trio, starts it and supervises it; `puma-launch --help` is
# the same as `./run.sh --help`.
set -uo pipefail
cd "$(dirname "$0")"

build=1
for arg in "$@"; do
    [ "$arg" = --no-build ] && build=0
done
if [ "$build" = 1 ]; then
    command -v cargo >/dev/null 2>&1 || { echo "run.sh: cargo not found on PATH; install the Rust toolchain (rustup) first" >&2; exit 1; }
    cargo build --release -q -p launcher || { echo "run.sh: building the launcher failed" >&2; exit 1; }
fi
launcher=target/release/puma-launch
[ -x "$launcher" ] || { echo "run.sh: missing binary $launcher (run without --no-build)" >&2; exit 1; }
exec "$launcher" --as run.sh "$@"
