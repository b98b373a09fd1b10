"""A Python loop of Plant.tick and Controller.step is `puma-sim run`'s loop: equal to the bit."""

import numpy as np

import puma_afc as pa


def test_python_loop_over_d_equals_puma_sim_run_to_the_bit(sim_run):
    trace = pa.read_trace(sim_run / "trace.csv")
    sc = pa.Scenario("D")
    plant, ctrl = pa.Plant(sc), pa.Controller(sc)
    periods = round(sc.duration_s / sc.period_s)
    commands = np.empty((periods, 3))
    positions = np.empty((periods, 3))
    state = plant.state()
    for k in range(periods):
        positions[k] = state.x
        commands[k] = ctrl.step(state)
        state = plant.tick(commands[k])
    expected_u = trace[["command1", "command2", "command3"]].to_numpy()
    expected_x = trace[["x_true_m", "y_true_m", "z_true_m"]].to_numpy()
    np.testing.assert_array_equal(commands.view(np.uint64), expected_u.view(np.uint64))
    np.testing.assert_array_equal(positions.view(np.uint64), expected_x.view(np.uint64))
    # The rule centres after the last step are the trace's last row's.
    theta = trace[[f"theta{j}_{k}" for j in (1, 2, 3) for k in range(1, 10)]].to_numpy()[-1]
    np.testing.assert_array_equal(ctrl.theta.reshape(-1), theta)
    assert ctrl.cycles == periods


def test_an_explicit_reference_and_dt_are_those_of_the_scenario_by_default():
    sc = pa.Scenario("D")
    a, b = pa.Controller(sc), pa.Controller("D")
    plant = pa.Plant("D")
    state = plant.state()
    for _ in range(200):
        u = a.step(state)
        v = b.step(state, reference=sc.reference_at(state.time_s))
        assert np.array_equal(u, v)
        state = plant.tick(u)


def test_snapshot_restore_resumes_and_hold_stops_learning():
    plant = pa.Plant("D")
    ctrl = pa.Controller("D")
    state = plant.state()
    for _ in range(500):
        state = plant.tick(ctrl.step(state))
    snap = ctrl.snapshot()
    other = pa.Controller("D")
    other.restore(snap)
    np.testing.assert_array_equal(other.theta, ctrl.theta)
    held = ctrl.theta.copy()
    ctrl.hold = [True, True, True]
    for _ in range(200):
        state = plant.tick(ctrl.step(state))
    np.testing.assert_array_equal(ctrl.theta, held)
    ctrl.hold = [False, False, False]
    state = plant.tick(ctrl.step(state))
    assert not np.array_equal(ctrl.theta, held)
    out = ctrl.last_output()
    assert set(out) >= {"effort", "x_used", "task_error", "e", "edot", "factors", "flags"}


def test_brake_holds_the_arm():
    plant = pa.Plant("D")
    plant.brake([True, True, True])
    q0 = plant.state().q
    for _ in range(100):
        state = plant.tick([20.0, 20.0, 20.0])
    assert state.braked == [True, True, True]
    np.testing.assert_allclose(state.q, q0, atol=1e-9)
    assert plant.ticks == 100 and abs(plant.time_s - 0.1) < 1e-12
