#!/usr/bin/env bash
# Runs the trio (plant emulator, 1 kHz controller, monitor) over iceoryx2 and leaves the
# summary (JSON), histograms (.hgrm), recordings (trace.csv, run.mcap) and the processes' logs in an
# output folder.
#
#   ./run.sh [--scenario D] [--duration 10] [--out DIR] [--no-rt] [--lockstep] [--ns NAME] [--reading sensor|model]
#            [--plant rust|c] [--respawn plant|controller|monitor|all] [--max-restarts 5] [--restart-window 60]
#            [--tui] [--zenoh-listen ENDPOINT] [--zenoh-connect ENDPOINT] [--zenoh-config FILE] [--no-build]
#            [--pm-qos global|cpu|off] [--wake timer|state]
#
# The monitor's status line is printed once a second. --tui shows the live dashboard instead
#       (q stops the trio cleanly, p freezes the view); without a terminal, the status lines.
# --zenoh-listen/--zenoh-connect ENDPOINT: the monitor also publishes read-only telemetry over
#       Zenoh (puma/<ns>/telemetry, status, summary); builds the monitor with --features zenoh. --zenoh-config FILE: Zenoh's own configuration (TLS, mTLS; docs/zenoh-tls.md).
# --no-build: run the binaries in target/release as they are (benchmark scripts).
#
# Real-time options are the default (as ros2_control_node does): SCHED_FIFO (plant 80,
#       controller 81), mlockall, plant on CPU 0 and controller on CPU 1, and a PM QoS request
#       that keeps the CPUs polling when idle instead of halting (--pm-qos global: the
#       default, /dev/cpu_dma_latency held at 0; cpu: only the loops' CPUs; off: none). What
#       the OS refuses is reported and the run goes on; summary.json says what was granted.
#       The monitor runs at nice 10: it yields to the loops. --no-rt: none of it (--rt is
#       accepted: the default). Polling costs: an idle CPU burns its core while the trio runs.
# --wake timer|state: what starts a controller cycle: the plant's state as soon as it arrives,
#       the timer being the bound (the default), or its timer at each tick plus the offset.
# --lockstep: the plant advances only when the controller has answered; deterministic, equal
#       to `puma-sim run` sample for sample; --duration is then simulated time.
# --plant c: the plant side is examples/c/plant_bridge.c (the wire contract spoken from C,
#       built here with cc) instead of puma-plant.
# --respawn NAME (repeatable; all = the three): a supervised process that dies is restarted
#       while the others go on, after 100 ms, doubling per restart up to 2 s; at most
#       --max-restarts (5) within --restart-window (60) s, then the run ends, naming it. A
#       restarted controller resumes from the monitor's theta_snapshot.json. The outages are in
#       summary.json under "supervision". Without --respawn, a dying process ends the run.
# Exit status: 0 when every process succeeded; otherwise 1, naming the process that failed;
#       2 for a bad option, 130 when interrupted.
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
