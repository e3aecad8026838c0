"""Real-training regression tests that guard the headline. The recommended-setting run stays in
CI (about 2 min on a fast laptop core, 7 on a slow VM); the prior alone is also asserted by it
(samples to threshold 0), so its own test is under `-m slow`."""

import pytest
import torch

from hilserl.config import RunConfig, seed_sets
from hilserl.core.evaluate import Evaluator
from hilserl.core.policies import TorchPolicy
from hilserl.experiment import Dims, build_prior, collect_corrections

pytestmark = pytest.mark.regression


@pytest.mark.slow  # in CI the recommended-setting run below asserts it: steps to threshold 0
def test_awac_prior_clears_the_threshold_with_zero_online_samples():
    """Seed 0, default corrections (60 episodes) and prior budget: the prior alone is already
    below 0.10 m on the held-out validation seeds, so HIL-SERL's samples-to-threshold is 0."""
    torch.set_num_threads(1)  # the run's default: same numbers as `hilserl run --seed 0`
    cfg = RunConfig(seed=0).resolved()
    spec = cfg.task()
    seeds = seed_sets(cfg)
    corr = collect_corrections(spec, seeds["corrections"], cfg.success_radius)
    assert corr["obs"].shape == (60 * 50, 10)
    actor, *_ = build_prior(cfg, Dims.of(spec), corr)
    r = Evaluator(spec, seeds["validation"], cfg.success_radius)(TorchPolicy(actor))
    assert r.n == 30
    assert r.mean_metric < cfg.threshold


def test_readme_recommended_lines_match_the_task_specs():
    """The docs' `Recommended (task): hilserl run ...` lines give each task's typed preset."""
    import re
    from pathlib import Path

    from hilserl import tasks
    from hilserl.config.presets import preset_flags

    # the lines live on the task pages (docs/tasks/<task>.md); read the README and every page
    root = Path(__file__).resolve().parents[1]
    pages = [root / "README.md", *sorted((root / "docs").rglob("*.md"))]
    text = "\n".join(p.read_text() for p in pages)
    lines = [ln for ln in text.splitlines() if ln.startswith("Recommended (")]
    found = {}
    for ln in lines:
        name = re.match(r"Recommended \(([^)]+)\)", ln).group(1)
        found[name] = re.search(r"`([^`]*)`", ln).group(1).split()
    for spec in tasks.SUITE.values():
        if spec.recommended:
            cmd = found[spec.name]
            assert cmd[:4] == ["hilserl", "run", "--env", spec.env_id]
            assert cmd[4:] == preset_flags(spec)


def test_recommended_setting_never_collapses_on_seed_0(tmp_path):
    """A short real run with the recommended flags (HIL-SERL arm, 2,000 online steps): no eval
    of the online policy rises to the threshold, and it ends at least as good as the prior."""
    from hilserl import tasks
    from hilserl.cli import _config, build_parser
    from hilserl.config.presets import preset_flags
    from hilserl.experiment import run

    ns = build_parser().parse_args(
        ["run", *preset_flags(tasks.get("pusher_reach")), "--seed", "0", "--arms", "hil",
         "--hil-steps", "2000", "--eval-interval", "500", "--out", str(tmp_path / "rec"), "--quiet"]
    )  # fmt: skip
    m = run(_config(RunConfig, ns))
    curve = m["curves"]["hil"]
    assert curve["steps"] == [0, 500, 1000, 1500, 2000]
    assert max(curve["metric"]) < m["threshold"], curve["metric"]
    assert m["hil_steps_to_threshold"] == 0
    assert m["hil_final_successes"] >= m["prior_successes"]
