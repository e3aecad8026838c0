"""Networks shared by every learner: a tanh-squashed Gaussian actor (and its residual form on a
frozen base policy) and an ensemble of Q critics.

The critics are one module holding all E members as stacked weight tensors, so the ensemble's
forward pass is a few batched matmuls (``torch.baddbmm``) instead of E separate MLPs: the
twin critics of SAC are E = 2, RLPD's ensemble is E = 10, and both cost one kernel per layer.
All initialisation draws from a ``torch.Generator`` that the caller passes (no global RNG).
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0  # the usual SAC clamp (CleanRL, SB3)
_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "gelu": nn.GELU, "silu": nn.SiLU}


def activation(name: str) -> nn.Module:
    """The named activation; ReLU in place (its input, a fresh layer output, is never needed
    again: the values are the same and one allocation per layer is saved)."""
    if name not in _ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; choose from {sorted(_ACTIVATIONS)}")
    return nn.ReLU(inplace=True) if name == "relu" else _ACTIVATIONS[name]()


def _uniform_(t: torch.Tensor, bound: float, gen: torch.Generator) -> None:
    with torch.no_grad():
        t.uniform_(-bound, bound, generator=gen)


def _scale(obs_scale, obs_dim: int) -> torch.Tensor:
    """Per-component input scale (the networks see ``obs / scale``); ones when not given."""
    s = (
        torch.ones(obs_dim)
        if obs_scale is None
        else torch.as_tensor(obs_scale, dtype=torch.float32)
    )
    if s.shape != (obs_dim,) or not (s > 0).all():
        raise ValueError(f"obs_scale must be {obs_dim} positive numbers")
    return s.clone()


def init_linear_(layer: nn.Linear, gen: torch.Generator, scale: float = 1.0) -> None:
    """PyTorch's default Linear init, U(-1/sqrt(fan_in), 1/sqrt(fan_in)), drawn from ``gen``."""
    bound = scale / math.sqrt(layer.in_features)
    _uniform_(layer.weight, bound, gen)
    _uniform_(layer.bias, bound, gen)


def mlp_trunk(width: int, hidden, act: str, gen: torch.Generator) -> tuple[nn.Sequential, int]:
    """Linear + activation per hidden size, initialised from ``gen``; and the output width."""
    layers: list[nn.Module] = []
    for h in hidden:
        lin = nn.Linear(width, h)
        init_linear_(lin, gen)
        layers += [lin, activation(act)]
        width = h
    return nn.Sequential(*layers), width


class Actor(nn.Module):
    """tanh-squashed Gaussian policy: ``forward(obs) -> (action, log_prob, deterministic_action)``.

    The log-std head starts at ``log_std_init`` with near-zero weights, so a freshly primed policy
    is near-deterministic and does not wander off its prior on the first online steps.

    ``chunk`` > 1 (Q-chunking): the ``act_dim`` outputs are ``chunk`` consecutive env actions,
    concatenated in time order; ``TorchPolicy`` runs them open-loop.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...] = (256, 256),
        act: str = "relu",
        log_std_init: float = -3.0,
        gen: torch.Generator | None = None,
        obs_scale=None,
        chunk: int = 1,
    ):
        super().__init__()
        if chunk < 1 or act_dim % chunk:
            raise ValueError(f"act_dim {act_dim} is not a whole number of {chunk}-step chunks")
        gen = gen if gen is not None else torch.Generator().manual_seed(0)
        self.register_buffer("obs_scale", _scale(obs_scale, obs_dim))
        self.trunk, width = mlp_trunk(obs_dim, hidden, act, gen)
        self.mean = nn.Linear(width, act_dim)
        self.log_std = nn.Linear(width, act_dim)
        init_linear_(self.mean, gen)
        # small weights: the log-std is ~log_std_init everywhere until training moves it
        init_linear_(self.log_std, gen, scale=1e-3)
        with torch.no_grad():
            self.log_std.bias.fill_(log_std_init)
        self.obs_dim, self.act_dim, self.chunk = obs_dim, act_dim, int(chunk)

    def dist_params(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.trunk(obs / self.obs_scale)
        # .float(): under bf16 autocast the heads' outputs come back to float32 for the
        # log-prob and the losses (a no-op, no copy, in float32)
        return self.mean(h).float(), self.log_std(h).float().clamp(LOG_STD_MIN, LOG_STD_MAX)

    def _noisy(self, obs: torch.Tensor, gen: torch.Generator | None):
        """(mean, log_std, eps, pre-tanh sample) for one draw of the noise from ``gen``."""
        mean, log_std = self.dist_params(obs)
        eps = torch.randn(mean.shape, generator=gen, dtype=mean.dtype, device=mean.device)
        return mean, log_std, eps, mean + log_std.exp() * eps

    def forward(
        self, obs: torch.Tensor, gen: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        mean, log_std, eps, pre = self._noisy(obs, gen)
        return torch.tanh(pre), squashed_log_prob(pre, eps, log_std), torch.tanh(mean)

    def sample(self, obs: torch.Tensor, gen: torch.Generator | None = None) -> torch.Tensor:
        """The action ``forward`` would draw from the same generator state, without its
        log-probability: acting needs only the action."""
        return torch.tanh(self._noisy(obs, gen)[3])

    def pre_tanh_mean(self, obs: torch.Tensor) -> torch.Tensor:
        """The Gaussian's mean before the squash: ``tanh`` of it is the deterministic action."""
        return self.mean(self.trunk(obs / self.obs_scale))

    @torch.no_grad()
    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.pre_tanh_mean(obs))


class ResidualActor(Actor):
    """Residual RL on a frozen base policy (Silver et al. 2018; Johannink et al. 2019): the
    pre-tanh mean is the base's plus a learned residual, ``a = tanh(mu_base(s) + mu_res(s) +
    sigma(s) eps)``, with the residual's own trunk and log-std head.

    The residual's mean layer starts at zero, so the policy starts as the base's deterministic
    action; the base's weights are frozen (no gradient, no optimiser state) and travel in the
    state dict under ``base.``. The log-probability is the squashed Gaussian's, as for ``Actor``.
    """

    def __init__(
        self,
        base: Actor,
        hidden: tuple[int, ...] = (256, 256),
        act: str = "relu",
        log_std_init: float = -3.0,
        gen: torch.Generator | None = None,
        obs_scale=None,
    ):
        super().__init__(
            base.obs_dim, base.act_dim, hidden, act, log_std_init, gen, obs_scale, base.chunk
        )
        with torch.no_grad():
            self.mean.weight.zero_()
            self.mean.bias.zero_()
        self.base = base.requires_grad_(False)

    def dist_params(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = super().dist_params(obs)
        with torch.no_grad():
            base = self.base.pre_tanh_mean(obs).float()
        return base + mean, log_std

    def pre_tanh_mean(self, obs: torch.Tensor) -> torch.Tensor:
        return self.base.pre_tanh_mean(obs) + super().pre_tanh_mean(obs)


def squashed_log_prob(pre: torch.Tensor, eps: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log pi(tanh(u)) for u = mean + std * eps, summed over action dims.

    Gaussian log-density minus the tanh Jacobian,
    log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)),
    the form that stays finite for large |u| (as in SpinningUp / CleanRL).
    """
    gauss = -0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)
    jac = 2.0 * (math.log(2.0) - pre - F.softplus(-2.0 * pre))
    return (gauss - jac).sum(-1)


class EnsembleLinear(nn.Module):
    """E independent linear layers applied to an (E, B, in) batch in one ``baddbmm``."""

    def __init__(self, n: int, in_f: int, out_f: int, gen: torch.Generator):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(n, in_f, out_f))
        self.bias = nn.Parameter(torch.empty(n, 1, out_f))
        bound = 1.0 / math.sqrt(in_f)
        _uniform_(self.weight, bound, gen)
        _uniform_(self.bias, bound, gen)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class EnsembleCritic(nn.Module):
    """E critics Q_i(s, a); ``forward(obs, act) -> (E, B)``. LayerNorm after each hidden layer is
    RLPD's fix for critic over-extrapolation when offline data dominates the replay."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        n: int = 2,
        hidden: tuple[int, ...] = (256, 256),
        act: str = "relu",
        layer_norm: bool = False,
        gen: torch.Generator | None = None,
        obs_scale=None,
    ):
        super().__init__()
        if n < 2:
            raise ValueError("the critic ensemble needs at least 2 members (twin Q)")
        gen = gen if gen is not None else torch.Generator().manual_seed(0)
        self.register_buffer("obs_scale", _scale(obs_scale, obs_dim))
        layers: list[nn.Module] = []
        width = obs_dim + act_dim
        for h in hidden:
            layers.append(EnsembleLinear(n, width, h, gen))
            if layer_norm:
                # no affine: a shared gain would couple the members
                layers.append(nn.LayerNorm(h, elementwise_affine=False))
            layers.append(activation(act))
            width = h
        layers.append(EnsembleLinear(n, width, 1, gen))
        self.net = nn.Sequential(*layers)
        self.n = n

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        x = torch.cat([obs / self.obs_scale, act], -1)
        return self.net(x.unsqueeze(0).expand(self.n, *x.shape)).squeeze(-1).float()


def polyak_(target: nn.Module | list, source: nn.Module | list, tau: float) -> None:
    """target <- (1 - tau) target + tau source, for all parameters in one foreach kernel (modules,
    or their parameter lists, which a hot loop keeps instead of walking the modules each call)."""
    tgt = target if isinstance(target, list) else list(target.parameters())
    src = source if isinstance(source, list) else list(source.parameters())
    with torch.no_grad():
        torch._foreach_lerp_(tgt, src, tau)
