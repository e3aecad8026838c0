"""--actor-hidden: the actor (the prior, a residual's trunk, IBRL's proposal) has layers of its
own while the critics keep --hidden; every checkpoint rebuilds at the right sizes, and runs
from before the flag keep their fingerprint."""

import pytest
import torch
from torch import nn

from hilserl.config import RunConfig
from hilserl.core.policies import actor_checkpoint, load_actor
from hilserl.experiment import Dims, make_nets, train_arm
from hilserl.experiment.build import actor_shell
from hilserl.experiment.snapshot import computed, fingerprint
from hilserl.learners.nets import EnsembleLinear
from tests.primed_arm import primed_hil_arm


def _widths(module: nn.Module) -> list[int]:
    return [m.out_features for m in module.modules() if isinstance(m, nn.Linear)]


def _critic_widths(critic) -> list[int]:
    return [m.weight.shape[-1] for m in critic.net if isinstance(m, EnsembleLinear)]


def test_the_actor_has_its_own_layers_and_the_critics_keep_hidden():
    cfg = RunConfig(env_id="pusher_push", hidden=[32, 32], actor_hidden=[48, 40, 24]).resolved()
    dims = Dims.of(cfg.task())
    actor, critic = make_nets(cfg, dims, "t")
    assert _widths(actor.trunk) == [48, 40, 24]
    assert _critic_widths(critic) == [32, 32, 1]
    plain, _ = make_nets(RunConfig(env_id="pusher_push", hidden=[32, 32]).resolved(), dims, "t")
    assert _widths(plain.trunk) == [32, 32]  # empty --actor-hidden: the actor is --hidden's


def test_an_unset_actor_hidden_leaves_the_fingerprint_and_the_weights_as_they_were():
    base = RunConfig(env_id="pusher_push").resolved()
    assert base.actor_hidden == [] and "actor_hidden" not in computed(base)
    same = RunConfig(env_id="pusher_push", actor_hidden=list(base.hidden)).resolved()
    dims = Dims.of(base.task())
    a, c = make_nets(base, dims, "t")
    b, d = make_nets(same, dims, "t")  # the same sizes given explicitly: the same draws
    for one, two in ((a, b), (c, d)):
        pairs = zip(one.state_dict().values(), two.state_dict().values(), strict=True)
        assert all(torch.equal(x, y) for x, y in pairs)
    wide = RunConfig(env_id="pusher_push", actor_hidden=[512, 512, 512]).resolved()
    assert fingerprint(wide) != fingerprint(base)


@pytest.mark.parametrize("flags", [{}, {"residual": True}, {"ibrl": True}])
def test_checkpoints_of_a_wider_actor_rebuild(tmp_path, flags):
    p = primed_hil_arm(tmp_path, actor_hidden=[48, 24], **flags)
    res = train_arm(p.arm, p.evaluator, p.hooks)
    path = tmp_path / "actor.pt"
    torch.save(actor_checkpoint(p.arm.policy, p.cfg), path)
    loaded = load_actor(path, expect_env_id=p.cfg.env_id)
    obs = torch.as_tensor(p.corr["obs"][:128])
    assert torch.equal(loaded.deterministic(obs), p.arm.policy.deterministic(obs))
    shell = actor_shell(p.cfg, p.dims, primed=True)
    shell.load_state_dict(res.final_actor)
    assert torch.equal(shell.deterministic(obs), p.arm.policy.deterministic(obs))
    assert _widths(loaded)[:2] == [48, 24]
    if flags.get("ibrl"):
        assert _critic_widths(loaded.critic) == [32, 32, 1]
