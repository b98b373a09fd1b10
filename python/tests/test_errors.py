"""Bad input raises a Python exception naming the problem; nothing panics or runs on."""

import math

import numpy as np
import pytest

import puma_afc as pa


def test_an_unknown_key_is_named():
    with pytest.raises(pa.ScenarioError, match="controller.gama"):
        pa.Scenario("D", set={"controller.gama": 30})


def test_an_out_of_range_gain_is_named():
    with pytest.raises(pa.ScenarioError, match="gamma"):
        pa.simulate("D", set={"controller.gamma": -1.0})


def test_nan_in_an_override_is_refused():
    with pytest.raises(pa.ScenarioError, match="not a finite number"):
        pa.Scenario("D", set={"controller.gamma": math.nan})


def test_an_unknown_scenario_is_named():
    with pytest.raises(pa.ScenarioError, match="no-such-scenario.toml"):
        pa.Scenario("no-such-scenario.toml")


def test_a_bad_duration_or_range_is_refused():
    with pytest.raises(ValueError, match="duration 0"):
        pa.simulate("D", duration=0.0)
    with pytest.raises(ValueError, match="factor_range"):
        pa.sweep("D", trials=2, factor_range=(1.5, 0.5), progress=False)
    with pytest.raises(ValueError, match="shard 4/3"):
        pa.sweep("D", trials=6, shard="4/3", progress=False)


def test_effort_of_the_wrong_shape_or_nan():
    plant = pa.Plant("D")
    with pytest.raises(ValueError, match="effort: expected 3 values, got 2"):
        plant.tick(np.zeros(2))
    before = plant.state()
    with pytest.raises(pa.SimulationError, match="non-finite effort on joint 1: NaN"):
        plant.tick([math.nan, 0.0, 0.0])
    assert plant.state().time_s == before.time_s and plant.ticks == 0, "the plant did not move on"


def test_a_nan_state_is_held_by_the_controller():
    ctrl = pa.Controller("D")
    state = pa.Plant("D").state()
    ctrl.step(state)
    out = ctrl.step(state, reference=([math.nan] * 3, [0.0] * 3), dt_s=0.001)
    assert np.all(np.isfinite(out))
    assert ctrl.last_output()["flags"] & 1, "NON_FINITE_INPUT flagged"


def test_a_foreign_snapshot_is_refused():
    ctrl = pa.Controller("D")
    with pytest.raises(ValueError, match="not a snapshot"):
        ctrl.restore({"version": 2})
    snap = ctrl.snapshot()
    snap["version"] = 99
    with pytest.raises(ValueError):
        ctrl.restore(snap)
