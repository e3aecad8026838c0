"""Calibration figures: where the uniform-random and the expert policy end on a task."""

from __future__ import annotations

import numpy as np

from hilserl import tasks
from hilserl.config import BaselineConfig
from hilserl.core.evaluate import Evaluator
from hilserl.core.policies import load_policy


def baseline(cfg: BaselineConfig, chunk: int = 100) -> dict:
    """Roll out ``cfg.policy`` on ``cfg.episodes`` consecutive seeds; batched in chunks."""
    cfg.validate()
    spec = tasks.get(cfg.env_id)
    radius = spec.success_radius if cfg.success_radius is None else cfg.success_radius
    policy = load_policy(cfg.policy, seed=cfg.seed_start, task=spec)
    dists, rets, wins = [], [], []
    for lo in range(0, cfg.episodes, chunk):
        seeds = range(cfg.seed_start + lo, cfg.seed_start + min(cfg.episodes, lo + chunk))
        ev = Evaluator(spec, seeds, radius)
        r = ev(policy)
        ev.close()
        dists.append(r.final_metric)
        rets.append(r.returns)
        wins.append(r.success)
    d, ret, win = np.concatenate(dists), np.concatenate(rets), np.concatenate(wins)
    return {
        "task": spec.name,
        "env_id": spec.env_id,
        "policy": cfg.policy,
        "episodes": int(d.size),
        "seed_start": cfg.seed_start,
        "mean_final_distance": float(d.mean()),
        "std_final_distance": float(d.std()),
        "max_final_distance": float(d.max()),
        "mean_return": float(ret.mean()),
        "success_rate": float(win.mean()),
        "success_radius": radius,
    }
