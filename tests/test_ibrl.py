"""--ibrl: the frozen prior proposes an action beside HIL-SERL's actor. The critics' choice acts,
is evaluated and bootstraps; the prior never changes; the deployed policy (actor, proposal,
critics) survives the run's checkpoints and ONNX."""

import copy
import subprocess
import sys

import pytest
import torch

from hilserl.core.policies import actor_checkpoint, load_actor
from hilserl.experiment import train_arm
from hilserl.experiment.build import actor_shell
from hilserl.learners.ibrl import ProposalPolicy
from hilserl.learners.nets import Actor, EnsembleCritic
from hilserl.learners.replay import Batch
from hilserl.learners.td import td_target
from tests.primed_arm import primed_hil_arm

OBS, ACT = 6, 2


def _nets(seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    return (
        Actor(OBS, ACT, (16, 16), gen=g),
        Actor(OBS, ACT, (16, 16), gen=g),
        EnsembleCritic(OBS, ACT, 2, (16, 16), gen=g),
    )


def test_the_policy_takes_whichever_action_the_critics_value_higher():
    actor, proposal, critic = _nets()
    pol = ProposalPolicy(actor, proposal, critic, "min")
    obs = torch.randn(500, OBS, generator=torch.Generator().manual_seed(1))
    a_rl, a_il = actor.deterministic(obs), proposal.deterministic(obs)
    with torch.no_grad():
        better = critic(obs, a_il).min(0).values > critic(obs, a_rl).min(0).values
    got = pol.deterministic(obs)
    assert 0 < int(better.sum()) < len(obs)  # both sides of the choice are exercised
    assert torch.equal(got[better], a_il[better]) and torch.equal(got[~better], a_rl[~better])
    assert torch.equal(pol.deterministic(obs[3]), got[3])  # one observation, as a batch of one


def test_the_td_target_bootstraps_the_proposal_where_it_is_valued_higher():
    actor, proposal, critic = _nets()
    g = torch.Generator().manual_seed(2)
    n = 256
    batch = Batch(torch.randn(n, OBS, generator=g), torch.rand(n, ACT, generator=g) * 2 - 1,
                  torch.randn(n, generator=g), torch.randn(n, OBS, generator=g), torch.zeros(n),
                  torch.zeros(n))  # fmt: skip
    plain = td_target(actor, critic, batch, 0.9, torch.Generator().manual_seed(3), 0.01)
    ibrl = td_target(actor, critic, batch, 0.9, torch.Generator().manual_seed(3), 0.01,
                     proposal=proposal)  # fmt: skip
    with torch.no_grad():
        q_il = critic(batch.next_obs, proposal.deterministic(batch.next_obs)).min(0).values
        next_a = actor(batch.next_obs, torch.Generator().manual_seed(3))[0]  # the target's draw
        q_rl = critic(batch.next_obs, next_a).min(0).values
    took = ibrl != plain
    assert 0 < int(took.sum()) < n
    assert torch.equal(took, q_il > q_rl)  # the proposal bootstraps exactly where its Q is higher
    assert torch.allclose(ibrl[took], batch.reward[took] + 0.9 * q_il[took])


def test_the_hil_arm_with_ibrl_keeps_the_prior_and_its_checkpoint_rebuilds(tmp_path):
    p = primed_hil_arm(tmp_path, ibrl=True)
    cfg, dims, corr, actor, arm = p.cfg, p.dims, p.corr, p.prior, p.arm
    before = copy.deepcopy(actor.state_dict())
    assert isinstance(arm.policy, ProposalPolicy) and arm.sac.proposal is arm.policy.proposal
    assert arm.policy.actor is arm.sac.actor and arm.policy.critic is arm.sac.critic
    res = train_arm(arm, p.evaluator, p.hooks)
    proposal = arm.sac.proposal.state_dict()
    assert all(torch.equal(proposal[k], v) for k, v in before.items())  # the prior, untouched
    obs = torch.as_tensor(corr["obs"][:256])
    assert (arm.sac.actor.deterministic(obs) - actor.deterministic(obs)).abs().max() > 1e-4
    path = tmp_path / "hil_final_actor.pt"
    torch.save(actor_checkpoint(arm.policy, cfg), path)
    loaded = load_actor(path, expect_env_id=cfg.env_id)
    assert isinstance(loaded, ProposalPolicy)
    assert torch.equal(loaded.deterministic(obs), arm.policy.deterministic(obs))
    shell = actor_shell(cfg, dims, primed=True)
    shell.load_state_dict(res.final_actor)
    assert torch.equal(shell.deterministic(obs), arm.policy.deterministic(obs))


def test_an_ibrl_policy_exports_to_onnx_with_its_choice(tmp_path):
    pytest.importorskip("onnxruntime")
    from hilserl.interop.onnx import max_abs_difference, to_onnx_bytes

    pol = ProposalPolicy(*_nets(), "min")
    obs = torch.randn(200, OBS, generator=torch.Generator().manual_seed(4)).numpy()
    assert max_abs_difference(pol, to_onnx_bytes(pol), obs) < 1e-5


def test_ibrl_runs_end_to_end_from_the_cli(tmp_path):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "hilserl.cli", "run", "--smoke", "--ibrl",
                        "--arms", "hil", "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert p.returncode == 0, p.stderr
    pol = load_actor(out / "hil_final_actor.pt")
    prior = load_actor(out / "prior_actor.pt")
    assert isinstance(pol, ProposalPolicy)
    assert all(torch.equal(pol.proposal.state_dict()[k], v) for k, v in prior.state_dict().items())
