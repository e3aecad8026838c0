"""``FusedSAC``: ``SAC`` whose update is the compiled ``fused.fused_update``.

The modules, the optimisers and ``state_dict`` are ``SAC``'s, and the update draws from the run's
generator what the eager one draws, in the same order; so a run resumes on either path, and one
update of each from the same state agrees to float32 rounding (``tests/test_fused.py``).
"""

from __future__ import annotations

import math
import time

import torch
from torch import nn

from hilserl.learners.fused import COMPILE_SECONDS, Spec, State, compiled
from hilserl.learners.nets import EnsembleLinear
from hilserl.learners.replay import Batch
from hilserl.learners.sac import SAC


def _flatten_(params: list) -> torch.Tensor:
    """One buffer holding ``params``, which become views into it (as ``FlatAdam`` does)."""
    flat = torch.cat([p.detach().reshape(-1) for p in params])
    off = 0
    for p in params:
        p.data = flat[off : off + p.numel()].view_as(p)
        off += p.numel()
    return flat


def _check(sac: SAC) -> float:
    """Refuse what the fused update does not do; LayerNorm's eps (0: none)."""
    c = sac.cfg
    if c.actor_objective == "awac" or c.precision != "fp32":
        raise ValueError("--update compiled does sac and sac_bc in fp32; use --update eager")
    mods = [*sac.actor.trunk, *sac.critic.net]
    ok = (nn.Linear, EnsembleLinear, nn.ReLU, nn.LayerNorm)
    if not all(isinstance(m, ok) for m in mods):
        raise ValueError("--update compiled needs --activation relu; use --update eager")
    lns = [m for m in mods if isinstance(m, nn.LayerNorm)]
    return float(lns[0].eps) if lns else 0.0


class FusedSAC(SAC):
    """``SAC`` whose ``update`` is the compiled ``fused_update`` (same modules, optimisers and
    ``state_dict``; the same generator draws in the same order)."""

    def __init__(self, actor, critic, critic_target, cfg, gen):
        super().__init__(actor, critic, critic_target, cfg, gen)
        self._ln = _check(self)
        self._target_flat = _flatten_(self._target_params)
        dev = self.log_alpha.device
        if self.alpha_opt is not None:  # torch's Adam state, made now instead of at its 1st step
            st = self.alpha_opt.state[self.log_alpha]
            if not st:
                st.update(step=torch.zeros(()), exp_avg=torch.zeros((), device=dev),
                          exp_avg_sq=torch.zeros((), device=dev))  # fmt: skip
        self._no_alpha = (torch.zeros((), device=dev), torch.zeros((), device=dev))
        self.compile_s = 0.0

    def _state(self) -> State:
        ao, co = self.actor_opt, self.critic_opt
        if self.alpha_opt is not None:
            st = self.alpha_opt.state[self.log_alpha]
            am, av = st["exp_avg"], st["exp_avg_sq"]
        else:
            am, av = self._no_alpha
        return State(ao.flat, ao.m, ao.v, co.flat, co.m, co.v, self._target_flat,
                     self.log_alpha.detach(), am, av)  # fmt: skip

    def _spec(self, b: int, bc: int, update_actor: bool) -> Spec:
        c, e = self.cfg, self.critic.n
        sub = c.target_subset if c.target_subset is not None and c.target_subset < e else 0
        opts = (self.actor_opt, self.critic_opt)
        shapes = [tuple(tuple(p.shape) for p in o.params) for o in opts]
        return Spec(*shapes, sub, self._ln, c.actor_q, update_actor, bc > 0, c.auto_alpha,
                    c.gamma, c.tau, self.critic_opt.betas, self.critic_opt.eps,
                    float(self.target_entropy), b, bc)  # fmt: skip

    def _scalars(self, update_actor: bool, lam: float) -> torch.Tensor:
        def adam_step(opt) -> list[float]:
            opt.t += 1
            b1, b2 = opt.betas
            return [-opt.lr / (1 - b1**opt.t), math.sqrt(1 - b2**opt.t)]

        vals = [0.0, 0.0, *adam_step(self.critic_opt), 0.0, 0.0, lam]
        if update_actor:
            vals[0:2] = adam_step(self.actor_opt)
            if self.alpha_opt is not None:  # torch.optim.Adam's single-tensor step
                st, g = self.alpha_opt.state[self.log_alpha], self.alpha_opt.param_groups[0]
                st["step"] += 1
                t, (b1, b2) = float(st["step"]), g["betas"]
                vals[4:6] = [-g["lr"] / (1 - b1**t), (1 - b2**t) ** 0.5]
        return torch.tensor(vals, device=self.log_alpha.device)

    def _noise(self, shape, update_actor: bool, dtype, device):
        gen, e, sub = self.gen, self.critic.n, self.cfg.target_subset
        if sub is not None and sub < e:  # eager's order: eps', the members, then eps
            eps1 = torch.randn(shape, generator=gen, dtype=dtype, device=device)
            perm = torch.randperm(e, generator=gen, device=gen.device)
            if not update_actor:
                return eps1, perm, None
            return eps1, perm, torch.randn(shape, generator=gen, dtype=dtype, device=device)
        # one call where it draws what two would (CPU normals come in blocks of 16)
        if update_actor and device.type == "cpu" and math.prod(shape) % 16 == 0:
            eps = torch.randn((2, *shape), generator=gen, dtype=dtype, device=device)
            return eps[0], None, eps[1]
        eps1 = torch.randn(shape, generator=gen, dtype=dtype, device=device)
        if not update_actor:
            return eps1, None, None
        return eps1, None, torch.randn(shape, generator=gen, dtype=dtype, device=device)

    def update(
        self, batch: Batch, update_actor: bool = True, corr_batch: Batch | None = None
    ) -> dict[str, torch.Tensor]:
        """One gradient step, as ``SAC.update`` (the same info keys), compiled."""
        c = self.cfg
        bc = c.actor_objective == "sac_bc" and corr_batch is not None and update_actor
        lam = self._bc_weight() if bc else 0.0
        cobs, cact = (corr_batch.obs, corr_batch.action) if bc and lam > 0 else (None, None)
        shape, ref = batch.action.shape, batch.action
        eps1, perm, eps2 = self._noise(shape, update_actor, ref.dtype, ref.device)
        spec = self._spec(shape[0], 0 if cobs is None else cobs.shape[0], update_actor)
        fn, new = compiled(spec), spec not in COMPILE_SECONDS
        t0 = time.perf_counter()
        scal = self._scalars(update_actor, lam)
        with torch.no_grad():
            vec = fn(self._state(), batch.obs, batch.action, batch.reward, batch.next_obs,
                     batch.terminated, eps1, perm, eps2, cobs, cact, scal,
                     self.actor.obs_scale, self.critic.obs_scale)  # fmt: skip
        if new:
            COMPILE_SECONDS[spec] = time.perf_counter() - t0
            self.compile_s += COMPILE_SECONDS[spec]
        info = {"losses/critic": vec[0], "charts/q_mean": vec[1]}
        if update_actor:
            self.actor_updates += 1
            info["charts/bc_weight"] = torch.tensor(lam, device=ref.device)
            info.update({"losses/actor": vec[2], "charts/entropy": vec[3], "charts/alpha": vec[4]})
        return info
