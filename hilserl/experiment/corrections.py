"""Corrections: full expert episodes on the task, one distinct reproducible seed each."""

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
