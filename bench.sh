#!/usr/bin/env bash
# Latency benchmark: the trio beside the machine's own limits, measured in the same run.
#
#   ./bench.sh [--duration 10] [--repeat 5] [--rt] [--stress] [--out DIR]
#
# Each repetition runs, in turn, short slices at 1 kHz with the same scheduling settings:
#   (a) cyclictest (Debian's rt-tests, installed if missing) in the trio's own pattern: two
#       threads, one per CPU (thread 0 on the plant's, thread 1 on the controller's), both at
#       the same phase (-d0, as the loops run), with the loops' priority and memory locking:
#       once as cyclictest runs by default, holding /dev/cpu_dma_latency at 0 (PM QoS: the CPUs
#       poll when idle), once with --default-system (no PM QoS: the CPUs may halt); then one
#       thread, as before;
#       with --rt, then a 1 kHz loop with the controller's CPU and priority under the flight
#       recorder (puma-bench why): each wake-up 100 us late or more classified by its cause;
#   (b) a raw iceoryx2 ping-pong between two processes with the state sample's payload, and the
#       same over our own state channel, each busy-polling and event-woken;
#   (c) the trio, real-time mode, scenario D (./run.sh), woken by its timer (to compare its
#       wake-ups with cyclictest's): once holding PM QoS (its default), once with --pm-qos off;
#       then as run.sh runs it by default, with --rt under the flight recorder (--why: every
#       late event of the trio gets a cause, in its summary.json and bench.json's trio_why; the
#       runs paired with cyclictest go without it, as cyclictest does).
# Like with like: the trio holding PM QoS is paired with cyclictest's default, the trio without
# it with cyclictest --default-system, each pair from the same repetition.
# --repeat N alternates a, b, c, a, b, c, ... so that the machine's drift (its noise changes from
# minute to minute) hits all alike; every figure is then compared pair by pair, with the median
# and the range over the pairs.
# --rt: SCHED_FIFO 80 (controller 81), mlockall, one CPU per side, for every run alike (the
#       trio's own default); without it, none of them (the trio with --no-rt, which holds no PM
#       QoS, against cyclictest --default-system only).
# --stress: stress-ng (installed if missing) loads both CPUs and 256 MB of memory during every run
#       (stress-ng --cpu 2 --vm 1 --vm-bytes 256M): the "load held" case of docs/faults.md.
# First, puma-bench doctor checks the machine (DIR/doctor.txt, DIR/doctor.json, in bench.json).
# Writes DIR/bench.json, DIR/table.md, DIR/percentiles.png, DIR/histograms.png (per CPU, log
# counts), DIR/causes.png and DIR/timeline.png (the late events, with --rt), and every run's files
# in DIR/rep-N.
set -uo pipefail
cd "$(dirname "$0")"

duration=10 repeat=5 rt=0 stress=0 out=""
usage() { sed -n '2,/^set -uo/p' "$0" | grep -v '^set' | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
    case "$1" in
        --duration) duration=${2:?--duration needs a value}; shift 2 ;;
        --repeat) repeat=${2:?--repeat needs a value}; shift 2 ;;
        --out) out=${2:?--out needs a value}; shift 2 ;;
        --rt) rt=1; shift ;;
        --stress) stress=1; shift ;;
        -h|--help) usage; exit 0 ;;
        *) echo "bench.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    esac
done
[[ "$duration" =~ ^[0-9]+$ ]] && [ "$duration" -ge 1 ] || { echo "bench.sh: --duration '$duration': expected whole seconds >= 1" >&2; exit 2; }
[[ "$repeat" =~ ^[0-9]+$ ]] && [ "$repeat" -ge 1 ] || { echo "bench.sh: --repeat '$repeat': expected a whole number >= 1" >&2; exit 2; }
out=${out:-out/bench-$(date +%Y%m%d-%H%M%S)}
mkdir -p "$out" || { echo "bench.sh: cannot create $out" >&2; exit 2; }

install() {  # install Debian packages whose command is missing
    local cmd=$1 pkg=$2
    command -v "$cmd" >/dev/null 2>&1 && return 0
    echo "bench.sh: installing $pkg (for $cmd)" >&2
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$pkg"; } >/dev/null 2>&1
    command -v "$cmd" >/dev/null 2>&1 || { echo "bench.sh: could not install $pkg" >&2; exit 1; }
}
install cyclictest rt-tests
# The preemption model is read from debugfs, the kernel's events from tracefs; mount them if they
# are not (root only; harmless if refused).
[ -r /sys/kernel/debug/sched/preempt ] || mount -t debugfs none /sys/kernel/debug 2>/dev/null || true
[ -r /sys/kernel/tracing/available_tracers ] || mount -t tracefs nodev /sys/kernel/tracing 2>/dev/null || true
[ "$stress" = 1 ] && install stress-ng stress-ng

echo "bench.sh: building (release)" >&2
cargo build --release -q -p bench -p launcher -p emulator -p controller -p monitor || { echo "bench.sh: the build failed" >&2; exit 1; }
bin=target/release

# The machine first: what it is and what to change (kept in bench.json).
echo "bench.sh: checking the machine (puma-bench doctor)" >&2
"$bin/puma-bench" doctor --out "$out/doctor.json" >"$out/doctor.txt" || { echo "bench.sh: the machine check failed" >&2; exit 1; }
tail -n 1 "$out/doctor.txt" | sed 's/^/bench.sh: machine: /' >&2

cyc_rt=() pattern_rt=() ping_rt=() run_rt=(--no-rt) why_args=()
# The PM QoS variants of each side: cyclictest's default holds it, --default-system does not;
# the trio holds it by default, --pm-qos off does not. Without --rt only the second pair runs.
pm_qos_variants=(off)
if [ "$rt" = 1 ]; then
    cyc_rt=(-p 80 -m -a 1)
    # The trio's pattern: thread k on CPU k, SCHED_FIFO, mlockall (cyclictest gives both threads
    # priority 80; the loops run at 80 and 81 on separate CPUs, so neither preempts the other),
    # both threads at the same phase (-d0: cyclictest's default -d500 runs the second thread
    # every 1.5 ms, which is not the loops' pattern).
    pattern_rt=(-p 80 -m -a 0,1)
    ping_rt=(--fifo 80 --mlock --cpu 0 --pong-cpu 1)
    run_rt=()
    why_args=(--why)
    pm_qos_variants=(held off)
fi

stress_pid=""
start_stress() {
    [ "$stress" = 1 ] || return 0
    stress-ng --cpu 2 --vm 1 --vm-bytes 256M --timeout $((duration + 30)) >/dev/null 2>&1 &
    stress_pid=$!
    sleep 0.5
}
stop_stress() {
    [ -n "$stress_pid" ] || return 0
    kill "$stress_pid" 2>/dev/null; wait "$stress_pid" 2>/dev/null; stress_pid=""
    pkill -f "stress-ng --cpu 2 --vm 1" 2>/dev/null || true
}
trap 'stop_stress; echo "bench.sh: interrupted" >&2; exit 130' INT TERM

fail() { stop_stress; echo "bench.sh: $*" >&2; exit 1; }
for k in $(seq "$repeat"); do
    d="$out/rep-$k"
    mkdir -p "$d"
    for qos in "${pm_qos_variants[@]}"; do
        name=cyclictest-pattern qos_args=()
        [ "$qos" = off ] && name=cyclictest-pattern-no-pm-qos qos_args=(--default-system)
        echo "bench.sh: repetition $k/$repeat: (a) cyclictest in the trio's pattern (2 threads, -d0), PM QoS $qos, ${duration} s" >&2
        start_stress
        cyclictest -t2 -d0 -i1000 -D "${duration}" -q -h 100000 --histfile="$d/$name.hist" "${pattern_rt[@]}" "${qos_args[@]}" \
            >"$d/$name.log" 2>&1 || fail "cyclictest (pattern, PM QoS $qos) failed (see $d/$name.log)"
        stop_stress
        "$bin/puma-bench" cyclictest --histfile "$d/$name.hist" --pm-qos "$qos" --out "$d/$name.json" \
            || fail "reading cyclictest's histogram ($name)"
    done
    echo "bench.sh: repetition $k/$repeat: (a) cyclictest, one thread, ${duration} s" >&2
    start_stress
    cyclictest -t1 -i1000 -D "${duration}" -q -h 100000 --histfile="$d/cyclictest.hist" "${cyc_rt[@]}" >"$d/cyclictest.log" 2>&1 \
        || fail "cyclictest failed (see $d/cyclictest.log)"
    stop_stress
    "$bin/puma-bench" cyclictest --histfile "$d/cyclictest.hist" --pm-qos held --out "$d/cyclictest.json" || fail "reading cyclictest's histogram"
    if [ "$rt" = 1 ]; then
        echo "bench.sh: repetition $k/$repeat: (a) why the loop's wake-ups are late (puma-bench why), ${duration} s" >&2
        start_stress
        "$bin/puma-bench" why --duration "$duration" --out "$d/why.json" >"$d/why.txt" 2>&1 \
            || { stop_stress; fail "puma-bench why failed (see $d/why.txt)"; }
        stop_stress
    fi
    for channel in raw ours; do
        for wake in busy event; do
            echo "bench.sh: repetition $k/$repeat: (b) ping-pong, $channel channel, $wake, ${duration} s" >&2
            start_stress
            "$bin/puma-bench" pingpong --channel "$channel" --wake "$wake" --duration "$duration" "${ping_rt[@]}" \
                --out "$d/ipc-$channel-$wake.json" 2>"$d/ipc-$channel-$wake.log" || { stop_stress; fail "ping-pong $channel $wake failed (see $d/ipc-$channel-$wake.log)"; }
            stop_stress
        done
    done
    for qos in "${pm_qos_variants[@]}"; do
        name=trio qos_args=()
        [ "$qos" = off ] && name=trio-no-pm-qos
        [ "$qos" = off ] && [ "$rt" = 1 ] && qos_args=(--pm-qos off)
        echo "bench.sh: repetition $k/$repeat: (c) the trio, scenario D, timer wake-ups, PM QoS $qos, ${duration} s" >&2
        start_stress
        ./run.sh --no-build --scenario D --duration "$duration" "${run_rt[@]}" --wake timer "${qos_args[@]}" --out "$d/$name" \
            2>"$d/$name.log" || { stop_stress; fail "the trio failed (see $d/$name.log)"; }
        stop_stress
    done
    echo "bench.sh: repetition $k/$repeat: (c) the trio as run.sh runs it, ${duration} s" >&2
    start_stress
    ./run.sh --no-build --scenario D --duration "$duration" "${run_rt[@]}" "${why_args[@]}" --out "$d/trio-default" 2>"$d/trio-default.log" \
        || { stop_stress; fail "the trio failed (see $d/trio-default.log)"; }
    stop_stress
done

settings=$(printf '{"duration_s": %s, "repeat": %s, "rt": %s, "stress": %s, "period_us": 1000, "latch_us": 250}' \
    "$duration" "$repeat" "$([ "$rt" = 1 ] && echo true || echo false)" "$([ "$stress" = 1 ] && echo true || echo false)")
"$bin/puma-bench" report --dir "$out" --settings "$settings" > "$out/table.md.log" || fail "the report failed"
cat "$out/table.md" >&2
echo "bench.sh: wrote $out/bench.json, $out/table.md and the plots ($out/*.png)" >&2
