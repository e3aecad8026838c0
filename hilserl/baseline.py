"""Calibration figures: how far the uniform-random and the expert policy end from the target."""

from __future__ import annotations

import numpy as np

from hilserl.config import BaselineConfig
from hilserl.env import ENV_ID
from hilserl.evaluate import Evaluator
from hilserl.policies import load_policy


def baseline(cfg: BaselineConfig, env_id: str = ENV_ID, chunk: int = 100) -> dict:
    """Roll out ``cfg.policy`` on ``cfg.episodes`` consecutive seeds; batched in chunks."""
    if cfg.policy not in ("random", "expert"):
        raise ValueError(f"--policy must be random or expert, got {cfg.policy!r}")
    if cfg.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {cfg.episodes}")
    if cfg.success_radius <= 0:
        raise ValueError(f"--success-radius must be > 0, got {cfg.success_radius}")
    policy = load_policy(cfg.policy, seed=cfg.seed_start)
    dists, rets = [], []
    for lo in range(0, cfg.episodes, chunk):
        seeds = range(cfg.seed_start + lo, cfg.seed_start + min(cfg.episodes, lo + chunk))
        ev = Evaluator(env_id, seeds, cfg.success_radius)
        r = ev(policy)
        ev.close()
        dists.append(r.final_dist)
        rets.append(r.returns)
    d, ret = np.concatenate(dists), np.concatenate(rets)
    return {
        "policy": cfg.policy,
        "episodes": int(d.size),
        "seed_start": cfg.seed_start,
        "mean_final_distance": float(d.mean()),
        "std_final_distance": float(d.std()),
        "max_final_distance": float(d.max()),
        "mean_return": float(ret.mean()),
        "success_rate": float((d < cfg.success_radius).mean()),
        "success_radius": cfg.success_radius,
    }
