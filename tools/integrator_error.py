#!/usr/bin/env python3
"""The plant's integration error under each integrator, against a converged reference.

For each scenario: `puma-sim run` with RK4 at 16x the scenario's sub-steps (the latch kept at
the same time: 16x its latch_substeps), then with each integrator as the scenario sets its
grid; every run's true wrist-centre path (trace.csv's x_true) and joint angles are compared
tick by tick with the reference's. Prints a Markdown table.

Usage: tools/integrator_error.py [--bin target/release/puma-sim] [SCENARIO ...]
       (default scenarios: A B C D E D-torque; build with `cargo build --release -p sim` first)
"""

import argparse
import csv
import math
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

INTEGRATORS = ["rk4", "rk4_dp5", "rk4_rk6", "tsit5"]
REFINE = 16  # the reference's sub-steps per scenario sub-step (64 at the default 4)


def run(binary, scenario, overrides, out):
    args = [binary, "run", scenario, "--out", str(out), "--no-figures"]
    for o in overrides:
        args += ["--set", o]
    done = subprocess.run(args, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"integrator_error: {' '.join(args)} failed:\n{done.stderr}")
    with open(out / "trace.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    x = [[float(r[k]) for k in ("x_true_m", "y_true_m", "z_true_m")] for r in rows]
    q = [[float(r[f"q{j}_rad"]) for j in (1, 2, 3)] for r in rows]
    return x, q


def max_distance(a, b):
    if len(a) != len(b):
        sys.exit(f"integrator_error: traces of {len(a)} and {len(b)} rows")
    return max(math.dist(p, r) for p, r in zip(a, b))


def max_joint(a, b):
    return max(max(abs(u - v) for u, v in zip(p, r)) for p, r in zip(a, b))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bin", default="target/release/puma-sim")
    parser.add_argument("scenarios", nargs="*", default=["A", "B", "C", "D", "E", "D-torque"])
    a = parser.parse_args()
    if not Path(a.bin).is_file():
        sys.exit(f"integrator_error: no {a.bin}: run `cargo build --release -p sim` first")
    print("| scenario | " + " | ".join(f"`{i}` (m / rad)" for i in INTEGRATORS) + " |")
    print("| --- |" + " --- |" * len(INTEGRATORS))
    with tempfile.TemporaryDirectory() as tmp:
        for scenario in a.scenarios:
            path = Path("scenarios") / f"{scenario}.toml"
            plant = tomllib.loads(path.read_text())["plant"]
            n, latch = plant["substeps"], plant.get("latch_substeps", 1)
            reference = run(
                a.bin,
                scenario,
                ['plant.integrator="rk4"', f"plant.substeps={n * REFINE}", f"plant.latch_substeps={latch * REFINE}"],
                Path(tmp) / f"{scenario}-ref",
            )
            cells = []
            for integrator in INTEGRATORS:
                x, q = run(a.bin, scenario, [f'plant.integrator="{integrator}"'], Path(tmp) / f"{scenario}-{integrator}")
                cells.append(f"{max_distance(x, reference[0]):.2e} / {max_joint(q, reference[1]):.2e}")
            print(f"| {scenario} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
