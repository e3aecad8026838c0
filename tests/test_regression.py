"""Real-training regression tests that guard the headline. They stay in CI (~2 min)."""

import pytest
import torch

from hilserl.config import RunConfig, seed_sets
from hilserl.evaluate import Evaluator
from hilserl.experiment import build_prior, collect_corrections
from hilserl.policies import TorchPolicy

pytestmark = pytest.mark.regression


def test_awac_prior_clears_the_threshold_with_zero_online_samples():
    """Seed 0, default corrections (60 episodes) and prior budget: the prior alone is already
    below 0.10 m on the held-out validation seeds, so HIL-SERL's samples-to-threshold is 0."""
    torch.set_num_threads(1)  # the run's default: same numbers as `hilserl run --seed 0`
    cfg = RunConfig(seed=0)
    seeds = seed_sets(cfg)
    corr = collect_corrections(cfg.env_id, seeds["corrections"], cfg.success_radius)
    assert corr["obs"].shape == (60 * 50, 10)
    actor, *_ = build_prior(cfg, corr)
    r = Evaluator(cfg.env_id, seeds["validation"], cfg.success_radius)(TorchPolicy(actor))
    assert r.n == 30
    assert r.mean_dist < cfg.threshold
