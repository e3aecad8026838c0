"""Corrections: full expert episodes on the task, one distinct reproducible seed each (or a
Minari dataset's episodes), in one schema that ``corrections.pt``, the replay and the Minari
import and export all use: per-step ``COLUMNS`` (float32, one row per transition) and per-episode
``EPISODE_KEYS``; with ``labels``, a per-step ``label`` (a success classifier's positives)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from hilserl.core.io import RunFileError
from hilserl.tasks import TaskSpec

COLUMNS = ("obs", "action", "reward", "next_obs", "terminated", "truncated")
EPISODE_KEYS = ("episode_return", "final_metric", "success", "seeds")
_RENAMED = {"final_dist": "final_metric"}  # the names corrections.pt files had before


def corrections_dict(cols: dict, returns, finals, wins, seeds) -> dict:
    """The schema from columns (each a list of per-step arrays) and per-episode lists."""
    out = {k: torch.as_tensor(np.asarray(cols[k]), dtype=torch.float32) for k in COLUMNS}
    out["episode_return"] = torch.tensor(returns, dtype=torch.float64)
    out["final_metric"] = torch.tensor(finals, dtype=torch.float64)
    out["success"] = torch.tensor(wins, dtype=torch.bool)
    out["seeds"] = torch.tensor(list(seeds), dtype=torch.int64)
    return out


def check_corrections(corr, path: Path) -> dict:
    """A loaded corrections.pt, in today's names: every column, one row count, finite values."""
    if not isinstance(corr, dict):
        raise RunFileError(f"{path} does not hold corrections")
    corr = {_RENAMED.get(k, k): v for k, v in corr.items()}
    missing = [k for k in (*COLUMNS, "episode_return", "final_metric") if k not in corr]
    if missing:
        raise RunFileError(f"{path} lacks {', '.join(missing)}; rerun with --force")
    rows = {int(corr[k].shape[0]) for k in COLUMNS}
    if len(rows) != 1 or not all(torch.isfinite(corr[k]).all() for k in COLUMNS):
        raise RunFileError(f"{path}: columns of different lengths or non-finite values")
    return corr


def collect_corrections(
    spec: TaskSpec, seeds, success_radius: float | None = None, labels: bool = False, stop=None
) -> dict:
    """Expert episodes, one seed each: ``(obs, action, reward, next_obs, terminated, truncated)``
    as float32 tensors, plus per-episode return, final metric and success; with ``labels``,
    ``label``: each step's success (of ``next_obs``), a success classifier's positives.
    ``stop()`` is called every step (it raises to stop: a run's SIGINT/SIGTERM)."""
    from hilserl.core.envguard import check_final_metric

    env = spec.make_env(success_radius)
    expert = spec.make_expert()
    cols: dict[str, list] = {k: [] for k in COLUMNS}
    returns, finals, wins, step_wins = [], [], [], []
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        ret, done, t = 0.0, False, -1
        while not done:
            t += 1
            a = np.asarray(expert.act(obs), dtype=np.float32)
            nxt, r, term, trunc, info = env.step(a)
            for k, v in zip(cols, (obs, a, r, nxt, term, trunc), strict=True):
                cols[k].append(v)
            ret += r
            if labels:
                step_wins.append(spec.read_success(info, success_radius))
            obs, done = nxt, term or trunc
            if stop is not None:
                stop()
        returns.append(ret)
        finals.append(check_final_metric(spec, spec.read_metric(info), s, t))
        wins.append(spec.read_success(info, success_radius))
    env.close()
    out = corrections_dict(cols, returns, finals, wins, seeds)
    if labels:
        out["label"] = torch.tensor(step_wins, dtype=torch.bool)
    return out


def corrections_for(cfg, spec: TaskSpec, seeds, stop=None) -> dict:
    """The task expert's episodes on the correction seeds, or a Minari dataset's episodes.
    Classifier mode: on the learner's env (success does not end them), labelled per step."""
    if cfg.reward in ("classifier", "oracle"):
        from hilserl.experiment.learned_reward import training_spec

        if cfg.corrections_from:
            raise ValueError("--reward classifier needs the task's expert (per-step labels), "
                             "not --corrections-from")  # fmt: skip
        return collect_corrections(
            training_spec(spec), seeds["corrections"], cfg.success_radius, labels=True, stop=stop
        )
    if not cfg.corrections_from:
        return collect_corrections(spec, seeds["corrections"], cfg.success_radius, stop=stop)
    from hilserl.interop.minari import load_corrections

    root = None  # MINARI_DATASETS_PATH, else Minari's default folder
    return load_corrections(cfg.corrections_from, spec, cfg.corr_episodes, root)
