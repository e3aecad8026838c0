"""Soft Actor-Critic (Haarnoja et al. 2018) with the options RLPD (Ball et al. 2023) adds.

``SAC.update(batch)`` takes one critic step and, when asked, one actor (and temperature) step,
then Polyak-averages the target critics. With ``utd > 1`` the online loop calls it ``utd`` times
per environment step and updates the actor on the last call only, as RLPD does (on the last
``actor_utd`` calls, with ``--actor-utd``).

Actor objectives (``actor_objective``):
- ``"sac"``: maximise ``Q(s, pi(s)) - alpha log pi``; the plain reference setting.
- ``"awac"``: keep AWAC's advantage-weighted regression online (the objective AWAC was designed
  to continue with), on the same replay batches.
- ``"sac_bc"``: SAC plus a behaviour-cloning term on a corrections batch, ``bc_weight`` decaying
  linearly to 0 over ``bc_decay_steps`` env steps of actor updates (TD3+BC-style anchoring,
  annealed).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch.nn import functional as F

from hilserl.core.system import autocast
from hilserl.learners.awac import awac_actor_loss
from hilserl.learners.nets import Actor, EnsembleCritic, polyak_
from hilserl.learners.optim import flat_adam
from hilserl.learners.replay import Batch
from hilserl.learners.td import critic_loss, td_target

ACTOR_OBJECTIVES = ("sac", "awac", "sac_bc")


@dataclass
class SACConfig:
    batch_size: int = 256
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    alpha: float = 0.01  # fixed temperature; rewards are O(0.1) per step
    auto_alpha: bool = False
    target_entropy: float | None = None  # default -|A| (SAC); RLPD uses -|A|/2
    target_subset: int | None = None  # min over a random subset of the ensemble (RLPD: 2)
    actor_q: str = "min"  # how the actor reduces the ensemble: "min" (SAC) or "mean" (RLPD)
    actor_objective: str = "sac"
    awac_beta: float = 1.0
    awac_max_weight: float = 20.0
    awac_loss: str = "mse"  # the online awac objective's form, as the prior's
    bc_weight: float = 1.0  # initial weight of the BC term (sac_bc)
    bc_decay_steps: int = 5_000  # env steps: actor updates / actor_utd
    actor_utd: int = 1  # actor updates per env step (the online loop's; sets the BC decay's clock)
    precision: str = "fp32"  # "bf16": the forward passes' matmuls in bfloat16 (autocast)


def sac_actor_loss(
    actor: Actor,
    critic: EnsembleCritic,
    obs: torch.Tensor,
    alpha: torch.Tensor,
    gen: torch.Generator,
    actor_q: str = "min",
) -> tuple[torch.Tensor, torch.Tensor]:
    """``E[alpha log pi(a|s) - Q(s, a)]``, a ~ pi(s) reparameterised. Returns (loss, log_prob)."""
    a, logp, _ = actor(obs, gen)
    q = critic(obs, a)
    q = q.min(0).values if actor_q == "min" else q.mean(0)
    return (alpha * logp - q).mean(), logp


def bc_loss(actor: Actor, batch: Batch) -> torch.Tensor:
    """Mean squared error of pi's deterministic action against the batch's (expert) actions."""
    mean, _ = actor.dist_params(batch.obs)
    return F.mse_loss(torch.tanh(mean), batch.action, reduction="none").sum(-1).mean()


class SAC:
    def __init__(
        self,
        actor: Actor,
        critic: EnsembleCritic,
        critic_target: EnsembleCritic,
        cfg: SACConfig,
        gen: torch.Generator,
        proposal: Actor | None = None,
    ):
        """``proposal``: IBRL's frozen policy, whose action competes in the TD target."""
        if cfg.actor_objective not in ACTOR_OBJECTIVES:
            raise ValueError(f"actor_objective must be one of {ACTOR_OBJECTIVES}")
        if cfg.actor_q not in ("min", "mean"):
            raise ValueError("actor_q must be 'min' or 'mean'")
        self.actor, self.critic, self.critic_target = actor, critic, critic_target
        self.critic_target.requires_grad_(False)
        self.cfg, self.gen, self.proposal = cfg, gen, proposal
        device = next(actor.parameters()).device
        self.actor_opt = flat_adam(actor, cfg.actor_lr)
        self.critic_opt = flat_adam(critic, cfg.critic_lr)
        # log in float32 on the host, then on the learner's device
        log_a = float(torch.tensor(cfg.alpha, device="cpu").log())
        self.log_alpha = torch.tensor(log_a, device=device)
        self.log_alpha.requires_grad_(cfg.auto_alpha)
        self.alpha_opt = (
            torch.optim.Adam([self.log_alpha], lr=cfg.actor_lr) if cfg.auto_alpha else None
        )
        act_dim = actor.act_dim
        self.target_entropy = (
            cfg.target_entropy if cfg.target_entropy is not None else -float(act_dim)
        )
        self.actor_updates = 0
        # walked once: module.parameters() recurses through the modules on every call
        self._critic_params = list(critic.parameters())
        self._target_params = list(critic_target.parameters())

    def _critic_requires_grad(self, flag: bool) -> None:
        for p in self._critic_params:
            p.requires_grad_(flag)

    @property
    def alpha(self) -> torch.Tensor:
        return self.log_alpha.detach().exp()

    def _bc_weight(self) -> float:
        c = self.cfg
        steps = self.actor_updates / c.actor_utd  # exact at 1: the clock is env steps
        return c.bc_weight * max(0.0, 1.0 - steps / max(1, c.bc_decay_steps))

    def _actor_loss(
        self, batch: Batch, corr_batch: Batch | None, alpha: torch.Tensor, info: dict
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The actor objective's loss and the batch's log-probs (for entropy and auto-alpha)."""
        c = self.cfg
        with autocast(c.precision, alpha.device):
            if c.actor_objective == "awac":
                a_loss, w = awac_actor_loss(
                    self.actor, self.critic, batch, c.awac_beta, c.awac_max_weight, c.awac_loss
                )
                with torch.no_grad():
                    _, logp, _ = self.actor(batch.obs, self.gen)
                info["awac/weight_mean"] = w.mean()
                return a_loss, logp
            a_loss, logp = sac_actor_loss(
                self.actor, self.critic, batch.obs, alpha, self.gen, c.actor_q
            )
            lam = 0.0
            if c.actor_objective == "sac_bc" and corr_batch is not None:
                lam = self._bc_weight()
                if lam > 0:
                    a_loss = a_loss + lam * bc_loss(self.actor, corr_batch)
            info["charts/bc_weight"] = torch.tensor(lam, device=alpha.device)
        return a_loss, logp

    def update(
        self, batch: Batch, update_actor: bool = True, corr_batch: Batch | None = None
    ) -> dict[str, torch.Tensor]:
        """One gradient step. Returns detached tensors (no host sync on the hot path)."""
        c = self.cfg
        alpha = self.alpha
        with autocast(c.precision, alpha.device):
            target = td_target(self.actor, self.critic_target, batch, c.gamma, self.gen, alpha,
                               c.target_subset, self.proposal)  # fmt: skip
            q_loss, q_mean = critic_loss(self.critic, batch, target)
        self.critic_opt.zero_grad()
        q_loss.backward()
        self.critic_opt.step()
        info = {"losses/critic": q_loss.detach(), "charts/q_mean": q_mean}

        if update_actor:
            self._critic_requires_grad(False)  # the actor's loss must not pay for critic grads
            a_loss, logp = self._actor_loss(batch, corr_batch, alpha, info)
            self._critic_requires_grad(True)
            self.actor_opt.zero_grad()
            a_loss.backward()
            self.actor_opt.step()
            self.actor_updates += 1
            info["losses/actor"] = a_loss.detach()
            info["charts/entropy"] = -logp.detach().mean()
            if self.alpha_opt is not None:
                al = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
                self.alpha_opt.zero_grad(set_to_none=True)
                al.backward()
                self.alpha_opt.step()
            info["charts/alpha"] = alpha

        polyak_(self._target_params, self._critic_params, c.tau)
        return info

    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "alpha_opt": self.alpha_opt.state_dict() if self.alpha_opt else None,
            "actor_updates": self.actor_updates,
            "gen": self.gen.get_state(),
        }

    def load_state_dict(self, s: dict) -> None:
        self.actor.load_state_dict(s["actor"])
        self.critic.load_state_dict(s["critic"])
        self.critic_target.load_state_dict(s["critic_target"])
        self.actor_opt.load_state_dict(s["actor_opt"])
        self.critic_opt.load_state_dict(s["critic_opt"])
        with torch.no_grad():
            self.log_alpha.copy_(s["log_alpha"])
        if self.alpha_opt is not None and s["alpha_opt"] is not None:
            self.alpha_opt.load_state_dict(s["alpha_opt"])
        self.actor_updates = int(s["actor_updates"])
        self.gen.set_state(s["gen"])
