"""The Python API: the whole pipeline on a gymnasium env the project does not ship::

    from hilserl.api import make_task, run

    def expert(obs): ...  # act(obs) -> action in [-1, 1]; at module level, so that it pickles
    task = make_task("MyEnv-v0", expert, metric="metric", threshold=0.02)  # info["metric"]
    metrics = run(task, out="runs/myenv", seed=0, smoke=True)  # flags: RunConfig's fields

``make_task`` checks env, expert and metric on one real step and raises one ``ValueError`` line
for what is wrong. A module-level ``SPEC = make_task(...)`` also serves the CLI, ``hilserl run
--env mymodule:SPEC``. A worked example on gymnasium's Reacher-v5: ``docs/third_party.md``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hilserl.tasks.spec import Budgets, TaskSpec, resolve

__all__ = ["Budgets", "TaskSpec", "make_task", "run", "run_config"]


class _Expert:
    """A factory of a fixed ``act(obs)`` or policy (or its path); pickles if what it holds does."""

    def __init__(self, ref: str | Callable | Any):
        self.ref = ref

    def __call__(self):
        return resolve(self.ref)


def _as_factory(expert: str | Callable | Any) -> str | Callable:
    """The spec's ``expert`` (a zero-argument factory) from what the user gave."""
    obj = resolve(expert)
    if hasattr(obj, "act") and not inspect.isclass(obj):
        return _Expert(expert)  # a policy object
    if not callable(obj):
        raise ValueError(f"expert must be act(obs) -> action, a policy factory or a path: {obj!r}")
    try:
        params = inspect.signature(obj).parameters.values()
    except (TypeError, ValueError):  # a builtin: take it as act(obs)
        return _Expert(expert)
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    required = [p for p in params if p.kind in kinds and p.default is inspect.Parameter.empty]
    return _Expert(expert) if required else expert  # act(obs) takes the obs; a factory nothing


def make_task(
    env_id: str, expert: str | Callable, *, metric: str | Callable, threshold: float,
    success: str | None = None, success_radius: float = 0.05,
    progress: str | Callable | None = None, obs_scale: tuple[float, ...] | None = None,
    budgets: Budgets | Mapping[str, int] | None = None, kwargs: Mapping[str, Any] | None = None,
    name: str | None = None, entry_point: str | None = None, max_episode_steps: int | None = None,
) -> TaskSpec:  # fmt: skip
    """A ``TaskSpec`` for a third-party env, checked on one real step (``ValueError`` if not).

    ``expert``: ``act(obs) -> action``, a zero-argument policy factory, or the ``"module:attr"``
    path of either. ``metric``: info key, import path or ``f(info) -> float`` of the graded
    distance (lower is better, read at an episode's last step); ``success``: an info key, or
    ``None`` for ``metric < success_radius``; ``progress`` (default ``metric``): what live
    interventions watch. ``entry_point``/``max_episode_steps`` register an unregistered id.
    """
    if env_id not in gym.registry and entry_point is None:
        raise ValueError(
            f"env id {env_id!r} is not registered: import the package that registers it, or "
            "pass entry_point='module:EnvClass' (and max_episode_steps)"
        )
    for what, v in (("threshold", threshold), ("success_radius", success_radius)):
        if not (v > 0 and np.isfinite(v)):
            raise ValueError(f"{what} must be a finite number > 0, got {v}")
    spec = TaskSpec(
        name=name or env_id, env_id=env_id, expert=_as_factory(expert), threshold=float(threshold),
        entry_point=entry_point, max_episode_steps=max_episode_steps, kwargs=dict(kwargs or {}),
        success_radius=float(success_radius), radius_kwarg=None,  # the env takes no radius
        metric=metric, success=success, progress=metric if progress is None else progress,
        obs_scale=None if obs_scale is None else tuple(float(s) for s in obs_scale),
        budgets=Budgets(**budgets) if isinstance(budgets, Mapping) else budgets or Budgets(),
        description=f"third-party env {env_id} (hilserl.api.make_task)",
    )  # fmt: skip
    fresh = env_id not in gym.registry  # so make_env registers it: undone if the checks fail
    try:
        _check(spec)
    except Exception:
        if fresh:
            gym.registry.pop(env_id, None)
        raise
    return spec


def _check(spec: TaskSpec) -> None:
    try:
        env = spec.make_env()
    except Exception as e:  # a bad entry point or kwargs, a missing dependency
        raise ValueError(f"gym.make({spec.env_id!r}) failed: {type(e).__name__}: {e}") from None
    try:
        _check_env(spec, env)
    finally:
        env.close()


def _check_env(spec: TaskSpec, env: gym.Env) -> None:
    """Spaces and time limit, then one reset and one expert step: expert, metric, success."""
    obs_space, act = env.observation_space, env.action_space
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise ValueError(f"{spec.env_id}: needs a flat Box observation space, got {obs_space}")
    if not (isinstance(act, gym.spaces.Box) and len(act.shape) == 1
            and np.all(act.low == -1) and np.all(act.high == 1)):  # fmt: skip
        raise ValueError(
            f"{spec.env_id}: needs a flat Box action space in [-1, 1], got {act}; wrap the env "
            "with gymnasium.wrappers.RescaleAction(env, -1.0, 1.0) and register that"
        )
    if env.spec is None or env.spec.max_episode_steps is None:
        raise ValueError(f"{spec.env_id}: episodes need a time limit; register max_episode_steps")
    obs, _ = env.reset(seed=0)
    _check_obs(spec, obs_space, obs, "reset")
    try:
        a = np.asarray(spec.make_expert().act(obs), dtype=np.float32)
    except Exception as e:
        raise ValueError(f"the expert failed on a reset obs: {type(e).__name__}: {e}") from None
    if a.shape != act.shape or not np.isfinite(a).all():
        raise ValueError(f"the expert's action {a.tolist()}: the env takes finite {act.shape}")
    obs, _, _, _, info = env.step(a)
    _check_obs(spec, obs_space, obs, "step")
    for what in ("metric", "progress", "success"):
        try:
            value = float(getattr(spec, f"read_{what}")(info))
        except Exception as e:
            msg = e.args[0] if isinstance(e, KeyError) and e.args else e
            raise ValueError(f"{spec.env_id}: cannot read the {what} from info: {msg}") from None
        if not np.isfinite(value):
            raise ValueError(f"{spec.env_id}: the {what} read from a step's info is {value}")


def _check_obs(spec: TaskSpec, space, obs, where: str) -> None:
    if np.shape(obs) != space.shape:
        raise ValueError(f"{spec.env_id}: {where} returned an observation of shape "
                         f"{np.shape(obs)}; its observation_space is {space.shape}")  # fmt: skip
    if not np.isfinite(np.asarray(obs, dtype=np.float64)).all():
        raise ValueError(f"{spec.env_id}: {where} returned a non-finite observation")


def run(task: TaskSpec | str, out: str | Path, seed: int = 0, config: str | None = None,
        episode_bound: int | None = None, **flags) -> dict:  # fmt: skip
    """The whole pipeline on ``task`` (a TaskSpec, or a suite task's name or id) into ``out``;
    the metrics. ``flags``: RunConfig's fields, over ``config`` (a TOML file, as ``hilserl run
    --config``). The settings resolve as the CLI's do (the task's preset included), so
    ``run("pusher_push", "runs/p")`` is the experiment ``hilserl run --env pusher_push`` runs.
    ``episode_bound``: a third-party env's longest episode (``hilserl.core.envguard``)."""
    from hilserl import tasks
    from hilserl.experiment import run as run_experiment

    cfg = run_config(task, out, seed, config, **flags)
    return run_experiment(cfg, task=tasks.get(task), episode_bound=episode_bound)


def run_config(task: TaskSpec | str, out: str | Path, seed: int = 0, config: str | None = None,
               **flags):  # fmt: skip
    """The ``RunConfig`` that ``run`` runs (unresolved: ``run`` resolves it as the CLI does)."""
    from hilserl import tasks
    from hilserl.config.presets import config_from

    spec = tasks.get(task)
    if unknown := sorted({"env_id", "out", "seed"} & set(flags)):
        raise ValueError(f"give {', '.join(unknown)} as run()'s own arguments, not as flags")
    env_id = task if isinstance(task, str) else spec.env_id  # as given, as --env keeps it
    return config_from(config, **flags, env_id=env_id, out=str(out), seed=seed)
