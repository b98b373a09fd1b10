#!/usr/bin/env bash
# Runs the trio (plant emulator, 1 kHz controller, monitor) over iceoryx2 and leaves the
# summary (JSON), histograms (.hgrm), trace (CSV) and the processes' logs in an output folder.
#
#   ./run.sh [--scenario D] [--duration 10] [--out DIR] [--rt] [--lockstep] [--ns NAME] [--reading sensor|model]
#            [--plant rust|c]
#
# --rt: SCHED_FIFO (plant 80, controller 81), mlockall, plant on CPU 0 and controller on CPU 1.
#       An option the OS refuses is reported and the run goes on.
# --lockstep: the plant advances only when the controller has answered; deterministic, equal
#       to `puma-sim run` sample for sample; --duration is then simulated time.
# --plant c: the plant side is examples/c/plant_bridge.c (the wire contract spoken from C,
#       built here with cc) instead of puma-plant.
# Exit status: 0 when every process succeeded; otherwise 1, naming the process that failed.
set -uo pipefail
cd "$(dirname "$0")"

scenario=D duration=10 out="" rt=0 lockstep=0 ns="puma-$$" reading="" plant_kind=rust
usage() { sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
    case "$1" in
        --scenario) scenario=${2:?--scenario needs a value}; shift 2 ;;
        --duration) duration=${2:?--duration needs a value}; shift 2 ;;
        --out) out=${2:?--out needs a value}; shift 2 ;;
        --ns) ns=${2:?--ns needs a value}; shift 2 ;;
        --reading) reading=${2:?--reading needs a value}; shift 2 ;;
        --plant) plant_kind=${2:?--plant needs rust or c}; shift 2 ;;
        --rt) rt=1; shift ;;
        --lockstep) lockstep=1; shift ;;
        -h|--help) usage; exit 0 ;;
        *) echo "run.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    esac
done
if ! [[ "$duration" =~ ^[0-9]+([.][0-9]+)?$ ]] || [ "$(awk "BEGIN{print ($duration > 0)}")" != 1 ]; then
    echo "run.sh: --duration '$duration': expected a positive number of seconds" >&2; exit 2
fi
case "$plant_kind" in
    rust|c) ;;
    *) echo "run.sh: --plant '$plant_kind': expected rust or c" >&2; exit 2 ;;
esac
out=${out:-out/run-$(date +%Y%m%d-%H%M%S)}
mkdir -p "$out" || { echo "run.sh: cannot create $out" >&2; exit 2; }

command -v cargo >/dev/null 2>&1 || { echo "run.sh: cargo not found on PATH; install the Rust toolchain (rustup) first" >&2; exit 1; }
echo "run.sh: building (release)" >&2
if ! cargo build --release -q -p plant -p controller -p monitor; then
    echo "run.sh: the build failed" >&2; exit 1
fi
bin=target/release
for b in puma-plant puma-controller puma-monitor; do
    [ -x "$bin/$b" ] || { echo "run.sh: missing binary $bin/$b" >&2; exit 1; }
done
plant_cmd=("$bin/puma-plant" run)
if [ "$plant_kind" = c ]; then
    command -v cc >/dev/null 2>&1 || { echo "run.sh: --plant c needs a C compiler (cc)" >&2; exit 1; }
    if ! cargo build --release -q -p afc-ffi \
        || ! cc -O2 examples/c/plant_bridge.c -Iafc/ffi/include "$bin/libafc.a" -lm -lpthread -ldl -o "$bin/plant_bridge"; then
        echo "run.sh: building the C plant bridge failed" >&2; exit 1
    fi
    plant_cmd=("$bin/plant_bridge")
fi

common=(--scenario "$scenario" --ns "$ns")
extra=()
[ -n "$reading" ] && extra+=(--reading "$reading")
plant_rt=() ctrl_rt=()
if [ "$rt" = 1 ]; then
    plant_rt=(--fifo 80 --mlock --cpu 0)
    ctrl_rt=(--fifo 81 --mlock --cpu 1)
fi
mode=realtime loop_args=()
if [ "$lockstep" = 1 ]; then
    mode=lockstep loop_args=(--lockstep --duration "$duration")
fi

declare -A pid=()
stop() {  # SIGINT to the named processes, then wait; SIGKILL after 10 s.
    for name in "$@"; do
        [ -n "${pid[$name]:-}" ] && kill -INT "${pid[$name]}" 2>/dev/null
    done
    for name in "$@"; do
        local p=${pid[$name]:-}
        [ -n "$p" ] || continue
        for _ in $(seq 100); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
        if kill -0 "$p" 2>/dev/null; then
            echo "run.sh: $name did not stop within 10 s of SIGINT; killing it" >&2
            kill -KILL "$p" 2>/dev/null
        fi
    done
}
interrupted=0
on_signal() { interrupted=1; echo "run.sh: interrupted; stopping the trio" >&2; stop controller plant; stop monitor; }
trap on_signal INT TERM

# Each process says "<name>: ready" on stdout once its ports are open; wait for that instead of
# sleeping for a guessed time.
wait_ready() {  # name, log: 20 s at most
    local name=$1 log=$2
    for _ in $(seq 400); do
        grep -q ': ready$' "$log" 2>/dev/null && return 0
        if ! kill -0 "${pid[$name]}" 2>/dev/null; then
            echo "run.sh: $name exited before it was ready; its log: $log" >&2
            tail -n 20 "$log" >&2
            return 1
        fi
        [ "$interrupted" = 1 ] && return 1
        sleep 0.05
    done
    echo "run.sh: $name did not say it was ready within 20 s; its log: $log" >&2
    return 1
}
start_failed() { stop controller plant; stop monitor; exit 1; }

"$bin/puma-monitor" "${common[@]}" "${extra[@]}" --out "$out" --mode "$mode" >"$out/monitor.log" 2>&1 &
pid[monitor]=$!
wait_ready monitor "$out/monitor.log" || start_failed
"${plant_cmd[@]}" "${common[@]}" "${plant_rt[@]}" "${loop_args[@]}" --out "$out" >"$out/plant.log" 2>&1 &
pid[plant]=$!
wait_ready plant "$out/plant.log" || start_failed
"$bin/puma-controller" run "${common[@]}" "${extra[@]}" "${ctrl_rt[@]}" "${loop_args[@]}" --out "$out" >"$out/controller.log" 2>&1 &
pid[controller]=$!
wait_ready controller "$out/controller.log" || start_failed
echo "run.sh: scenario $scenario, $mode, ${duration} s, namespace $ns, plant: ${plant_cmd[0]##*/}; monitor log: $out/monitor.log" >&2

if [ "$lockstep" = 1 ]; then
    wait "${pid[plant]}" "${pid[controller]}" 2>/dev/null
else
    # Wait for the duration, or until a loop process ends early.
    end_ms=$(( $(date +%s%3N) + $(awk "BEGIN{printf \"%d\", $duration * 1000}") ))
    while [ "$interrupted" = 0 ] && [ "$(date +%s%3N)" -lt "$end_ms" ]; do
        kill -0 "${pid[plant]}" 2>/dev/null && kill -0 "${pid[controller]}" 2>/dev/null || break
        sleep 0.1
    done
fi
stop controller plant
stop monitor

status=0
for name in plant controller monitor; do
    wait "${pid[$name]}" 2>/dev/null
    rc=$?
    if [ "$rc" != 0 ] && [ "$rc" != 130 ]; then
        echo "run.sh: $name failed (exit status $rc); its log: $out/$name.log" >&2
        tail -n 5 "$out/$name.log" >&2
        status=1
    fi
done
[ "$interrupted" = 1 ] && status=130
if [ -f "$out/summary.json" ]; then
    python3 - "$out/summary.json" <<'PY' || true
import json, sys
s = json.load(open(sys.argv[1]))
c, t = s["controller"], s["tracking"]
e = t.get("task_error_m") or {}
print(f'run.sh: {c["cycles"]} cycles, {c["deadline_misses"]} deadline misses, wake latency p50/p99/max '
      f'{c["wake_latency_us"]["p50"]:.0f}/{c["wake_latency_us"]["p99"]:.0f}/{c["wake_latency_us"]["max"]:.0f} us, '
      f'lost samples {s["monitor"]["lost_samples"]}; task error rms {1e3*e.get("rms", float("nan")):.3f} mm, '
      f'last 2 s max {1e3*e.get("steady_max", float("nan")):.4f} mm', file=sys.stderr)
PY
    echo "run.sh: wrote $out" >&2
else
    echo "run.sh: no summary was written (see $out/monitor.log)" >&2
    [ "$status" = 0 ] && status=1
fi
exit "$status"
