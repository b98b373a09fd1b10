"""The Gymnasium environment: Gymnasium's own checker passes, and a zero action is D."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import puma_afc as pa
import puma_afc.env  # noqa: F401  (registers the environment)

TIMING = {"wall_time_s", "realtime_factor"}


def test_check_env_passes():
    env = gym.make(pa.env.ENV_ID, scenario="D", duration=0.5)
    check_env(env.unwrapped)


def test_a_zero_action_is_d_to_the_bit():
    env = pa.env.PumaAfcEnv("D")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (18,) and env.action_space.shape == (3,)
    rewards, done = [], False
    while not done:
        obs, reward, terminated, truncated, info = env.step(np.zeros(3))
        rewards.append(reward)
        done = terminated or truncated
    assert truncated and not terminated and len(rewards) == 10_000
    expected = pa.simulate("D").summary
    assert {k: v for k, v in info["summary"].items() if k not in TIMING} == {
        k: v for k, v in expected.items() if k not in TIMING
    }
    # The reward is minus the true task error in mm: at the end, D's sub-millimetre error.
    assert -rewards[-1] < 0.1


def test_a_residual_changes_the_run_and_bad_actions_are_refused():
    env = pa.env.PumaAfcEnv("D", duration=0.2)
    env.reset()
    zero = [env.step(np.zeros(3))[1] for _ in range(100)]
    env.reset()
    pushed = [env.step(np.array([0.1, 0.0, 0.0]))[1] for _ in range(100)]
    assert zero[0] == pushed[0] and zero[-1] != pushed[-1]
    with pytest.raises(ValueError, match="not finite"):
        env.step([math.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="expected 3 efforts"):
        env.step([0.0, 0.0])
