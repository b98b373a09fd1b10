#!/usr/bin/env python3
"""Interleaved A/B runs of the real-time trio: each repetition runs every variant once, in turn,
so that the machine's minute-to-minute noise hits all of them alike. Prints one table per
figure (a column per variant, a row per repetition, then the median) and writes them as JSON.

Usage (from the repository's root, after `cargo build --release`):
  tools/trio_ab.py --repeat 5 --duration 10 --out out/ab -- "" "--wake state" "--pm-qos off"

Each variant is a string of extra run.sh options ("" is the default); a variant that starts with
@DIR runs DIR's run.sh instead (another checkout, built there: an earlier commit as the baseline),
and @FILE.sh that script.
The figures come from each
run's summary.json: the last-2-s max and rms true error, the brakes for lost commands, plant-lost events,
the controller's wake-up p99 (timer wake-ups), sensor to actuator p99, late commands per 10 000
ticks, deadline misses, the steal time and the late wake-ups.
"""
import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys

FIGURES = [
    ("last 2 s max error (mm)", lambda s: 1e3 * s["tracking"]["task_error_m"]["steady_max"]),
    ("rms error (mm)", lambda s: 1e3 * s["tracking"]["task_error_m"]["rms"]),
    ("brakes for lost commands", lambda s: s["plant"]["brakes_for_lost_commands"]),
    ("plant lost events", lambda s: s["controller"]["plant_lost_events"]),
    ("controller wake-up p99 (us)", lambda s: s["controller"]["wake_latency_us"]["p99"]),
    ("state to wake-up p99 (us)", lambda s: s["controller"]["state_to_wake_us"]["p99"]),
    ("plant wake-up p99 (us)", lambda s: s["plant"]["tick_latency_us"]["p99"]),
    ("sensor to actuator p99 (us)", lambda s: s["latency"]["sensor_to_actuator_us"]["p99"]),
    ("late commands per 10 000 ticks", lambda s: 1e4 * s["plant"]["late_commands"] / max(s["plant"]["ticks"], 1)),
    ("deadline misses", lambda s: s["controller"]["deadline_misses"]),
    ("steal (ms)", lambda s: s["stalls"]["steal_ms"]),
    ("late wake-ups plant / controller",
     lambda s: f'{s["stalls"]["plant_late_wakeups"]} / {s["stalls"]["controller_late_wakeups"]}'),
]


def run(variant, duration, out, ns):
    words = shlex.split(variant)
    script = "./run.sh"
    if words and words[0].startswith("@"):
        where = words.pop(0)[1:]
        script = where if where.endswith(".sh") else os.path.join(where, "run.sh")
    out = os.path.abspath(out)
    cmd = [script, "--no-build", "--duration", str(duration), "--ns", ns, "--out", out] + words
    log = open(out + ".log", "w")
    status = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT).returncode
    if status != 0:
        sys.exit(f"trio_ab: {' '.join(cmd)} failed with {status}; see {out}.log")
    return json.load(open(os.path.join(out, "summary.json")))


def figure(get, summary):
    """A figure of a summary, or None where it lacks it (an older checkout's summary)."""
    try:
        return get(summary)
    except (KeyError, TypeError):
        return None


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--out", default="out/ab")
    p.add_argument("variants", nargs="+", help='run.sh options per variant, "" for the default')
    a = p.parse_args()
    if a.repeat < 1 or not a.duration > 0:
        sys.exit("trio_ab: --repeat >= 1 and --duration > 0")
    os.makedirs(a.out, exist_ok=True)
    names = [v if v else "(default)" for v in a.variants]
    results = {n: [] for n in names}
    for k in range(1, a.repeat + 1):
        for i, (name, variant) in enumerate(zip(names, a.variants)):
            print(f"trio_ab: repetition {k}/{a.repeat}, variant {name}", file=sys.stderr, flush=True)
            s = run(variant, a.duration, os.path.join(a.out, f"rep{k}-v{i}"), f"ab{os.getpid()}-{k}-{i}")
            results[name].append({label: figure(get, s) for label, get in FIGURES})
    json.dump({"variants": names, "duration_s": a.duration, "results": results},
              open(os.path.join(a.out, "ab.json"), "w"), indent=2)

    def cell(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    print(f"trio_ab: {a.repeat} interleaved repetitions of {a.duration} s; runs and ab.json in {a.out}")
    for label, _ in FIGURES:
        print(f"\n{label}\n\n| repetition | " + " | ".join(names) + " |")
        print("| --- |" + " --- |" * len(names))
        for k in range(a.repeat):
            print(f"| {k + 1} | " + " | ".join(cell(results[n][k][label]) for n in names) + " |")
        meds = []
        for n in names:
            vals = [r[label] for r in results[n] if isinstance(r[label], (int, float))]
            meds.append(cell(statistics.median(vals)) if vals else "-")
        print("| median | " + " | ".join(meds) + " |")


if __name__ == "__main__":
    main()
