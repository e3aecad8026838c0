"""Batched evaluation on fixed held-out seeds.

One env per episode, all stepped in lockstep, so each control step costs **one** batched policy
forward over every eval episode rather than one forward per episode. The envs are built once and
reused at every evaluation of a run (building a MuJoCo model is the expensive part).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np


@dataclass
class EvalResult:
    final_dist: np.ndarray  # (N,) fingertip-to-target distance at each episode's last step
    returns: np.ndarray  # (N,)
    success_radius: float

    @property
    def mean_dist(self) -> float:
        return float(self.final_dist.mean())

    @property
    def successes(self) -> int:
        return int((self.final_dist < self.success_radius).sum())

    @property
    def n(self) -> int:
        return int(self.final_dist.size)

    @property
    def success_rate(self) -> float:
        return self.successes / self.n


class Evaluator:
    """Deterministic rollouts of a policy on the seeds given, pooled."""

    def __init__(self, env_id: str, seeds, success_radius: float = 0.05, **env_kwargs):
        self.seeds = [int(s) for s in seeds]
        if not self.seeds:
            raise ValueError("the evaluator needs at least one seed")
        self.success_radius = float(success_radius)
        self.envs = [
            gym.make(env_id, success_radius=success_radius, **env_kwargs) for _ in self.seeds
        ]

    def __call__(self, policy, deterministic: bool = True, on_step=None) -> EvalResult:
        obs = np.stack([e.reset(seed=s)[0] for e, s in zip(self.envs, self.seeds, strict=True)])
        n = len(self.envs)
        done = np.zeros(n, dtype=bool)
        returns = np.zeros(n)
        final = np.full(n, np.nan)
        while not done.all():
            actions = np.asarray(policy.act(obs, deterministic=deterministic), dtype=np.float32)
            if not np.isfinite(actions).all():
                raise FloatingPointError(
                    "the policy produced a non-finite action during evaluation"
                )
            for i in np.flatnonzero(~done):
                o, r, term, trunc, info = self.envs[i].step(actions[i])
                obs[i] = o
                returns[i] += r
                if term or trunc:
                    done[i] = True
                    final[i] = info["distance"]
            if on_step is not None:
                on_step(self.envs)
        return EvalResult(final, returns, self.success_radius)

    def close(self) -> None:
        for e in self.envs:
            e.close()
