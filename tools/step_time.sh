#!/usr/bin/env bash
# The controller's step time, from Rust and through the C ABI, interleaved in one session:
# each repetition runs the criterion groups `step_improved_sensor` and
# `step_improved_sensor_estimator` (c_abi then rust, the same input, scenario D's controller,
# the kinematic estimator off and on) and the C example's own timing loop (10 000 afc_step
# calls in a closed loop, scenario D, then scenarios/D-estimator.toml). Prints one row per
# repetition and the median and range of each figure.
#
#   tools/step_time.sh [REPETITIONS]     (default 3)
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-3}
cargo build --release -q -p afc-capi --features full
cc -O2 examples/c/closed_loop.c -Icapi/include -DAFC_FEATURE_SCENARIO -DAFC_FEATURE_EMULATOR \
    target/release/libafc_capi.a -lm -lpthread -ldl -o target/release/closed_loop
median() { sort -n | awk '{a[NR]=$1} END {m=(NR%2)?a[(NR+1)/2]:(a[NR/2]+a[NR/2+1])/2; printf "%.1f (%.1f to %.1f)", m, a[1], a[NR]}'; }
estimate() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['median']['point_estimate'])" "$1"; }
rows=()
for r in $(seq 1 "$reps"); do
    cargo bench -q -p afc-capi --bench ffi_step -- --noplot >/dev/null 2>&1
    row=""
    for group in step_improved_sensor step_improved_sensor_estimator; do
        row+="$(estimate target/criterion/$group/rust/new/estimates.json) "
        row+="$(estimate target/criterion/$group/c_abi/new/estimates.json) "
    done
    for scenario in D scenarios/D-estimator.toml; do
        row+="$(target/release/closed_loop "$scenario" 2>&1 >/dev/null | sed -n 's/.*p50 \([0-9]*\) ns.*/\1/p') "
    done
    echo "repetition $r (rust, c_abi; with the estimator: rust, c_abi; C closed loop p50, D then D-estimator; ns): $row"
    rows+=("$row")
done
column() {  # the median and range of column $1 over the repetitions
    printf '%s\n' "${rows[@]}" | awk -v c="$1" '{print $c}' | median
}
echo "rust step, criterion median (ns): $(column 1)"
echo "afc_step through the C ABI, criterion median (ns): $(column 2)"
echo "with the kinematic estimator: rust step (ns): $(column 3)"
echo "with the kinematic estimator: afc_step through the C ABI (ns): $(column 4)"
echo "afc_step in the C closed loop, p50 (ns): $(column 5)"
echo "afc_step in the C closed loop with the estimator, p50 (ns): $(column 6)"
