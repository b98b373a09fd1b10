#!/usr/bin/env bash
# The controller's step time, from Rust and through the C ABI, interleaved in one session:
# each repetition runs the criterion group `step_improved_sensor` (c_abi then rust, the same
# input, scenario D's controller) and the C example's own timing loop (10 000 afc_step calls in
# a closed loop). Prints one row per repetition and the median and range of each figure.
#
#   tools/step_time.sh [REPETITIONS]     (default 3)
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-3}
cargo build --release -q -p afc-ffi
cc -O2 examples/c/closed_loop.c -Iafc/ffi/include target/release/libafc.a -lm -lpthread -ldl -o target/release/closed_loop
median() { sort -n | awk '{a[NR]=$1} END {m=(NR%2)?a[(NR+1)/2]:(a[NR/2]+a[NR/2+1])/2; printf "%.1f (%.1f to %.1f)", m, a[1], a[NR]}'; }
estimate() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['median']['point_estimate'])" "$1"; }
rows=()
for r in $(seq 1 "$reps"); do
    cargo bench -q -p afc-ffi --bench ffi_step -- --noplot >/dev/null 2>&1
    c_abi=$(estimate target/criterion/step_improved_sensor/c_abi/new/estimates.json)
    rust=$(estimate target/criterion/step_improved_sensor/rust/new/estimates.json)
    loop_p50=$(target/release/closed_loop 2>&1 >/dev/null | sed -n 's/.*p50 \([0-9]*\) ns.*/\1/p')
    printf "repetition %d: criterion rust %.1f ns, criterion c_abi %.1f ns, C closed loop p50 %s ns\n" "$r" "$rust" "$c_abi" "$loop_p50"
    rows+=("$rust $c_abi $loop_p50")
done
printf '%s\n' "${rows[@]}" | awk '{print $1}' | median | sed 's/^/rust step, criterion median (ns): /'; echo
printf '%s\n' "${rows[@]}" | awk '{print $2}' | median | sed 's/^/afc_step through the C ABI, criterion median (ns): /'; echo
printf '%s\n' "${rows[@]}" | awk '{print $3}' | median | sed 's/^/afc_step in the C closed loop, p50 (ns): /'; echo
