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


def test_readme_recommended_line_matches_the_code():
    import re
    from pathlib import Path

    from hilserl.config import RECOMMENDED

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    lines = [ln for ln in readme.splitlines() if ln.startswith("Recommended:")]
    assert len(lines) == 1
    cmd = re.search(r"`([^`]*)`", lines[0]).group(1).split()
    assert cmd[:2] == ["hilserl", "run"] and cmd[2:] == RECOMMENDED


def test_recommended_setting_never_collapses_on_seed_0(tmp_path):
    """A short real run with the recommended flags (HIL-SERL arm, 2,000 online steps): no eval
    of the online policy rises to the threshold, and it ends at least as good as the prior."""
    from hilserl.cli import _config, build_parser
    from hilserl.config import RECOMMENDED
    from hilserl.experiment import run

    ns = build_parser().parse_args(
        ["run", *RECOMMENDED, "--seed", "0", "--arms", "hil", "--hil-steps", "2000",
         "--eval-interval", "500", "--out", str(tmp_path / "rec"), "--quiet"]
    )  # fmt: skip
    m = run(_config(RunConfig, ns))
    curve = m["curves"]["hil"]
    assert curve["steps"] == [0, 500, 1000, 1500, 2000]
    assert max(curve["dist"]) < m["threshold"], curve["dist"]
    assert m["hil_steps_to_threshold"] == 0
    assert m["hil_final_successes"] >= m["prior_successes"]
