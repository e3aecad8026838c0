"""--residual: HIL-SERL's actor as residual RL on the frozen prior. It starts as the prior's
deterministic action, learns only the residual, keeps the prior's weights bit for bit, and its
checkpoints (the run's, ONNX) rebuild the whole policy."""

import copy
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from hilserl.core.policies import actor_checkpoint, load_actor
from hilserl.experiment import train_arm
from hilserl.experiment.build import actor_shell
from hilserl.learners.nets import Actor, ResidualActor
from tests.primed_arm import primed_hil_arm


def test_a_residual_actor_starts_as_its_base_and_trains_only_the_residual():
    gen = torch.Generator().manual_seed(0)
    base = Actor(6, 2, (16, 16), gen=gen)
    with torch.no_grad():
        base.mean.bias.add_(0.5)  # a base whose actions are far from zero
    res = ResidualActor(copy.deepcopy(base), (16, 16), "relu", -3.0, gen)
    obs = torch.randn(64, 6, generator=gen)
    assert torch.equal(res.deterministic(obs), base.deterministic(obs))
    a, logp, det = res(obs, torch.Generator().manual_seed(1))
    assert torch.isfinite(logp).all() and torch.equal(det, base.deterministic(obs))
    frozen = {k: v.clone() for k, v in res.base.state_dict().items()}
    params = [p for p in res.parameters() if p.requires_grad]
    assert sum(p.numel() for p in params) == sum(p.numel() for p in base.parameters())
    opt = torch.optim.SGD(params, lr=0.01)
    for _ in range(3):  # pull the action towards zero: only the residual can move it
        opt.zero_grad()
        res(obs, torch.Generator().manual_seed(2))[0].pow(2).sum().backward()
        opt.step()
    assert all(torch.equal(res.base.state_dict()[k], v) for k, v in frozen.items())
    now, before = res.deterministic(obs), base.deterministic(obs)
    assert (now - before).abs().max() > 1e-3 and now.abs().mean() < before.abs().mean()


def test_the_hil_arm_learns_a_residual_on_the_frozen_prior(tmp_path):
    p = primed_hil_arm(tmp_path, residual=True)
    cfg, dims, corr, actor, arm = p.cfg, p.dims, p.corr, p.prior, p.arm
    assert isinstance(arm.sac.actor, ResidualActor)
    # the learner's optimiser holds the residual's parameters only
    assert arm.sac.actor_opt.flat.numel() == sum(p.numel() for p in actor.parameters())
    obs = torch.as_tensor(corr["obs"][:256])
    assert torch.equal(arm.sac.actor.deterministic(obs), actor.deterministic(obs))
    res = train_arm(arm, p.evaluator, p.hooks)
    final = arm.sac.actor
    assert all(torch.equal(final.base.state_dict()[k], v) for k, v in actor.state_dict().items())
    assert (final.deterministic(obs) - actor.deterministic(obs)).abs().max() > 1e-4
    # the run's checkpoint and the test-time shell rebuild the whole policy
    path = tmp_path / "hil_final_actor.pt"
    torch.save(actor_checkpoint(final, cfg), path)
    loaded = load_actor(path, expect_env_id=cfg.env_id)
    assert isinstance(loaded, ResidualActor)
    assert torch.equal(loaded.deterministic(obs), final.deterministic(obs))
    shell = actor_shell(cfg, dims, primed=True)
    shell.load_state_dict(res.final_actor)
    assert torch.equal(shell.deterministic(obs), final.deterministic(obs))
    assert type(actor_shell(cfg, dims, primed=False)) is Actor  # scratch keeps the plain actor


def test_a_residual_actor_exports_to_onnx_with_its_base(tmp_path):
    pytest.importorskip("onnxruntime")
    from hilserl.interop.onnx import max_abs_difference, to_onnx_bytes

    gen = torch.Generator().manual_seed(0)
    res = ResidualActor(Actor(6, 2, (16, 16), gen=gen), (16, 16), "relu", -3.0, gen)
    with torch.no_grad():
        res.mean.weight.normal_(generator=gen)  # a residual that is not zero
    obs = torch.randn(100, 6, generator=gen).numpy()
    assert max_abs_difference(res, to_onnx_bytes(res), obs) < 1e-5


def test_residual_runs_end_to_end_from_the_cli(tmp_path):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "hilserl.cli", "run", "--smoke", "--residual",
                        "--arms", "hil", "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert p.returncode == 0, p.stderr
    prior, hil = load_actor(Path(out) / "prior_actor.pt"), load_actor(out / "hil_final_actor.pt")
    assert isinstance(hil, ResidualActor) and type(prior) is Actor
    assert all(torch.equal(hil.base.state_dict()[k], v) for k, v in prior.state_dict().items())
