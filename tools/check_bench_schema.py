"""Checks the schema of bench.sh's output (not its figures): CI runs a 2-second benchmark and this.

Usage: python3 tools/check_bench_schema.py DIR
"""
import json
import os
import sys

d = sys.argv[1]
b = json.load(open(os.path.join(d, "bench.json")))
errors = []


def need(obj, path):
    cur = obj
    for key in path.split("."):
        if not isinstance(cur, dict) or key not in cur:
            errors.append(f"bench.json lacks {path}")
            return None
        cur = cur[key]
    return cur


for key in ["kernel", "preemption", "cores", "cpu", "sched_fifo_in_force"]:
    need(b, f"machine.{key}")
for block in ["wake_latency_us.cyclictest", "wake_latency_us.controller", "wake_latency_us.plant",
              "wake_latency_us.cyclictest_pattern_plant_cpu", "wake_latency_us.cyclictest_pattern_controller_cpu",
              "wake_latency_us.controller_no_pm_qos", "wake_latency_us.plant_no_pm_qos",
              "wake_latency_us.cyclictest_pattern_no_pm_qos_plant_cpu",
              "wake_latency_us.cyclictest_pattern_no_pm_qos_controller_cpu", "trio_default.sensor_to_actuator_us",
              "one_way_latency_us.raw_busy",
              "one_way_latency_us.ours_busy", "one_way_latency_us.raw_event", "one_way_latency_us.ours_event",
              "controller_compute_us", "sensor_to_actuator_us"]:
    for p in ["p50", "p99", "p999", "max"]:
        v = need(b, f"side_by_side.{block}.{p}")
        if v is not None and not isinstance(v, (int, float)):
            errors.append(f"side_by_side.{block}.{p} is not a number: {v!r}")
need(b, "side_by_side.deadline_misses_per_100k.controller")
need(b, "side_by_side.deadline_misses_per_100k.cyclictest_over_one_period")
need(b, "side_by_side.deadline_misses_per_100k.cyclictest_pattern_over_one_period")
need(b, "side_by_side.deadline_misses_per_100k.cyclictest_pattern_no_pm_qos_over_one_period")
for key in ["wake", "last_2s_max_error_mm", "late_commands_per_10k", "cyclictest_over_150_us_per_10k",
            "brakes_for_lost_commands"]:
    need(b, f"side_by_side.trio_default.{key}")
for r in ["wake_latency_p99", "wake_latency_vs_pattern_p99", "plant_tick_vs_pattern_p99",
          "wake_latency_vs_pattern_no_pm_qos_p99", "plant_tick_vs_pattern_no_pm_qos_p99", "one_way_busy_p50",
          "one_way_event_p99", "deadline_misses_per_100k"]:
    for k in ["pairs", "ratios", "median", "min", "max"]:
        need(b, f"ratios.{r}.{k}")
for r in ["deadline_misses_minus_pattern_per_100k", "deadline_misses_minus_pattern_no_pm_qos_per_100k"]:
    for k in ["pairs", "differences", "median", "min", "max"]:
        need(b, f"ratios.{r}.{k}")
goals = need(b, "goals") or []
if len(goals) != 8 or not all({"goal", "measured", "limit", "met"} <= set(g) for g in goals):
    errors.append("goals: expected 8 entries with goal, measured, limit, met")
runs = need(b, "runs") or []
if not runs or "breakdown_us" not in runs[0].get("trio", {}):
    errors.append("runs[0].trio.breakdown_us missing")
for key in ["trio_timer", "trio_no_pm_qos", "trio_default"]:
    if not runs or not isinstance(runs[0].get(key), dict) or "stalls" not in runs[0][key]:
        errors.append(f"runs[0].{key}.stalls missing")
for side in ["cyclictest_pattern", "cyclictest_pattern_no_pm_qos"]:
    if not runs or "pm_qos" not in (runs[0].get(side) or {}):
        errors.append(f"runs[0].{side}.pm_qos missing")
for f in ["percentiles.png", "table.md", "rep-1/cyclictest.hgrm", "rep-1/ipc-raw-busy.hgrm", "rep-1/ipc-ours-busy.hgrm",
          "rep-1/trio/controller_wake_latency.hgrm", "rep-1/trio/summary.json", "rep-1/trio-no-pm-qos/summary.json",
          "rep-1/trio-default/summary.json", "rep-1/cyclictest-pattern-no-pm-qos.hgrm"]:
    if not os.path.exists(os.path.join(d, f)):
        errors.append(f"{f} missing")
if errors:
    print("bench schema: " + "; ".join(errors))
    sys.exit(1)
print("bench schema: ok")
