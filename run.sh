#!/usr/bin/env bash
# Runs the trio (plant emulator, 1 kHz controller, monitor) over iceoryx2 and leaves the
# summary (JSON), histograms (.hgrm), recordings (trace.csv, run.mcap) and the processes' logs in an
# output folder.
#
#   ./run.sh [--scenario D] [--duration 10] [--out DIR] [--no-rt] [--lockstep] [--ns NAME] [--reading sensor|model]
#            [--plant rust|c] [--respawn plant|controller|monitor|all] [--max-restarts 5] [--restart-window 60]
#            [--tui] [--zenoh-listen ENDPOINT] [--zenoh-connect ENDPOINT] [--no-build]
#            [--pm-qos global|cpu|off] [--wake timer|state]
#
# The monitor's status line is printed once a second. --tui shows the live dashboard instead
#       (q stops the trio cleanly, p freezes the view); without a terminal, the status lines.
# --zenoh-listen/--zenoh-connect ENDPOINT: the monitor also publishes read-only telemetry over
#       Zenoh (puma/<ns>/telemetry, status, summary); builds the monitor with --features zenoh.
# --no-build: run the binaries in target/release as they are (benchmark scripts).
#
# Real-time options are the default (as ros2_control_node does): SCHED_FIFO (plant 80,
#       controller 81), mlockall, plant on CPU 0 and controller on CPU 1, and a PM QoS request
#       that keeps the CPUs polling when idle instead of halting (--pm-qos global: the
#       default, /dev/cpu_dma_latency held at 0; cpu: only the loops' CPUs; off: none). What
#       the OS refuses is reported and the run goes on; summary.json says what was granted.
#       The monitor runs at nice 10: it yields to the loops. --no-rt: none of it (--rt is
#       accepted: the default). Polling costs: an idle CPU burns its core while the trio runs.
# --wake timer|state: what starts a controller cycle: its timer at each tick plus the offset
#       (the default), or the plant's state as soon as it arrives, the timer being the bound.
# --lockstep: the plant advances only when the controller has answered; deterministic, equal
#       to `puma-sim run` sample for sample; --duration is then simulated time.
# --plant c: the plant side is examples/c/plant_bridge.c (the wire contract spoken from C,
#       built here with cc) instead of puma-plant.
# --respawn NAME (repeatable; all = the three): a supervised process that dies is restarted
#       while the others go on, after 100 ms, doubling per restart up to 2 s; at most
#       --max-restarts (5) within --restart-window (60) s, then the run ends, naming it. A
#       restarted controller resumes from the monitor's theta_snapshot.json. The outages are in
#       summary.json under "supervision". Without --respawn, a dying process ends the run.
# Exit status: 0 when every process succeeded; otherwise 1, naming the process that failed.
set -uo pipefail
cd "$(dirname "$0")"

scenario=D duration=10 out="" rt=1 lockstep=0 ns="puma-$$" reading="" plant_kind=rust tui=0
zenoh_args=() build=1 pm_qos="" wake="" 
max_restarts=5 restart_window=60
declare -A respawn=()
usage() { sed -n '2,/^set -uo/p' "$0" | grep -v '^set' | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
    case "$1" in
        --scenario) scenario=${2:?--scenario needs a value}; shift 2 ;;
        --duration) duration=${2:?--duration needs a value}; shift 2 ;;
        --out) out=${2:?--out needs a value}; shift 2 ;;
        --ns) ns=${2:?--ns needs a value}; shift 2 ;;
        --reading) reading=${2:?--reading needs a value}; shift 2 ;;
        --plant) plant_kind=${2:?--plant needs rust or c}; shift 2 ;;
        --respawn)
            case "${2:-}" in
                plant|controller|monitor) respawn[$2]=1 ;;
                all) respawn[plant]=1 respawn[controller]=1 respawn[monitor]=1 ;;
                *) echo "run.sh: --respawn '${2:-}': expected plant, controller, monitor or all" >&2; exit 2 ;;
            esac
            shift 2 ;;
        --max-restarts) max_restarts=${2:?--max-restarts needs a number}; shift 2 ;;
        --restart-window) restart_window=${2:?--restart-window needs seconds}; shift 2 ;;
        --rt) rt=1; shift ;;
        --no-rt) rt=0; shift ;;
        --tui) tui=1; shift ;;
        --no-build) build=0; shift ;;
        --zenoh-listen|--zenoh-connect) zenoh_args+=("$1" "${2:?$1 needs an endpoint, e.g. tcp/127.0.0.1:7447}"); shift 2 ;;
        --lockstep) lockstep=1; shift ;;
        --pm-qos)
            case "${2:-}" in
                global|cpu|off) pm_qos=$2 ;;
                *) echo "run.sh: --pm-qos '${2:-}': expected global, cpu or off" >&2; exit 2 ;;
            esac
            shift 2 ;;
        --wake)
            case "${2:-}" in
                timer|state) wake=$2 ;;
                *) echo "run.sh: --wake '${2:-}': expected timer or state" >&2; exit 2 ;;
            esac
            shift 2 ;;
        -h|--help) usage; exit 0 ;;
        *) echo "run.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    esac
done
if ! [[ "$duration" =~ ^[0-9]+([.][0-9]+)?$ ]] || [ "$(awk "BEGIN{print ($duration > 0)}")" != 1 ]; then
    echo "run.sh: --duration '$duration': expected a positive number of seconds" >&2; exit 2
fi
for n in "$max_restarts" "$restart_window"; do
    [[ "$n" =~ ^[0-9]+$ ]] || { echo "run.sh: --max-restarts and --restart-window take whole numbers, not '$n'" >&2; exit 2; }
done
if [ "$lockstep" = 1 ] && [ ${#respawn[@]} -gt 0 ]; then
    echo "run.sh: --respawn is for real-time runs (a lockstep run is a deterministic replay)" >&2; exit 2
fi
case "$plant_kind" in
    rust|c) ;;
    *) echo "run.sh: --plant '$plant_kind': expected rust or c" >&2; exit 2 ;;
esac
out=${out:-out/run-$(date +%Y%m%d-%H%M%S)}
mkdir -p "$out" || { echo "run.sh: cannot create $out" >&2; exit 2; }

[ "$build" = 1 ] && ! command -v cargo >/dev/null 2>&1 && { echo "run.sh: cargo not found on PATH; install the Rust toolchain (rustup) first" >&2; exit 1; }
monitor_features=()
[ ${#zenoh_args[@]} -gt 0 ] && monitor_features=(--features monitor/zenoh)
if [ "$build" = 1 ]; then
    echo "run.sh: building (release)" >&2
    if ! cargo build --release -q -p emulator -p controller -p monitor "${monitor_features[@]}"; then
        echo "run.sh: the build failed" >&2; exit 1
    fi
fi
bin=target/release
for b in puma-plant puma-controller puma-monitor; do
    [ -x "$bin/$b" ] || { echo "run.sh: missing binary $bin/$b" >&2; exit 1; }
done
plant_cmd=("$bin/puma-plant" run)
if [ "$plant_kind" = c ]; then
    command -v cc >/dev/null 2>&1 || { echo "run.sh: --plant c needs a C compiler (cc)" >&2; exit 1; }
    if ! cargo build --release -q -p afc-capi --features full \
        || ! cc -O2 examples/c/plant_bridge.c -Icapi/include -DAFC_FEATURE_SCENARIO -DAFC_FEATURE_EMULATOR \
            -DAFC_FEATURE_WIRE "$bin/libafc_capi.a" -lm -lpthread -ldl -o "$bin/plant_bridge"; then
        echo "run.sh: building the C plant bridge failed" >&2; exit 1
    fi
    plant_cmd=("$bin/plant_bridge")
fi

common=(--scenario "$scenario" --ns "$ns")
extra=()
[ -n "$reading" ] && extra+=(--reading "$reading")
# The loop binaries apply their real-time defaults themselves; the C bridge is told them.
plant_rt=() ctrl_rt=()
if [ "$rt" = 0 ]; then
    plant_rt=(--no-rt) ctrl_rt=(--no-rt)
    [ "$plant_kind" = c ] && plant_rt=()
elif [ "$plant_kind" = c ] && [ "$lockstep" = 0 ]; then
    plant_rt=(--fifo 80 --mlock --cpu 0 --pm-qos "${pm_qos:-global}")
fi
if [ -n "$pm_qos" ] && [ "$rt" = 1 ] && [ "$lockstep" = 0 ]; then
    ctrl_rt+=(--pm-qos "$pm_qos")
    [ "$plant_kind" = rust ] && plant_rt+=(--pm-qos "$pm_qos")
fi
[ -n "$wake" ] && [ "$lockstep" = 0 ] && ctrl_rt+=(--wake "$wake")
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
start_failed() {
    stop controller plant; stop monitor
    [ "$tui" = 1 ] && exec 2>&3 && tail -n 20 "$out/run.sh.log" >&2
    exit 1
}

monitor_args=("${zenoh_args[@]}")
stop_file="$out/stop.request"
rm -f "$stop_file"
[ "$tui" = 1 ] && monitor_args+=(--tui --stop-file "$stop_file")
# The monitor's newest status line, on the terminal once a second (the dashboard replaces it).
last_status=""
print_status() {
    [ "$tui" = 1 ] && return
    local line
    line=$(tail -n 4 "$out/monitor.log" 2>/dev/null | grep 'puma-monitor: t=' | tail -n 1)
    [ -n "$line" ] && [ "$line" != "$last_status" ] && echo "$line" >&2
    last_status=$line
}
declare -A log=() starts=() exit_rc=()
# start NAME [EXTRA...]: starts one process, its output in $out/NAME.log (NAME.restartK.log
# for the K-th restart), and waits until it says it is ready.
start() {
    local name=$1; shift
    local n=${starts[$name]:-0}
    log[$name]="$out/$name.log"
    [ "$n" -gt 0 ] && log[$name]="$out/$name.restart$n.log"
    starts[$name]=$((n + 1))
    case "$name" in
        monitor) nice -n 10 "$bin/puma-monitor" "${common[@]}" "${extra[@]}" "${monitor_args[@]}" --out "$out" --mode "$mode" "$@" >"${log[$name]}" 2>&1 & ;;
        plant) "${plant_cmd[@]}" "${common[@]}" "${plant_rt[@]}" "${loop_args[@]}" --out "$out" "$@" >"${log[$name]}" 2>&1 & ;;
        controller) "$bin/puma-controller" run "${common[@]}" "${extra[@]}" "${ctrl_rt[@]}" "${loop_args[@]}" --out "$out" "$@" >"${log[$name]}" 2>&1 & ;;
    esac
    pid[$name]=$!
    wait_ready "$name" "${log[$name]}"
}
start monitor || start_failed
if [ "$tui" = 1 ]; then
    # The dashboard owns the terminal: run.sh's own messages go to its log until the end.
    exec 3>&2 2>>"$out/run.sh.log"
fi
start plant || start_failed
start controller || start_failed
echo "run.sh: scenario $scenario, $mode, ${duration} s, namespace $ns, plant: ${plant_cmd[0]##*/}; monitor log: $out/monitor.log" >&2

if [ "$lockstep" = 1 ]; then
    wait "${pid[plant]}" "${pid[controller]}" 2>/dev/null
else
    # Wait for the duration, or until a loop process ends early; a supervised one is restarted.
    # Milliseconds from bash's own clock into $now: no process forked on the loops' CPUs.
    now_ms() { local t=${EPOCHREALTIME/[.,]/}; now=$((t / 1000)); }
    # A pipe nobody writes: `read -t` on it sleeps without forking sleep(1).
    exec {nap_fd}<> <(:)
    nap() { read -r -t "$1" -u "$nap_fd" _ || true; }
    now_ms; started_ms=$now
    end_ms=$(( started_ms + $(awk "BEGIN{printf \"%d\", $duration * 1000}") ))
    outages=() gave_up=""
    declare -A restart_times=()
    next_status_ms=$((started_ms + 1000))
    while now_ms && [ "$interrupted" = 0 ] && [ "$now" -lt "$end_ms" ] && [ -z "$gave_up" ]; do
        if [ -f "$stop_file" ]; then
            echo "run.sh: stop asked from the dashboard; stopping the trio" >&2; break
        fi
        if [ "$now" -ge "$next_status_ms" ]; then
            print_status; next_status_ms=$((next_status_ms + 1000))
        fi
        for name in plant controller monitor; do
            [ -z "${pid[$name]}" ] && continue
            kill -0 "${pid[$name]}" 2>/dev/null && continue
            wait "${pid[$name]}" 2>/dev/null
            rc=$?
            if [ -z "${respawn[$name]:-}" ]; then
                [ "$name" = monitor ] && { exit_rc[$name]=$rc; pid[$name]=""; continue; }  # noticed at the end
                exit_rc[$name]=$rc; gave_up=$name; break
            fi
            now_ms; died_ms=$now
            # The restarts within the window, this one included.
            recent=() 
            for t in ${restart_times[$name]:-}; do [ $((died_ms - t)) -le $((restart_window * 1000)) ] && recent+=("$t"); done
            if [ ${#recent[@]} -ge "$max_restarts" ]; then
                echo "run.sh: $name died again (exit status $rc) after ${#recent[@]} restarts within ${restart_window} s; giving up" >&2
                outages+=("{\"process\":\"$name\",\"exit_status\":$rc,\"at_s\":$(( (died_ms - started_ms) ))e-3,\"restarted\":false}")
                exit_rc[$name]=$rc; gave_up=$name; break
            fi
            backoff_ms=$(( 100 << ${#recent[@]} )); [ "$backoff_ms" -gt 2000 ] && backoff_ms=2000
            echo "run.sh: $name died (exit status $rc$([ "$rc" -gt 128 ] && echo ", signal $((rc - 128))")); restarting in ${backoff_ms} ms" >&2
            for _ in $(seq $((backoff_ms / 10))); do [ "$interrupted" = 1 ] && break; sleep 0.01; done
            [ "$interrupted" = 1 ] && break
            restart_times[$name]="${recent[*]} $died_ms"
            args=()
            if [ "$name" = controller ] && [ -f "$out/theta_snapshot.json" ]; then
                # The learned state as it was at the restart (the monitor goes on rewriting the file).
                cp "$out/theta_snapshot.json" "$out/restore.${starts[controller]}.json"
                args=(--restore "$out/restore.${starts[controller]}.json")
            fi
            [ "$name" = monitor ] && args=(--keep-reports)
            if ! start "$name" "${args[@]}"; then
                [ "$interrupted" = 1 ] && break
                gave_up=$name; break
            fi
            now_ms; up_ms=$now
            outages+=("{\"process\":\"$name\",\"exit_status\":$rc,\"signal\":$([ "$rc" -gt 128 ] && echo $((rc - 128)) || echo null),\"at_s\":$(( died_ms - started_ms ))e-3,\"down_ms\":$(( up_ms - died_ms )),\"restarted\":true,\"log\":\"${log[$name]##*/}\"}")
            echo "run.sh: $name is back after $(( up_ms - died_ms )) ms" >&2
        done
        nap 0.05
    done
fi
stop controller plant
stop monitor
[ "$tui" = 1 ] && exec 2>&3 3>&-

status=0
for name in plant controller monitor; do
    if [ -n "${exit_rc[$name]:-}" ]; then
        rc=${exit_rc[$name]}
    else
        wait "${pid[$name]}" 2>/dev/null
        rc=$?
    fi
    if [ "$rc" != 0 ] && [ "$rc" != 130 ]; then
        echo "run.sh: $name failed (exit status $rc); its log: ${log[$name]:-$out/$name.log}" >&2
        tail -n 5 "${log[$name]:-$out/$name.log}" >&2
        status=1
    fi
done
if [ -n "${gave_up:-}" ] && [ -n "${respawn[$gave_up]:-}" ]; then
    echo "run.sh: $gave_up: restarts ran out; its last log: ${log[$gave_up]}" >&2
    status=1
fi
[ "$interrupted" = 1 ] && status=130
if [ ${#respawn[@]} -gt 0 ] && [ -f "$out/summary.json" ]; then
    # The outages, with what the others did meanwhile, into the summary.
    printf '%s\n' "${outages[@]}" > "$out/outages.jsonl"
    python3 - "$out/summary.json" "$out/outages.jsonl" "${!respawn[*]}" "$max_restarts" "$restart_window" <<'PY' || true
import json, sys
path, outages_path, supervised, max_restarts, window = sys.argv[1:6]
s = json.load(open(path))
outages = [json.loads(l) for l in open(outages_path) if l.strip()]
faults = {f["kind"]: f["count"] for f in s.get("faults", [])}
s["supervision"] = {
    "respawn": sorted(supervised.split()),
    "max_restarts": int(max_restarts),
    "restart_window_s": int(window),
    "outages": outages,
    "recovered": all(o["restarted"] for o in outages),
    # What the others did while one was down: the controller's cycles flagged plant_lost (it
    # held), and the plant's ticks flagged command_lost (it braked), over the whole run.
    "controller_cycles_held": faults.get("plant_lost", 0),
    "plant_ticks_braked_for_lost_commands": faults.get("command_lost", 0),
}
json.dump(s, open(path, "w"), indent=2)
PY
fi
if [ -f "$out/summary.json" ]; then
    python3 - "$out/summary.json" <<'PY' || true
import json, sys
s = json.load(open(sys.argv[1]))
c, t = s["controller"], s["tracking"]
e = t.get("task_error_m") or {}
st = s.get("stalls") or {}
steal = st.get("steal_ms")
# What paced the loop: the state's arrival (the default), or the timer.
w, what = c["wake_latency_us"], "wake latency"
if (c.get("state_to_wake_us") or {}).get("count", 0) > w.get("count", 0):
    w, what = c["state_to_wake_us"], "state to wake-up"
print(f'run.sh: {c["cycles"]} cycles, {c["deadline_misses"]} deadline misses, {what} p50/p99/max '
      f'{w["p50"]:.0f}/{w["p99"]:.0f}/{w["max"]:.0f} us, '
      f'lost samples {s["monitor"]["lost_samples"]}; task error rms {1e3*e.get("rms", float("nan")):.3f} mm, '
      f'last 2 s max {1e3*e.get("steady_max", float("nan")):.4f} mm', file=sys.stderr)
print(f'run.sh: the machine: steal {"?" if steal is None else f"{steal:.0f}"} ms, late wake-ups plant '
      f'{st.get("plant_late_wakeups")} controller {st.get("controller_late_wakeups")}; brakes for lost commands '
      f'{s["plant"].get("brakes_for_lost_commands")}, plant lost {c.get("plant_lost_events")}', file=sys.stderr)
PY
    echo "run.sh: wrote $out" >&2
else
    echo "run.sh: no summary was written (see $out/monitor.log)" >&2
    [ "$status" = 0 ] && status=1
fi
exit "$status"
