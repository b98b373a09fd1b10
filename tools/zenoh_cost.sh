#!/usr/bin/env bash
# What the Zenoh telemetry costs, like with like: interleaved pairs of real-time runs of
# scenario D with the same binaries (the monitor built with the feature in both), the monitor
# publishing to a connected viewer in one run of each pair and not in the other.
#
#   tools/zenoh_cost.sh [PAIRS=3] [SECONDS=20] [-- extra run.sh options, e.g. --no-rt]
#
# Prints, per run: the controller's wake-up p99 and deadline misses (the loop), the monitor's
# CPU time and resident memory at the end; then the median and range over the pairs.
set -euo pipefail
cd "$(dirname "$0")/.."
pairs=${1:-3} seconds=${2:-20}
shift $(( $# > 2 ? 2 : $# ))
[ "${1:-}" = "--" ] && shift
cargo build --release -q -p emulator -p controller -p monitor --features monitor/zenoh
out=target/zenoh-cost
rm -rf "$out" && mkdir -p "$out"
port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
for k in $(seq "$pairs"); do
    echo "zenoh_cost: pair $k of $pairs" >&2
    ./run.sh --no-build --duration "$seconds" --out "$out/plain-$k" --ns "zc-plain-$k" "$@" >/dev/null 2>&1
    ./run.sh --no-build --duration "$seconds" --out "$out/zenoh-$k" --ns "zc-zenoh-$k" \
        --zenoh-listen "tcp/127.0.0.1:$port" "$@" >/dev/null 2>&1 &
    trio=$!
    sleep 1
    timeout $((seconds + 30)) target/release/puma-monitor --ns "zc-zenoh-$k" --zenoh-connect "tcp/127.0.0.1:$port" \
        --quiet >"$out/viewer-$k.jsonl" 2>&1 || true
    wait "$trio"
done
python3 - "$out" "$pairs" <<'PY'
import json, statistics, sys
out, pairs = sys.argv[1], int(sys.argv[2])
rows = {"plain": [], "zenoh": []}
for kind in rows:
    for k in range(1, pairs + 1):
        s = json.load(open(f"{out}/{kind}-{k}/summary.json"))
        m = s["monitor"]
        received = 0
        if kind == "zenoh":
            received = sum(1 for l in open(f"{out}/viewer-{k}.jsonl") if '"key":"telemetry"' in l)
        rows[kind].append({
            "wake_p99_us": s["controller"]["wake_latency_us"]["p99"],
            "misses": s["controller"]["deadline_misses"],
            "monitor_cpu_s": m["cpu_s"],
            "monitor_rss_mb": m["resident_kb"]["end"] / 1024,
            "points": m["telemetry_points"],
            "viewer_received": received,
        })
print(f"{'pair':>4} {'run':>6} {'wake p99 us':>12} {'misses':>7} {'monitor CPU s':>14} {'monitor MB':>11} {'viewer got':>11}")
for k in range(pairs):
    for kind in rows:
        r = rows[kind][k]
        got = f"{r['viewer_received']}/{r['points']}" if kind == "zenoh" else "-"
        print(f"{k + 1:>4} {kind:>6} {r['wake_p99_us']:>12.0f} {r['misses']:>7} {r['monitor_cpu_s']:>14.2f} {r['monitor_rss_mb']:>11.1f} {got:>11}")
for key in ["wake_p99_us", "misses", "monitor_cpu_s", "monitor_rss_mb"]:
    ratios = [rows["zenoh"][k][key] / rows["plain"][k][key] if rows["plain"][k][key] else float("nan") for k in range(pairs)]
    print(f"{key}: zenoh/plain per pair " + ", ".join(f"{r:.2f}" for r in ratios)
          + f"; median {statistics.median(ratios):.2f}")
PY
