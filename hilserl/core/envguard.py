"""Envs the project does not ship, checked at every step: what they return is the env's fault,
named as such, in one line that gives the env, the episode (its seed) and the step.

``guarded(spec)`` is a third-party task whose envs come wrapped in ``EnvGuard``: a ``step`` that
raises, an observation of the wrong shape or non-finite, a non-finite reward or a non-finite
metric at an episode's end is an ``EnvError``, never a traceback from deep in a learner, nor a
NaN blamed on the policy. An env whose time limit exceeds ``episode_bound`` steps (default
``EPISODE_BOUND``) is refused before anything runs: its episodes could grow without bound.
The suite's own tasks are returned as they are (their envs are tested; their speed counts).
The guard only reads what passes through it, so it changes no number.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from hilserl.tasks.spec import TaskSpec

EPISODE_BOUND = 10_000  # steps: a third-party episode's longest, unless raised


class EnvError(ValueError):
    """A third-party env misbehaved: one line naming the env, the episode and the step."""


def first_line(e: BaseException) -> str:
    text = str(e).strip()
    return f"{type(e).__name__}: {text.splitlines()[0][:200]}" if text else type(e).__name__


class EnvGuard(gym.Wrapper):
    """Checks every reset and step of ``env`` (see the module docstring)."""

    def __init__(self, env: gym.Env, spec: TaskSpec):
        super().__init__(env)
        self.task, self.seed, self.t = spec, None, 0
        self.shape = tuple(env.observation_space.shape or ())

    def where(self) -> str:
        return f"env {self.task.env_id}, episode seed {self.seed}, step {self.t}"

    def _check_obs(self, obs) -> None:
        shape = np.shape(obs)
        if shape != self.shape:
            raise EnvError(f"{self.where()}: observation of shape {shape}, its space says "
                           f"{self.shape}")  # fmt: skip
        try:
            finite = bool(np.isfinite(np.asarray(obs, dtype=np.float64)).all())
        except (TypeError, ValueError):
            raise EnvError(f"{self.where()}: a non-numeric observation") from None
        if not finite:
            raise EnvError(f"{self.where()}: the env returned a non-finite observation")

    def reset(self, *, seed=None, options=None):
        self.seed, self.t = seed, 0
        # gymnasium's checker warns of what the checks below refuse: shown only if they pass
        with warnings.catch_warnings(record=True) as caught:
            try:
                obs, info = self.env.reset(seed=seed, options=options)
            except Exception as e:  # anyone's env: whatever it raised
                raise EnvError(f"{self.where()}: reset raised {first_line(e)}") from None
        self._check_obs(obs)
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return obs, info

    def step(self, action):
        try:
            obs, r, term, trunc, info = self.env.step(action)
        except EnvError:
            raise
        except Exception as e:
            raise EnvError(f"{self.where()}: step raised {first_line(e)}") from None
        self._check_obs(obs)
        if not np.isfinite(float(r)):
            raise EnvError(f"{self.where()}: the env returned reward {r}")
        if term or trunc:
            try:
                m = self.task.read_metric(info)
            except Exception as e:
                msg = f"{self.where()}: cannot read the metric ({first_line(e)})"
                raise EnvError(msg) from None
            if not np.isfinite(m):
                raise EnvError(f"{self.where()}: the env's final metric is {m}")
        self.t += 1
        return obs, r, term, trunc, info


@dataclass(frozen=True)
class GuardedSpec(TaskSpec):
    """A third-party task whose envs are checked (``EnvGuard``) and whose episodes are bounded."""

    episode_bound: int = EPISODE_BOUND

    def make_env(self, success_radius: float | None = None, **extra) -> gym.Env:
        env = super().make_env(success_radius, **extra)
        limit = env.spec.max_episode_steps if env.spec is not None else None
        if limit is None or limit > self.episode_bound:
            env.close()
            raise EnvError(
                f"env {self.env_id}: episodes of up to {limit or 'unbounded'} steps, over the "
                f"bound of {self.episode_bound:,} on a third-party episode; register a shorter "
                "max_episode_steps, or raise the bound (--episode-bound N)"
            )
        return EnvGuard(env, self)


def is_suite(spec: TaskSpec) -> bool:
    from hilserl.tasks import SUITE

    own = SUITE.get(spec.name)
    return own is not None and own.env_id == spec.env_id and type(spec) is TaskSpec


def guarded(spec: TaskSpec, episode_bound: int | None = None) -> TaskSpec:
    """``spec`` with its envs checked, unless it is one of the suite's tasks."""
    if episode_bound is not None and not 1 <= episode_bound <= 10**9:
        raise ValueError(f"--episode-bound must be in [1, 1000000000], got {episode_bound}")
    if isinstance(spec, GuardedSpec):
        return spec if episode_bound is None else spec.with_(episode_bound=episode_bound)
    if is_suite(spec):
        return spec
    values = {f.name: getattr(spec, f.name) for f in dataclasses.fields(TaskSpec)}
    return GuardedSpec(**values, episode_bound=episode_bound or EPISODE_BOUND)


def check_final_metric(spec: TaskSpec, value: float, seed, step: int) -> float:
    """A metric read at an episode's end, refused (naming its source) if it is not finite."""
    if not np.isfinite(value):
        raise EnvError(f"env {spec.env_id}, episode seed {seed}, step {step}: the env's final "
                       f"metric is {value}")  # fmt: skip
    return value


def offscreen_env(spec: TaskSpec, kwargs: dict) -> gym.Env:
    """The task's env made to render offscreen; one line if it cannot (a third-party env)."""
    try:
        return spec.make_env(None, **kwargs)
    except Exception as e:
        raise ValueError(f"{spec.env_id}: no offscreen render ({first_line(e)})") from None
