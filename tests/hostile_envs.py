"""Small hostile gymnasium envs and specs (the issue's ``henv``), for the table-driven hostile
tests: each is the point-goal env of ``tests/thirdparty_env.py`` with one fault. They serve
``hilserl run --env tests.hostile_envs:NAME`` and ``hilserl grade --env ...`` from the repo
root; every spec is built lazily (a function), so importing this module registers nothing."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from hilserl.tasks.spec import Budgets, TaskSpec

HORIZON = 10
SMALL = Budgets(corr_episodes=2, prior_steps=20, hil_steps=40, scratch_steps=40,
                eval_interval=20, eval_episodes=2, learning_starts=10)  # fmt: skip


class PointEnv(gym.Env):
    """A point that moves towards a goal; ``info["metric"]`` is the distance to it."""

    metadata = {"render_modes": []}
    fault_step = 5  # the step from which the fault shows

    def __init__(self):
        self.observation_space = gym.spaces.Box(-2.0, 2.0, (4,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.pos, self.goal, self.t = np.zeros(2), np.zeros(2), 0

    def _obs(self):
        return np.concatenate([self.pos, self.goal - self.pos]).astype(np.float32)

    def _info(self):
        return {"metric": float(np.linalg.norm(self.goal - self.pos))}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = self.np_random.uniform(-0.5, 0.5, 2)
        self.goal = self.np_random.uniform(-0.5, 0.5, 2)
        self.t = 0
        return self._obs(), self._info()

    def step(self, action):
        self.t += 1
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.pos = np.clip(self.pos + 0.1 * a, -1.0, 1.0)
        info = self._info()
        return self._obs(), -info["metric"], False, False, info


class NanMetricEnv(PointEnv):
    """The metric is NaN from ``fault_step`` on: an episode's final metric is NaN."""

    def step(self, action):
        obs, r, term, trunc, info = super().step(action)
        if self.t >= self.fault_step:
            info["metric"] = float("nan")
        return obs, r, term, trunc, info


class NanObsEnv(PointEnv):
    def step(self, action):
        obs, r, term, trunc, info = super().step(action)
        return (obs * np.nan if self.t >= self.fault_step else obs), r, term, trunc, info


class WrongShapeEnv(PointEnv):
    """Observations of 5 numbers where the space says 4."""

    def _obs(self):
        return np.concatenate([super()._obs(), [0.0]]).astype(np.float32)


class StepRaisesEnv(PointEnv):
    def step(self, action):
        if self.t + 1 >= self.fault_step:
            raise RuntimeError("the simulator broke")
        return super().step(action)


class EndlessEnv(PointEnv):
    """Never terminates; registered with a time limit of 10**9 steps."""


def act(obs):
    return np.clip(np.asarray(obs[2:4]) / 0.1, -1.0, 1.0)


def expert():
    """The expert factory: straight at the goal."""
    return act


def _spec(cls, name: str, horizon: int = HORIZON) -> TaskSpec:
    return TaskSpec(
        name=f"hostile_{name}", env_id=f"hostile/{name}-v0", expert="tests.hostile_envs:expert",
        threshold=0.05, entry_point=f"tests.hostile_envs:{cls.__name__}",
        max_episode_steps=horizon, radius_kwarg=None, metric="metric", success=None,
        progress="metric", budgets=SMALL,
    )  # fmt: skip


def nan_metric():
    return _spec(NanMetricEnv, "NanMetric")


def nan_obs():
    return _spec(NanObsEnv, "NanObs")


def wrong_shape():
    return _spec(WrongShapeEnv, "WrongShape")


def step_raises():
    return _spec(StepRaisesEnv, "StepRaises")


def endless():
    return _spec(EndlessEnv, "Endless", horizon=10**9)


def fine():
    return _spec(PointEnv, "Fine")
