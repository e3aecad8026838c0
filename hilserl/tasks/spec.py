"""What a task is: one frozen ``TaskSpec`` holding every number and name that differs by task.

The pipeline (corrections, prior, online loop, evaluation, render, baseline, sweep, report) reads
a task only through its spec, so adding a task is writing a spec. Everything in a spec is plain
data or an import path (``"module:attr"``), so a spawned worker or a Ray task rebuilds the same
task from the string it was given, as gymnasium's ``entry_point`` strings allow.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np


@dataclass(frozen=True)
class Budgets:
    """A task's default budgets; ``RunConfig`` fields left at ``None`` are filled from these."""

    corr_episodes: int = 60
    prior_steps: int = 5_000
    hil_steps: int = 5_000
    scratch_steps: int = 10_000
    eval_interval: int = 1_000
    eval_episodes: int = 30  # validation: the curve and the checkpoint choice
    test_episodes: int | None = None  # every reported success rate (None: eval_episodes)
    learning_starts: int = 1_000


@dataclass(frozen=True)
class TaskSpec:
    """One task of the suite, or a third-party gymnasium env put through the harness.

    ``metric`` is graded at each episode's last step (lower is better): an ``info`` key, or an
    import path / callable ``f(info) -> float``. ``success`` is an ``info`` key, or ``None`` for
    ``metric < success_radius``. ``progress`` is what the intervener watches for a stall (lower is
    better; same forms as ``metric``). ``expert`` is an import path or callable returning either a
    policy (an object with ``act(obs)``) or a plain ``act(obs) -> action`` callable.
    """

    name: str
    env_id: str
    expert: str | Callable
    threshold: float  # samples-to-threshold: eval mean final metric below this
    entry_point: str | None = None  # None: the id is registered elsewhere (third-party)
    max_episode_steps: int | None = None
    kwargs: Mapping[str, Any] = field(default_factory=dict)  # env constructor arguments
    success_radius: float = 0.05
    radius_kwarg: str | None = "success_radius"  # env argument that takes the radius, if any
    metric: str | Callable = "distance"
    success: str | None = "is_success"
    progress: str | Callable = "distance"
    obs_scale: tuple[float, ...] | None = None
    budgets: Budgets = field(default_factory=Budgets)
    # the task's recommended setting: typed overrides of the run config's learner fields (those
    # with a reference value), e.g. {"utd": 2, "layer_norm": True}; fields given still win
    recommended: Mapping[str, Any] = field(default_factory=dict)
    # the preset a plain `hilserl run --env <task>` (or hilserl.api.run) uses: "reference" (the
    # reference chapter's setting) or "recommended" (the overrides above)
    default_preset: str = "reference"
    calibration: Mapping[str, float] = field(default_factory=dict)  # documented, tested figures
    # env arguments per reward type (`hilserl run --reward dense|sparse`), applied over kwargs
    rewards: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    # the env argument that ends an episode on true success; --reward classifier sets it False
    # for the learner's env (the classifier's prediction ends episodes instead)
    success_termination: str | None = None
    description: str = ""
    # the checkpoint choice on validation (RunConfig.select): "metric" (lowest mean final metric)
    # or "success" (highest success rate, the metric breaking ties)
    select: str = "metric"
    # dm_control-style tags: one difficulty (easy, medium, hard), one reward (dense, sparse),
    # and "contact" where the task is won through contact with an object
    tags: tuple[str, ...] = ()

    def __post_init__(self):
        check_tags(self.name, self.tags)
        if not isinstance(self.recommended, Mapping):
            raise ValueError(
                f"task {self.name!r}: recommended must map run config fields to values, e.g. "
                f"{{'utd': 2}}, got {type(self.recommended).__name__}"
            )

    # ---- the env -----------------------------------------------------------------------------
    def env_kwargs(self, success_radius: float | None = None, **extra) -> dict:
        kw = dict(self.kwargs)
        if self.radius_kwarg is not None:
            kw[self.radius_kwarg] = (
                self.success_radius if success_radius is None else success_radius
            )
        return kw | extra

    def make_env(self, success_radius: float | None = None, **extra) -> gym.Env:
        """``gym.make`` of the task (TimeLimit included), registering it on first use."""
        self.register()
        return gym.make(self.env_id, **self.env_kwargs(success_radius, **extra))

    def register(self) -> None:
        if self.env_id in gym.registry:
            return
        if self.entry_point is None:
            raise ValueError(
                f"env id {self.env_id!r} is not registered and task {self.name!r} has no "
                "entry_point; import the package that registers it first"
            )
        # the spec's own arguments, so a bare gymnasium.make(env_id) is this task (the sparse
        # variant's id makes the sparse env), as make_env is
        gym.register(
            id=self.env_id, entry_point=self.entry_point, max_episode_steps=self.max_episode_steps,
            kwargs=self.env_kwargs(),
        )  # fmt: skip

    # ---- reading an episode ------------------------------------------------------------------
    def read_metric(self, info: Mapping) -> float:
        return _read(self.metric, info, "metric")

    def read_progress(self, info: Mapping) -> float:
        return _read(self.progress, info, "progress")

    def read_success(self, info: Mapping, success_radius: float | None = None) -> bool:
        if self.success is None:
            radius = self.success_radius if success_radius is None else success_radius
            return self.read_metric(info) < radius
        if self.success not in info:
            raise KeyError(f"task {self.name!r}: info has no success key {self.success!r}")
        return bool(info[self.success])

    def make_expert(self):
        """The task's expert as a policy with ``act(obs, deterministic=True)``."""
        made = resolve(self.expert)()
        return made if hasattr(made, "act") else CallablePolicy(made)

    def with_reward(self, reward: str) -> TaskSpec:
        """The task with reward type ``reward`` ("" or its own: unchanged). ``"classifier"`` (and
        its control ``"oracle"``) is evaluated on the ``"sparse"`` env, where true success ends
        an episode; the learner's env is another (``hilserl.experiment.learned_reward``)."""
        if not reward:
            return self
        kind = "sparse" if reward in ("classifier", "oracle") else reward
        if kind not in self.rewards:
            have = ", ".join(self.rewards) or "none"
            raise ValueError(
                f"task {self.name!r} has no {kind!r} reward (--reward {reward}); its reward "
                f"types: {have}"
            )
        return self.with_(kwargs=dict(self.kwargs) | dict(self.rewards[kind]))

    def with_(self, **changes) -> TaskSpec:
        return dataclasses.replace(self, **changes)


DIFFICULTIES = ("easy", "medium", "hard")
REWARD_TAGS = ("dense", "sparse")
OTHER_TAGS = ("contact",)


def check_tags(name: str, tags: tuple[str, ...]) -> None:
    """A task's tags: empty (a third-party spec), or one difficulty, one reward and extras."""
    if not tags:
        return
    unknown = [t for t in tags if t not in (*DIFFICULTIES, *REWARD_TAGS, *OTHER_TAGS)]
    if unknown:
        raise ValueError(f"task {name!r}: unknown tags {unknown}")
    for kind, vocab in (("difficulty", DIFFICULTIES), ("reward", REWARD_TAGS)):
        if sum(t in vocab for t in tags) != 1:
            raise ValueError(f"task {name!r}: tags need exactly one {kind} ({', '.join(vocab)})")


class CallablePolicy:
    """A plain ``act(obs) -> action`` function as a policy; batches are mapped row by row."""

    def __init__(self, fn: Callable):
        self.fn = fn

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim == 1:
            return np.asarray(self.fn(obs), dtype=np.float32)
        return np.stack([np.asarray(self.fn(o), dtype=np.float32) for o in obs])


def resolve(ref: str | Callable) -> Any:
    """An object from ``"package.module:attr"`` (or the object itself if it is not a string)."""
    return _resolve_path(ref) if isinstance(ref, str) else ref


@functools.lru_cache(maxsize=256)
def _resolve_path(ref: str) -> Any:
    module, sep, attr = ref.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"not an import path of the form 'module:attr': {ref!r}")
    try:
        obj: Any = importlib.import_module(module)
    except ImportError as e:
        raise ValueError(f"cannot import {module!r} (from {ref!r}): {e}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ValueError(f"{module!r} has no attribute {attr!r}") from None
    return obj


def _read(how: str | Callable, info: Mapping, what: str) -> float:
    if callable(how):
        return float(how(info))
    if ":" in how:
        return float(_resolve_path(how)(info))
    if how not in info:
        raise KeyError(f"info has no {what} key {how!r} (keys: {', '.join(sorted(info))})")
    return float(info[how])
