"""The adaptive fuzzy controller of the PUMA 560, from Python.

The computations are the Rust core's (the same code as ``puma-sim`` and the real-time trio);
this package hands numpy arrays and pandas frames in and out.

    >>> import puma_afc as pa
    >>> run = pa.simulate("D", duration=2.0)
    >>> run.summary["task_error_m"]["steady_max"]          # metres
    >>> run.to_pandas()[["t_s", "x_true_m", "ref_x_m"]]

A loop of your own, equal to ``puma-sim run D`` to the bit:

    >>> sc = pa.Scenario("D")
    >>> plant, ctrl = pa.Plant(sc), pa.Controller(sc)
    >>> state = plant.state()
    >>> for _ in range(10_000):
    ...     state = plant.tick(ctrl.step(state))
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from . import _core
from ._core import (
    Controller,
    Plant,
    ScenarioError,
    SimulationError,
    State,
    builtin_scenarios,
)

__all__ = [
    "Scenario",
    "Controller",
    "Plant",
    "State",
    "Run",
    "ScenarioError",
    "SimulationError",
    "simulate",
    "sweep",
    "merge_shards",
    "read_run",
    "read_trace",
    "builtin_scenarios",
    "DEFAULT_FACTOR_RANGE",
]

__version__ = _core.version()

#: The range the DH factors are drawn from by default: 50 % either way, the paper's uncertainty.
DEFAULT_FACTOR_RANGE = (0.5, 1.5)

Overrides = Union[Mapping[str, Any], Iterable[str], None]


def _toml_value(key: str, value: Any) -> str:
    """A Python value as the TOML of a scenario key's value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            raise ScenarioError(f"{key} = {value}: not a finite number")
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string is a JSON string
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(key, v) for v in value) + "]"
    raise ScenarioError(f"{key} = {value!r}: a {type(value).__name__} is not a scenario value")


def _overrides(set: Overrides) -> list:
    """``{"controller.gamma": 30}`` or ``["controller.gamma=30"]`` as ``KEY=VALUE`` strings."""
    if set is None:
        return []
    if isinstance(set, Mapping):
        return [f"{k}={_toml_value(k, v)}" for k, v in set.items()]
    if isinstance(set, str):
        return [set]
    return [str(s) for s in set]


def Scenario(scenario: Union[str, os.PathLike, "_core.Scenario"] = "D", set: Overrides = None) -> _core.Scenario:
    """A scenario: a built-in one (``A``, ``B``, ``C``, ``D``, ``E``, ``D-torque``) or a TOML
    file, with overrides (``set={"controller.gamma": 30}``), validated as ``puma-sim``
    validates it: a bad key or value raises ScenarioError naming it."""
    if isinstance(scenario, _core.Scenario):
        extra = _overrides(set)
        if not extra:
            return scenario
        return _core.Scenario.from_text(scenario.text, scenario.overrides + extra, scenario.source)
    return _core.Scenario(os.fspath(scenario), _overrides(set))


class Run:
    """A finished run: ``summary`` (summary.json as a dict), ``trace`` (trace.csv's columns as
    numpy arrays), ``to_pandas()``, ``write(dir)`` and ``figures(dir)``."""

    def __init__(self, result: "_core.RunResult", scenario: "_core.Scenario"):
        self._result = result
        self.scenario = scenario
        self.summary: dict = json.loads(result.summary_json())
        self.columns: list = result.columns()
        #: The trace, one row a period, one column a name of ``columns``.
        self.data: np.ndarray = result.data()
        #: Each column by its name (views of ``data``, not copies).
        self.trace: dict = {name: self.data[:, i] for i, name in enumerate(self.columns)}

    def to_pandas(self):
        """The trace as a DataFrame, one row a period (columns as in trace.csv)."""
        import pandas as pd

        return pd.DataFrame(self.data, columns=self.columns)

    def write(self, out: Union[str, os.PathLike]) -> Path:
        """Writes summary.json and trace.csv into ``out``, as ``puma-sim run`` does."""
        self._result.write(os.fspath(out))
        return Path(out)

    def figures(self, out: Union[str, os.PathLike]) -> list:
        """Draws ``puma-sim run``'s figures (PNG) into ``out``; returns their paths."""
        return [Path(p) for p in self._result.figures(os.fspath(out))]

    def __repr__(self) -> str:
        return f"Run({self.scenario.name}, {len(self.data)} periods, stable={self.summary.get('stable')})"


def simulate(scenario: Union[str, os.PathLike, "_core.Scenario"] = "D", duration: Optional[float] = None,
             set: Overrides = None) -> Run:
    """Runs a scenario as ``puma-sim run`` does (the same code; the same summary and trace to
    the bit), without holding the GIL. ``duration`` (s) replaces the scenario's."""
    sc = Scenario(scenario, set)
    return Run(_core.simulate(sc, duration), sc)


class _Progress:
    """A progress bar in a terminal and in Jupyter (tqdm.auto), the caller's own callback
    (called with the trials done), or nothing."""

    def __init__(self, total: int, show: Union[bool, Callable[[int], Any]], description: str):
        self.bar, self.callback = None, None
        if callable(show):
            self.callback = show
        elif show:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc=description, unit="trial")

    def __call__(self, done: int) -> None:
        if self.callback is not None:
            self.callback(done)
        if self.bar is not None:
            self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _trials_frame(trials: Sequence[dict]):
    """sweep.json's ``trial`` list as a DataFrame, one row a trial, nested fields flattened
    (``steering.gain_margin``, ``estimation.factors_final``...)."""
    import pandas as pd

    frame = pd.json_normalize(list(trials))
    return frame.set_index("index", drop=False)


def sweep(scenario: Union[str, os.PathLike, "_core.Scenario"] = "D", trials: int = 100, seed: int = 1,
          factor_range: Sequence[float] = DEFAULT_FACTOR_RANGE, set: Overrides = None,
          shard: Optional[str] = None, progress: Union[bool, Callable[[int], Any], None] = None,
          summary: bool = False,
          engine: str = "local", batch: Optional[int] = None):
    """Monte Carlo over the controller's DH factors, as ``puma-sim sweep`` does: the same draws
    (seeded) and the same trials, returned as a DataFrame (``summary=True``: the sweep.json
    dict instead, rates and all).

    ``shard="I/N"`` runs only shard I of N (``merge_shards`` joins them). ``progress`` shows a
    bar (default: when on a terminal or in Jupyter), or, a callable, is called with the
    trials done as they finish. With ``engine="local"`` the trials run on
    every core, without the GIL, and Ctrl-C stops the wait; with ``engine="ray"`` they run as
    Ray tasks of ``batch`` trials each on the cluster this process is connected to
    (``ray.init(address=...)`` first; without it Ray starts a local one), the same trials to
    the bit (``puma_afc.ray_engine``)."""
    sc = Scenario(scenario, set)
    low, high = (float(x) for x in factor_range)
    start, end = 0, trials
    if shard is not None:
        index, _, count = str(shard).partition("/")
        try:
            index, count = int(index), int(count)
        except ValueError:
            raise ValueError(f"shard {shard}: expected I/N, e.g. 2/3") from None
        if not 1 <= index <= count:
            raise ValueError(f"shard {shard}: I must be between 1 and N")
        if count > trials:
            raise ValueError(f"shard {shard}: more shards than the {trials} trials")
        start, end = (index - 1) * trials // count, index * trials // count
    if not (0 < low < high <= 10):
        raise ValueError(f"factor_range ({low}, {high}): expected 0 < low < high <= 10")
    if trials < 1:
        raise ValueError(f"trials {trials}: expected at least 1")
    show = _interactive() if progress is None else progress
    if engine == "ray":
        if shard is not None:
            raise ValueError("shard with engine='ray': Ray spreads the whole sweep itself")
        from . import ray_engine

        result = ray_engine.sweep(sc, trials, seed, (low, high), batch=batch, progress=show)
        return result if summary else _trials_frame(result["trial"])
    if engine != "local":
        raise ValueError(f"engine {engine!r}: expected 'local' or 'ray'")
    bar = _Progress(end - start, show, f"sweep {sc.name}")
    try:
        result = json.loads(_core.sweep_range(sc, trials, seed, (low, high), start, end, bar))
    finally:
        bar.close()
    if shard is not None:
        result["shard"] = {"index": index, "count": count}
    return result if summary else _trials_frame(result["trial"])


def merge_shards(shards: Iterable[Union[str, os.PathLike, dict]], summary: bool = True):
    """Joins shards (their folders, sweep.json files, or their dicts) into the whole sweep, as
    ``puma-sim merge`` does: the same trials to the bit. Returns the sweep.json dict, or the
    trials' DataFrame (``summary=False``)."""
    texts = []
    for i, s in enumerate(shards):
        if isinstance(s, dict):
            texts.append((f"shard {i + 1}", json.dumps(s)))
            continue
        path = Path(s)
        if path.is_dir():
            path = path / "sweep.json"
        texts.append((str(path), path.read_text()))
    merged = json.loads(_core.merge_shards(texts))
    return merged if summary else _trials_frame(merged["trial"])


def _interactive() -> bool:
    import sys

    try:
        from IPython import get_ipython  # type: ignore

        if get_ipython() is not None:
            return True
    except ImportError:
        pass
    return sys.stderr.isatty()


class RunFolder:
    """A run's folder, as ``read_run`` loads it: ``summary`` (dict), ``trace`` (DataFrame, or
    None), ``channels`` (the MCAP recording's messages per topic, a DataFrame each; empty if
    none), and ``path``."""

    def __init__(self, path: Path, summary: dict, trace, channels: dict):
        self.path, self.summary, self.trace, self.channels = path, summary, trace, channels

    def __repr__(self) -> str:
        rows = None if self.trace is None else len(self.trace)
        return f"RunFolder({str(self.path)!r}, trace rows={rows}, channels={sorted(self.channels)})"


def read_trace(path: Union[str, os.PathLike]):
    """trace.csv as a DataFrame, every number read back to the bit (the file holds Rust's
    shortest round-trip form)."""
    import pandas as pd

    major = int(pd.__version__.split(".")[0])
    # pandas 3 parses exactly by default and deprecates the option; older ones need it.
    return pd.read_csv(path) if major >= 3 else pd.read_csv(path, float_precision="round_trip")


def read_run(path: Union[str, os.PathLike], channels: bool = True) -> RunFolder:
    """Loads a trio's or the simulator's output folder: summary.json, trace.csv (numbers read
    back to the bit), and, if there is one and ``channels``, the MCAP recording (each topic's
    JSON messages as a DataFrame; needs the ``mcap`` package)."""
    path = Path(path)
    summary_path = path / "summary.json"
    if not summary_path.is_file():
        raise FileNotFoundError(f"{summary_path}: no summary.json (not a run's folder)")
    summary = json.loads(summary_path.read_text())
    trace_path = path / "trace.csv"
    trace = read_trace(trace_path) if trace_path.is_file() else None
    topics: dict = {}
    recordings = sorted(path.glob("*.mcap"))
    if channels and recordings:
        topics = _read_mcap(recordings)
    return RunFolder(path, summary, trace, topics)


def _read_mcap(files: Sequence[Path]) -> dict:
    import pandas as pd
    from mcap.reader import make_reader

    rows: dict = {}
    for f in files:
        with open(f, "rb") as stream:
            for schema, channel, message in make_reader(stream).iter_messages():
                if channel.message_encoding != "json":
                    continue
                record = json.loads(message.data)
                if isinstance(record, dict):
                    record = {"log_time_ns": message.log_time, **record}
                    rows.setdefault(channel.topic, []).append(record)
    return {topic: pd.json_normalize(r) for topic, r in rows.items()}
