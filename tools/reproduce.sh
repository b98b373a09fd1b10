#!/usr/bin/env bash
# Reproduces docs/results.md's numbers: every scenario under both readings, the smoothed-phase
# variants, and a Monte Carlo sweep of D.
#   tools/reproduce.sh [OUT_DIR] [--set KEY=VALUE ...]   (default: out/results)
# The --set overrides go to every run, e.g. --set plant.latch_substeps=4 for the drives'
# latch a whole period after the sample (the column "L = T" of docs/results.md). Every run is
# the paper's: without the drive's joint limits and the controller's effort clamp (the paper
# has neither; docs/safety.md says what they change).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/results}
shift $(( $# > 0 ? 1 : 0 ))
extra=(--set plant.limits.enforce=false --set 'controller.effort_limit=[1e9, 1e9, 1e9]' "$@")
cargo build --release -q -p sim
sim=target/release/puma-sim
for s in A B C D E D-torque; do
    for r in sensor model; do
        "$sim" run "$s" "${extra[@]}" --reading "$r" --out "$out/$s-$r" 2>/dev/null
    done
done
for s in B D; do
    "$sim" run "$s" "${extra[@]}" --set reference.phase=smoothed --out "$out/$s-sensor-smoothed" 2>/dev/null
done
"$sim" run D "${extra[@]}" --set 'controller.q=[[40000.0,0.0],[0.0,10.0]]' --out "$out/D-sensor-design-q" --no-figures 2>/dev/null
"$sim" run D "${extra[@]}" --set 'controller.q=[[40000.0,0.0],[0.0,10.0]]' --duration 30 --out "$out/D-sensor-design-q-30s" --no-figures 2>/dev/null
"$sim" sweep D "${extra[@]}" --trials 200 --seed 1 --out "$out/D-sweep"
python3 - "$out" <<'PY'
import json, sys, os
out = sys.argv[1]
for d in sorted(os.listdir(out)):
    p = os.path.join(out, d, "summary.json")
    if not os.path.exists(p):
        continue
    s = json.load(open(p))
    t, m = s["task_error_m"], s["task_error_model_m"]
    fmt = lambda e: "-" if e is None else f'{e["rms"]*1e3:.3f} / {e["max"]*1e3:.2f} / {e["steady_max"]*1e3:.5f}'
    print(f'{d:28s} stable={s["stable"]!s:5s} true(mm rms/max/steady)={fmt(t):30s} model={fmt(m):30s} '
          f'joint_steady={[round(x,4) for x in s["joint_error_rad"]["steady_max"]]} V={[round(x,1) for x in s["voltage_v"]["max_abs"]]} '
          f'cmd={[float(f"{x:.3g}") for x in s["command"]["max_abs"]]} sat={[round(x,3) for x in s["saturation_fraction"]]} rt={s["realtime_factor"]:.0f}x')
PY
