"""The Python package's figures against the Rust binaries', interleaved round by round, on
this machine (median and range over the rounds):

  loop    a Python loop of Plant.tick + Controller.step over D, against the Rust loop
          (simulate(), which keeps the trace too): the overhead per period;
  sweep   sweep() of 2 000 draws against `puma-sim sweep` of the same, both on every core;
  ray     sweep(engine="ray") of 2 000 draws on a two-node fake cluster of 1 CPU each
          (ray.cluster_utils.Cluster, started once, not timed), against `puma-sim sweep`.

Run it from the repository's root, with the package installed (tools/python_tests.sh makes
target/python-venv): target/python-venv/bin/python python/bench/bench.py loop sweep ray.
Ray takes the machine's address: run `ray` inside a loopback-only network namespace, e.g.
  ip netns add b; ip netns exec b ip link set lo up; ip netns exec b target/python-venv/bin/python python/bench/bench.py ray
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import puma_afc as pa

REPO = Path(__file__).resolve().parents[2]
SIM = REPO / "target" / "release" / "puma-sim"


def spread(values):
    return f"median {statistics.median(values):.3f} [{min(values):.3f}, {max(values):.3f}]"


def python_loop(sc):
    plant, ctrl = pa.Plant(sc), pa.Controller(sc)
    state = plant.state()
    started = time.perf_counter()
    for _ in range(10_000):
        state = plant.tick(ctrl.step(state))
    return time.perf_counter() - started


def rust_loop(sc):
    started = time.perf_counter()
    pa._core.simulate(sc, None)
    return time.perf_counter() - started


def puma_sim_sweep(trials):
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        subprocess.run([str(SIM), "sweep", "D", "--trials", str(trials), "--seed", "1", "--out", out],
                       check=True, capture_output=True)
        took = time.perf_counter() - started
        return took, json.loads((Path(out) / "sweep.json").read_text())["trial"]


def bench_loop(rounds):
    sc = pa.Scenario("D")
    python_loop(sc), rust_loop(sc)  # warm-up
    py, rs = [], []
    for _ in range(rounds):
        py.append(python_loop(sc))
        rs.append(rust_loop(sc))
    overhead = [(p - r) / 10_000 * 1e6 for p, r in zip(py, rs)]
    print(f"loop over D (10 000 periods): Python loop {spread(py)} s, Rust loop {spread(rs)} s; "
          f"overhead per period {spread(overhead)} us ({rounds} interleaved rounds)")


def bench_sweep(rounds, trials, engine):
    py, rs, equal = [], [], True
    for _ in range(rounds):
        took, expected = puma_sim_sweep(trials)
        rs.append(took)
        started = time.perf_counter()
        got = pa.sweep("D", trials=trials, seed=1, summary=True, progress=False, engine=engine)
        py.append(time.perf_counter() - started)
        equal &= json.dumps(got["trial"]) == json.dumps(expected)
    ratio = [p / r for p, r in zip(py, rs)]
    print(f"sweep of {trials} draws, engine {engine}: Python {spread(py)} s, puma-sim sweep {spread(rs)} s, "
          f"ratio {spread(ratio)}; trials equal in every round: {equal} ({rounds} interleaved rounds)")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("what", nargs="+", choices=["loop", "sweep", "ray"])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--trials", type=int, default=2000)
    a = p.parse_args()
    if not SIM.exists():
        sys.exit(f"{SIM}: build it first (cargo build --release -p sim)")
    print(f"python {sys.version.split()[0]}, puma_afc {pa.__version__}, numpy {np.__version__}")
    for what in a.what:
        if what == "loop":
            bench_loop(a.rounds)
        elif what == "sweep":
            bench_sweep(a.rounds, a.trials, "local")
        else:
            import ray
            from ray.cluster_utils import Cluster

            cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
            cluster.add_node(num_cpus=1)
            ray.init(address=cluster.address)
            cluster.wait_for_nodes()
            bench_sweep(a.rounds, a.trials, "ray")
            ray.shutdown()
            cluster.shutdown()


if __name__ == "__main__":
    main()
