"""Batched evaluation on fixed held-out seeds.

One env per episode, all stepped in lockstep, so each control step costs **one** batched policy
forward over every eval episode rather than one forward per episode. The envs are built once and
reused at every evaluation of a run (building a MuJoCo model is the expensive part).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hilserl.core.envguard import EnvError, check_final_metric
from hilserl.tasks import TaskSpec, get


def begin_episode(policy) -> None:
    """Tell a policy with memory (a chunked ``TorchPolicy``) that a new episode starts."""
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset()


class EpisodeError(Exception):
    """Raised by a batched policy wrapper for one row of the batch (``row``: its index)."""

    def __init__(self, row: int, message: str):
        super().__init__(message)
        self.row = row


class PolicyError(ValueError):
    """A policy failed during evaluation: one line naming the episode (its seed) and step."""


@dataclass
class EvalResult:
    final_metric: np.ndarray  # (N,) the task's metric at each episode's last step
    returns: np.ndarray  # (N,)
    success_radius: float
    success: np.ndarray | None = None  # (N,) bool, the task's success; None: metric < radius

    @property
    def mean_metric(self) -> float:
        return float(self.final_metric.mean())

    @property
    def successes(self) -> int:
        if self.success is not None:
            return int(self.success.sum())
        return int((self.final_metric < self.success_radius).sum())

    @property
    def n(self) -> int:
        return int(self.final_metric.size)

    @property
    def success_rate(self) -> float:
        return self.successes / self.n


class Evaluator:
    """Deterministic rollouts of a policy on the seeds given, pooled."""

    def __init__(
        self, task: TaskSpec | str, seeds, success_radius: float | None = None, stop=None,
        **env_kwargs,
    ):  # fmt: skip
        self.spec = get(task)
        self.stop = stop  # called every step: raises to stop (a run's SIGINT/SIGTERM flag)
        self.seeds = [int(s) for s in seeds]
        if not self.seeds:
            raise ValueError("the evaluator needs at least one seed")
        radius = self.spec.success_radius if success_radius is None else success_radius
        self.success_radius = float(radius)
        self.envs = [self.spec.make_env(self.success_radius, **env_kwargs) for _ in self.seeds]

    def __call__(self, policy, deterministic: bool = True, on_step=None) -> EvalResult:
        obs = np.stack([e.reset(seed=s)[0] for e, s in zip(self.envs, self.seeds, strict=True)])
        begin_episode(policy)  # every episode starts at once: a chunked policy plans for all
        n = len(self.envs)
        done = np.zeros(n, dtype=bool)
        returns = np.zeros(n)
        final = np.full(n, np.nan)
        success = np.zeros(n, dtype=bool)
        act_shape = self.envs[0].action_space.shape
        step = 0
        while not done.all():
            actions = self._act(policy, obs, deterministic, step, act_shape)
            for i in np.flatnonzero(~done):
                o, r, term, trunc, info = self.envs[i].step(actions[i])
                obs[i] = o
                returns[i] += r
                if term or trunc:
                    done[i] = True
                    metric = self.spec.read_metric(info)
                    final[i] = check_final_metric(self.spec, metric, self.seeds[i], step)
                    success[i] = self.spec.read_success(info, self.success_radius)
            if on_step is not None:
                on_step(self.envs)
            if self.stop is not None:
                self.stop()
            step += 1
        return EvalResult(final, returns, self.success_radius, success)

    def _act(self, policy, obs, deterministic: bool, step: int, act_shape) -> np.ndarray:
        """The batch's actions, or a PolicyError naming the episode and step that failed."""
        where = f"at step {step}"
        try:
            actions = policy.act(obs, deterministic=deterministic)
        except EpisodeError as e:
            raise PolicyError(f"episode seed {self.seeds[e.row]}, {where}: {e}") from None
        except Exception as e:  # a policy of anyone's: report it, whatever it raised
            msg = str(e).splitlines()[0][:200] if str(e) else ""
            raise PolicyError(
                f"the policy raised {type(e).__name__} {where} (batched over the episodes): {msg}"
            ) from None
        try:
            actions = np.asarray(actions)
            if actions.dtype.kind == "c":  # float32 would keep the real part without a word
                raise PolicyError(f"the policy returned a complex-valued action {where}")
            with np.errstate(over="ignore", invalid="ignore"):  # beyond float32: inf, refused
                actions = actions.astype(np.float32, copy=False)
        except (TypeError, ValueError) as e:
            if isinstance(e, PolicyError):
                raise
            raise PolicyError(f"the policy returned a non-numeric action {where}") from None
        if actions.shape != (len(obs), *act_shape):  # every episode at once: name the first
            raise PolicyError(
                f"episode seed {self.seeds[0]} (and the others in lockstep), {where}: the policy "
                f"returned actions of shape {actions.shape}; expected {(len(obs), *act_shape)}"
            )
        bad = np.flatnonzero(~np.isfinite(actions).all(axis=1))
        if bad.size and not np.isfinite(obs[bad[0]]).all():  # it was given a NaN: not its fault
            raise EnvError(
                f"env {self.spec.env_id}, episode seed {self.seeds[bad[0]]}, {where}: the env "
                "returned a non-finite observation"
            )
        if bad.size:
            raise PolicyError(
                f"episode seed {self.seeds[bad[0]]}, {where}: the policy returned a non-finite "
                f"action {actions[bad[0]].tolist()}"
            )
        return actions

    def close(self) -> None:
        for e in self.envs:
            e.close()
