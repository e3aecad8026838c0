"""The online loop's options: interventions land in both buffers and are counted; arms skip."""

import copy
from pathlib import Path

import numpy as np
import pytest
import torch

from hilserl.config import RunConfig, seed_sets
from hilserl.core.evaluate import Evaluator
from hilserl.experiment import (
    Dims,
    Intervener,
    collect_corrections,
    make_arm,
    make_nets,
    train_arm,
)
from hilserl.experiment.hooks import Hooks


def test_intervener_rule():
    iv = Intervener(patience=3, steps=2, min_metric=0.03)
    for d in (0.2, 0.15, 0.15, 0.15):  # improves, then stalls 2 steps: not yet
        assert not iv.should_intervene()
        iv.observe(d, d, was_expert=False)
    assert not iv.should_intervene()
    iv.observe(0.15, 0.15, was_expert=False)  # third stalled step of the policy
    iv.observe(0.15, 0.15, was_expert=False)
    assert iv.should_intervene() and iv.should_intervene() and not iv.should_intervene()
    iv.reset()
    for _ in range(10):  # stalled but already close: never intervene
        iv.observe(0.01, 0.01, was_expert=False)
    assert not iv.should_intervene()


def test_intervener_reads_progress_not_the_metric():
    # push: the graded distance is flat through the approach while progress improves
    iv = Intervener(patience=3, steps=2, min_metric=0.03)
    for k in range(10):
        iv.observe(0.3 - 0.01 * k, 0.1, was_expert=False)
    assert not iv.should_intervene()


def test_interventions_go_to_both_buffers_and_count_as_online_samples(tmp_path):
    cfg = RunConfig(
        seed=0,
        corr_episodes=2,
        hil_steps=300,
        eval_interval=100,
        eval_episodes=3,
        batch_size=32,
        hidden=[32, 32],
        interventions=True,
        intervene_patience=2,
        quiet=True,
        out=str(tmp_path),
    )
    spec = cfg.task()
    cfg = cfg.resolved(spec)
    dims = Dims.of(spec)
    corr = collect_corrections(spec, seed_sets(cfg)["corrections"])
    n_corr = corr["obs"].shape[0]
    actor, critic = make_nets(cfg, dims, "t")
    prior = (actor, critic, copy.deepcopy(critic))
    arm = make_arm("hil", cfg, spec, dims, prior, corr, state_path=tmp_path / "s.pt")
    replay = arm.replay
    ev = Evaluator(spec, seed_sets(cfg)["validation"])
    res = train_arm(arm, ev, Hooks(cfg, Path(tmp_path)))
    assert res.interventions > 0  # an untrained actor stalls: the expert steps in
    assert replay.n_online == cfg.hil_steps  # every env step, expert or policy, is online data
    assert replay.n_corr == n_corr + res.interventions  # and expert steps are corrections too
    # the intervention rows are identical in both regions
    new_corr = replay.data[n_corr : replay.n_corr]
    online = replay.data[replay.corr_capacity : replay.corr_capacity + replay.n_online]
    matches = (new_corr[:, None, :] == online[None, :, :]).all(-1).any(1)
    assert bool(matches.all())
    assert res.curve["interventions"][-1] == res.interventions
    assert np.all(np.diff(res.curve["interventions"]) >= 0)
    assert torch.isfinite(replay.data).all()
    # 300 steps of 50-step episodes: 6 finished, the expert drove in some of them
    assert res.episodes == 6 and 0 < res.iv_episodes <= res.episodes
    assert res.curve["episodes"][-1] == 6
    # diagnostics at every eval after step 0, finite, with the BC weight and alpha as set
    d = res.diag
    assert d["steps"] == [100, 200, 300]
    assert all(np.isfinite(d[k]).all() for k in d)
    assert d["alpha"] == [pytest.approx(cfg.alpha)] * 3 and d["bc_weight"] == [0.0] * 3
