"""AWAC offline prior (Nair et al. 2020, "AWAC: Accelerating Online RL with Offline Datasets").

Critics learn TD targets on the corrections; the actor regresses onto the correction actions with
advantage weights ``exp((Q(s, a_corr) - Q(s, pi(s))) / beta)``, clipped at ``max_weight``. The
result (actor, critics, target critics) is what online SAC continues from in the HIL-SERL arm.

With expert-only data the advantages are small and the weights stay near 1, so the actor is close
to behaviour cloning; the weighting matters once the data is mixed (the online AWAC objective).

Two forms of the actor's regression (``AWACConfig.loss``): ``"mse"``, the reference chapter's
weighted MSE on the deterministic action (the log-std never learns), and ``"loglik"``, the paper's
weighted log-likelihood of the correction actions under the squashed Gaussian (it does). With
``alpha > 0`` the critics learn the soft value online SAC will continue from (an entropy-
consistent prior) instead of the hard one.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch.nn import functional as F

from hilserl.core.system import autocast
from hilserl.learners.nets import Actor, EnsembleCritic, polyak_, squashed_log_prob
from hilserl.learners.optim import flat_adam
from hilserl.learners.replay import Batch, Replay
from hilserl.learners.td import critic_loss, td_target


@dataclass
class AWACConfig:
    steps: int = 10_000
    batch_size: int = 256
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    beta: float = 1.0  # advantage temperature; rewards are O(0.1) per step, so A/beta is O(0.1)
    max_weight: float = 20.0  # clip exp(A/beta): one lucky Q estimate must not dominate a batch
    loss: str = "mse"  # "mse": weighted MSE on the deterministic action; "loglik": Nair et al.
    alpha: float = 0.0  # entropy term in the critics' TD target (online SAC's alpha: consistent)
    precision: str = "fp32"  # "bf16": the forward passes' matmuls in bfloat16 (autocast)


AWAC_LOSSES = ("mse", "loglik")
_SQUASH_EPS = 1e-4  # keeps atanh of a saturated correction action finite


def log_likelihood(actor: Actor, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """log pi(action | obs) under the tanh-squashed Gaussian, for given actions in [-1, 1]."""
    mean, log_std = actor.dist_params(obs)
    u = torch.atanh(action.clamp(-1.0 + _SQUASH_EPS, 1.0 - _SQUASH_EPS))
    return squashed_log_prob(u, (u - mean) / log_std.exp(), log_std)


def awac_actor_loss(
    actor: Actor,
    critic: EnsembleCritic,
    batch: Batch,
    beta: float,
    max_weight: float,
    loss: str = "mse",
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantage-weighted regression of pi onto the batch's actions: of its deterministic action
    (``"mse"``) or of its log-likelihood (``"loglik"``).

    Returns (loss, weights). Q is the min over the ensemble, as in the TD target.
    """
    mean, _ = actor.dist_params(batch.obs)
    pi_det = torch.tanh(mean)
    with torch.no_grad():
        adv = (
            critic(batch.obs, batch.action).min(0).values - critic(batch.obs, pi_det).min(0).values
        )
        w = torch.exp(adv / beta).clamp(max=max_weight)
    if loss == "loglik":
        return -(w * log_likelihood(actor, batch.obs, batch.action)).mean(), w
    mse = F.mse_loss(pi_det, batch.action, reduction="none").sum(-1)
    return (w * mse).mean(), w


def train_prior(
    replay: Replay,
    actor: Actor,
    critic: EnsembleCritic,
    cfg: AWACConfig,
    gen: torch.Generator,
    on_step: Callable[[int, dict], None] | None = None,
    log_every: int = 100,
) -> tuple[Actor, EnsembleCritic, EnsembleCritic]:
    """Fit the prior on the replay's corrections region only. Returns (actor, critic, target)."""
    if replay.n_corr == 0:
        raise ValueError("AWAC needs corrections to learn from")
    if cfg.loss not in AWAC_LOSSES:
        raise ValueError(f"AWAC loss must be one of {AWAC_LOSSES}, got {cfg.loss!r}")
    critic_target = copy.deepcopy(critic).requires_grad_(False)
    a_opt = flat_adam(actor, cfg.actor_lr)
    c_opt = flat_adam(critic, cfg.critic_lr)
    for step in range(1, cfg.steps + 1):
        batch = replay.sample_corrections(cfg.batch_size)
        with autocast(cfg.precision, replay.data.device):
            target = td_target(actor, critic_target, batch, cfg.gamma, gen, cfg.alpha)
            c_loss, _ = critic_loss(critic, batch, target)
        c_opt.zero_grad()
        c_loss.backward()
        c_opt.step()
        with autocast(cfg.precision, replay.data.device):
            a_loss, w = awac_actor_loss(actor, critic, batch, cfg.beta, cfg.max_weight, cfg.loss)
        a_opt.zero_grad()
        a_loss.backward()
        a_opt.step()
        polyak_(critic_target, critic, cfg.tau)
        if on_step is not None and (step % log_every == 0 or step == cfg.steps):
            on_step(
                step,
                {
                    "critic_loss": c_loss.detach(),
                    "actor_loss": a_loss.detach(),
                    "weight_mean": w.mean(),
                },
            )
    return actor, critic, critic_target
