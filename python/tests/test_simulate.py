"""simulate() is `puma-sim run`: the same summary and the same trace, to the bit."""

import numpy as np
import pandas as pd
import pytest

import puma_afc as pa
from conftest import read_json

TIMING = {"wall_time_s", "realtime_factor"}


def without_timing(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in TIMING}


def test_simulate_equals_puma_sim_run_to_the_bit(sim_run):
    run = pa.simulate("D")
    expected = pa.read_trace(sim_run / "trace.csv")
    assert run.columns == list(expected.columns)
    assert run.data.shape == expected.shape == (10_000, len(run.columns))
    # Bit for bit: the same float64 patterns (NaN where the CSV has NaN).
    np.testing.assert_array_equal(run.data.view(np.uint64), expected.to_numpy(np.float64).view(np.uint64))
    assert without_timing(run.summary) == without_timing(read_json(sim_run / "summary.json"))
    # The paper's claim D, as the summary states it: sub-millimetre steady error.
    assert run.summary["stable"] and run.summary["task_error_m"]["steady_max"] < 1e-4


def test_columns_are_views_and_the_frame_has_them(tmp_path):
    run = pa.simulate("D", duration=0.5)
    assert len(run.data) == 500
    assert np.shares_memory(run.trace["t_s"], run.data)
    frame = run.to_pandas()
    assert list(frame.columns) == run.columns and frame["t_s"].iloc[-1] == pytest.approx(0.499)
    run.write(tmp_path / "out")
    back = pa.read_run(tmp_path / "out")
    np.testing.assert_array_equal(back.trace.to_numpy(np.float64), run.data)
    assert without_timing(back.summary) == without_timing(run.summary)
    figures = run.figures(tmp_path / "figs")
    assert figures and all(p.suffix == ".png" and p.stat().st_size > 1000 for p in figures)


def test_overrides_take_python_values():
    base = pa.simulate("D", duration=0.3)
    changed = pa.simulate("D", duration=0.3, set={"controller.gamma": 5.0, "controller.adapt": [True, False, True]})
    assert changed.summary["gamma"] == 5.0
    assert changed.summary["overrides"] == ["controller.gamma=5.0", "controller.adapt=[true, false, true]"]
    assert not np.array_equal(base.trace["command1"], changed.trace["command1"])


def test_every_builtin_scenario_runs():
    names = pa.builtin_scenarios()
    assert {"A", "B", "C", "D", "E", "D-torque"} <= set(names)
    for name in names:
        run = pa.simulate(name, duration=0.2)
        assert len(run.data) == 200, name
