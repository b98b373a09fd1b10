"""Sweeps on Ray: the trials in batches of Ray tasks, over every node of a cluster.

Only plain data crosses a process boundary: the scenario's TOML text, its overrides and its
source's name, the seed, the range and a batch's trial indices go out; a batch's trials come
back as JSON text. Each task runs its batch with the Rust core on as many threads as Ray gave
it CPUs. A task lost with its worker or node is retried by Ray (``max_retries``); the trials
are gathered by batch, so a retried batch cannot appear twice, and the sweep's summary is made
only from every trial once (checked against the seed's draws).
"""

from __future__ import annotations

import json
import math
import time
from typing import Optional, Tuple

from . import _core


def _run_batch(text: str, overrides: list, source: str, trials: int, seed: int,
               factor_range: Tuple[float, float], start: int, end: int) -> str:
    """One batch, on a Ray worker: the trials start..end-1, as JSON text."""
    import ray

    cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1)
    scenario = _core.Scenario.from_text(text, overrides, source)
    summary = json.loads(_core.sweep_range(scenario, trials, seed, factor_range, start, end, None,
                                           max(1, int(cpus))))
    return json.dumps(summary["trial"])


def default_batch(trials: int, cpus: int) -> int:
    """Trials per task: about four tasks per CPU (so a lost node costs little, and the last
    tasks do not leave CPUs idle for long), at least 25 trials (a task then runs for a
    quarter of a second or more, against Ray's milliseconds of scheduling), at most 2 000."""
    return max(25, min(2000, math.ceil(trials / (4 * max(1, cpus)))))


def sweep(scenario: "_core.Scenario", trials: int, seed: int, factor_range: Tuple[float, float],
          batch: Optional[int] = None, progress=False, max_retries: int = 3) -> dict:
    """The sweep on the Ray cluster this process is connected to (``ray.init(address=...)``
    first; without it a local one is started): sweep.json's dict, as ``puma-sim sweep``
    writes it, the same trials to the bit."""
    import ray

    if not ray.is_initialized():
        ray.init()
    cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
    size = batch if batch is not None else default_batch(trials, cpus)
    if size < 1:
        raise ValueError(f"batch {size}: expected at least 1 trial per task")
    task = ray.remote(num_cpus=1, max_retries=max_retries)(_run_batch)
    started = time.perf_counter()
    pending = {}
    for start in range(0, trials, size):
        end = min(trials, start + size)
        ref = task.remote(scenario.text, scenario.overrides, scenario.source, trials, seed,
                          tuple(factor_range), start, end)
        pending[ref] = (start, end)
    from . import _Progress

    bar = _Progress(trials, progress, f"sweep {scenario.name} on Ray")
    done: dict = {}
    finished = 0
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                start, end = pending.pop(ref)
                done[start] = ray.get(ref)
                finished += end - start
                bar(finished)
    finally:
        bar.close()
    trial = [t for start in sorted(done) for t in json.loads(done[start])]
    wall_time_s = time.perf_counter() - started
    return json.loads(_core.summarise_trials(scenario, trials, seed, tuple(factor_range),
                                             json.dumps(trial), cpus, wall_time_s))
