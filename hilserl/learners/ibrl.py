"""IBRL (Hu, Mirchandani & Sadigh 2023, "Imitation Bootstrapped Reinforcement Learning"): a frozen
imitation policy proposes an action beside the RL actor's, and the critics choose between them.

- **Acting and evaluation** (``ProposalPolicy``): the actor's action (sampled while training,
  its mean when evaluated) and the proposal's deterministic action; the one with the higher Q
  (the ensemble reduced as the actor's loss reduces it: min or mean) is taken. The choice is
  greedy, as IBRL's evaluation is (the paper also samples it softly while training).
- **Bootstrapping** (``proposal_value``): in the TD target the proposal's action at ``s'``
  competes with the actor's under the target critics, and the higher one bootstraps. Where the
  actor's action wins, SAC's soft value (its ``- alpha log pi``) is kept; where the proposal's
  wins, its plain Q (a deterministic policy has no entropy term).

The actor trains by SAC's own loss. In hilserl the proposal is the AWAC prior's actor, frozen
(``--ibrl``), and the RL actor starts from it as HIL-SERL's always does.
"""

from __future__ import annotations

import torch
from torch import nn

from hilserl.learners.nets import Actor, EnsembleCritic


def reduce_q(q: torch.Tensor, how: str) -> torch.Tensor:
    """An ensemble's (E, B) values as one per sample: the min (SAC) or the mean (RLPD)."""
    return q.min(0).values if how == "min" else q.mean(0)


class ProposalPolicy(nn.Module):
    """The deployed IBRL policy: actor, frozen proposal and the critics that choose. Holds the
    learner's own modules (not copies), so it always acts with the current networks; its state
    dict is all three, which is what an IBRL actor checkpoint stores."""

    def __init__(self, actor: Actor, proposal: Actor, critic: EnsembleCritic, actor_q: str):
        super().__init__()
        if actor_q not in ("min", "mean"):
            raise ValueError("actor_q must be 'min' or 'mean'")
        self.actor, self.proposal, self.critic = actor, proposal, critic
        self.actor_q = actor_q
        self.obs_dim, self.act_dim, self.chunk = actor.obs_dim, actor.act_dim, actor.chunk

    def choose(self, obs: torch.Tensor, a_rl: torch.Tensor) -> torch.Tensor:
        """Of the actor's ``a_rl`` and the proposal's action, the one the critics value higher
        (the actor's on a tie)."""
        single = obs.dim() == 1
        obs, a_rl = (obs[None], a_rl[None]) if single else (obs, a_rl)
        a_il = self.proposal.deterministic(obs)
        a = torch.where(self.prior_wins(obs, a_rl, a_il).unsqueeze(-1), a_il, a_rl)
        return a[0] if single else a

    def prior_wins(self, obs: torch.Tensor, a_rl: torch.Tensor, a_il: torch.Tensor) -> torch.Tensor:
        """(B,) True where the critics value the proposal's ``a_il`` above the actor's ``a_rl``."""
        q_rl = reduce_q(self.critic(obs, a_rl), self.actor_q)
        return reduce_q(self.critic(obs, a_il), self.actor_q) > q_rl

    @torch.no_grad()
    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        return self.choose(obs, self.actor.deterministic(obs))

    @torch.no_grad()
    def sample(self, obs: torch.Tensor, gen: torch.Generator | None = None) -> torch.Tensor:
        return self.choose(obs, self.actor.sample(obs, gen))


def proposal_value(
    q_rl: torch.Tensor,
    soft_rl: torch.Tensor,
    proposal: Actor,
    critic_target: EnsembleCritic,
    next_obs: torch.Tensor,
    members: torch.Tensor | None,
) -> torch.Tensor:
    """The bootstrapped value at ``s'``: the actor's soft value ``soft_rl`` where its reduced
    target Q ``q_rl`` is at least the proposal's, else the proposal's Q. ``members``: the random
    subset of the ensemble the actor's value was taken over (the same one is used here)."""
    q = critic_target(next_obs, proposal.deterministic(next_obs))
    q_il = (q if members is None else q[members]).min(0).values
    return torch.where(q_il > q_rl, q_il, soft_rl)
