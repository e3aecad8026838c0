"""A tiny third-party gymnasium env for tests/test_api.py, importable by spawned workers as
``tests.thirdparty_env`` (the repository root is on ``sys.path``): a 2-D point mass that moves
towards a goal. Observation ``(pos, goal - pos)``, action a velocity in ``[-1, 1]^2``,
``info["metric"]`` the distance to the goal; registered by ``hilserl.api.make_task`` through its
``entry_point`` with a 30-step time limit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

ENV_ID = "thirdparty/PointGoal-v0"
ENTRY_POINT = "tests.thirdparty_env:PointGoalEnv"
HORIZON = 30
SPEED = 0.1  # distance moved per step at full action


class PointGoalEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self):
        self.observation_space = gym.spaces.Box(-2.0, 2.0, (4,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.pos = np.zeros(2)
        self.goal = np.zeros(2)

    def _obs(self) -> np.ndarray:
        return np.concatenate([self.pos, self.goal - self.pos]).astype(np.float32)

    def _info(self) -> dict:
        return {"metric": float(np.linalg.norm(self.goal - self.pos))}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = self.np_random.uniform(-0.5, 0.5, 2)
        self.goal = self.np_random.uniform(-0.5, 0.5, 2)
        return self._obs(), self._info()

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.pos = np.clip(self.pos + SPEED * a, -1.0, 1.0)
        info = self._info()
        return self._obs(), -info["metric"], False, False, info
