"""A Gymnasium environment over the plant and the adaptive fuzzy controller.

The action is a residual effort added to the controller's command each period, per joint, as
a fraction in [-1, 1] of the drive's limit (``env.effort_limits``: V, or N m for torque
drives); a zero action is the paper's controller alone, and its episode is ``puma-sim run``'s
to the bit (``info["summary"]`` at the end equals simulate()'s). The observation is the
measured state and the next reference: ``[q (3), qd (3), x (3), xd (3), ref_pos (3),
ref_vel (3)]`` (rad, rad/s, m, m/s; the reference in joint angles for a joint-space
scenario), unbounded: an arm the law loses may leave any bound one would set. The reward of a period is minus its
true tracking error's norm, in millimetres in task space (milliradians in joint space). An
episode ends truncated at the scenario's duration, or terminated if the plant fails or a
limit trips (``info["failure"]`` says why).

    >>> import gymnasium as gym, puma_afc.env
    >>> env = gym.make("puma_afc/PumaAfc-v0", scenario="D")
"""

from __future__ import annotations

import json
from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import Scenario, _core

ENV_ID = "puma_afc/PumaAfc-v0"


class PumaAfcEnv(gym.Env):
    """The PUMA 560 under the adaptive fuzzy controller, with a residual action."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: Any = "D", set: Any = None, duration: Optional[float] = None):
        self.scenario = Scenario(scenario, set)
        self.duration = duration
        #: The drives' limits the action is a fraction of (V, or N m).
        self.effort_limits = np.asarray(self.scenario.effort_limits, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(18,), dtype=np.float64)
        self._scale = 1e3  # m -> mm, rad -> mrad
        self._episode: Optional[_core.Episode] = None

    def _observation(self) -> np.ndarray:
        s = self._episode.state()
        pos, vel, _ = self._episode.reference()
        return np.concatenate([s.q_measured, s.qd, s.x_measured, s.xd, pos, vel])

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        self._episode = _core.Episode(self.scenario, self.duration)
        return self._observation(), {"time_s": 0.0}

    def step(self, action):
        if self._episode is None:
            raise RuntimeError("step() before reset()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (3,):
            raise ValueError(f"action of shape {np.shape(action)}: expected 3 efforts")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action {a}: not finite")
        error = self._episode.step(np.clip(a, -1.0, 1.0) * self.effort_limits)
        failure = self._episode.failure
        done, total = self._episode.periods
        if error is None:  # stepped past the end: nothing happens
            return self._observation(), 0.0, failure is not None, failure is None, {"time_s": None}
        reward = -float(np.linalg.norm(error)) * self._scale
        terminated = failure is not None
        truncated = not terminated and done >= total
        info = {"error": error, "periods": done}
        if terminated or truncated:
            info["failure"] = failure
            observation = self._observation()
            info["summary"] = json.loads(self._episode.summary_json())
            self._episode = None
            return observation, reward, terminated, truncated, info
        return self._observation(), reward, terminated, truncated, info


gym.register(id=ENV_ID, entry_point="puma_afc.env:PumaAfcEnv")
