"""The critic's side of both learners, written once: the soft TD target and the ensemble's TD loss.
AWAC's prior (``alpha`` 0, or SAC's for an entropy-consistent prior) and online SAC both use them.
"""

from __future__ import annotations

import torch

from hilserl.learners.ibrl import proposal_value
from hilserl.learners.nets import Actor, EnsembleCritic
from hilserl.learners.replay import Batch


def td_target(
    actor: Actor,
    critic_target: EnsembleCritic,
    batch: Batch,
    gamma: float,
    gen: torch.Generator,
    alpha: float | torch.Tensor = 0.0,
    subset: int | None = None,
    proposal: Actor | None = None,
) -> torch.Tensor:
    """``r + gamma (1 - terminated) (min Q_targ(s', a') - alpha log pi(a'|s'))``, a' ~ pi(s').

    Time-outs (``truncated``) bootstrap like any other step. With ``subset`` the min is over that
    many randomly chosen ensemble members (RLPD's REDQ-style target); else over all of them.
    With ``proposal`` (IBRL) its action at s' bootstraps where the target critics value it higher.
    """
    with torch.no_grad():
        next_a, next_logp, _ = actor(batch.next_obs, gen)
        q = critic_target(batch.next_obs, next_a)
        members = None
        if subset is not None and subset < q.shape[0]:
            # drawn on the generator's device: a CUDA generator cannot fill a CPU tensor
            members = torch.randperm(q.shape[0], generator=gen, device=gen.device)[:subset]
            q = q[members]
        q_min = q.min(0).values
        v = q_min - alpha * next_logp
        if proposal is not None:
            v = proposal_value(q_min, v, proposal, critic_target, batch.next_obs, members)
        return batch.reward + gamma * (1.0 - batch.terminated) * v


def critic_loss(
    critic: EnsembleCritic, batch: Batch, target: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Sum over ensemble members of each member's mean squared TD error. Returns (loss, mean Q)."""
    q = critic(batch.obs, batch.action)
    return (q - target.unsqueeze(0)).pow(2).mean(1).sum(), q.detach().mean()
