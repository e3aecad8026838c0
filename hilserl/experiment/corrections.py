"""Corrections: full expert episodes on the task, one distinct reproducible seed each (or a
Minari dataset's episodes)."""

from __future__ import annotations

import numpy as np
import torch

from hilserl.experiment.build import COLUMNS
from hilserl.tasks import TaskSpec


def collect_corrections(
    spec: TaskSpec, seeds, success_radius: float | None = None, labels: bool = False
) -> dict:
    """Expert episodes, one seed each: ``(obs, action, reward, next_obs, terminated, truncated)``
    as float32 tensors, plus per-episode return, final metric and success; with ``labels``,
    ``label``: each step's success (of ``next_obs``), a success classifier's positives."""
    env = spec.make_env(success_radius)
    expert = spec.make_expert()
    cols: dict[str, list] = {k: [] for k in COLUMNS}
    returns, finals, wins, step_wins = [], [], [], []
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        ret, done = 0.0, False
        while not done:
            a = np.asarray(expert.act(obs), dtype=np.float32)
            nxt, r, term, trunc, info = env.step(a)
            for k, v in zip(cols, (obs, a, r, nxt, term, trunc), strict=True):
                cols[k].append(v)
            ret += r
            if labels:
                step_wins.append(spec.read_success(info, success_radius))
            obs, done = nxt, term or trunc
        returns.append(ret)
        finals.append(spec.read_metric(info))
        wins.append(spec.read_success(info, success_radius))
    env.close()
    out = {k: torch.as_tensor(np.asarray(v), dtype=torch.float32) for k, v in cols.items()}
    out["episode_return"] = torch.tensor(returns, dtype=torch.float64)
    out["final_dist"] = torch.tensor(finals, dtype=torch.float64)
    out["success"] = torch.tensor(wins, dtype=torch.bool)
    out["seeds"] = torch.tensor(list(seeds), dtype=torch.int64)
    if labels:
        out["label"] = torch.tensor(step_wins, dtype=torch.bool)
    return out


def corrections_for(cfg, spec: TaskSpec, seeds) -> dict:
    """The task expert's episodes on the correction seeds, or a Minari dataset's episodes.
    Classifier mode: on the learner's env (success does not end them), labelled per step."""
    if cfg.reward in ("classifier", "oracle"):
        from hilserl.experiment.learned_reward import training_spec

        if cfg.corrections_from:
            raise ValueError("--reward classifier needs the task's expert (per-step labels), "
                             "not --corrections-from")  # fmt: skip
        return collect_corrections(
            training_spec(spec), seeds["corrections"], cfg.success_radius, labels=True
        )
    if not cfg.corrections_from:
        return collect_corrections(spec, seeds["corrections"], cfg.success_radius)
    from hilserl.interop.minari import load_corrections

    root = None  # MINARI_DATASETS_PATH, else Minari's default folder
    return load_corrections(cfg.corrections_from, spec, cfg.corr_episodes, root)
