"""SAC's update as one pure function over flat tensors, compiled once per process.

``fused_update`` takes the flat parameters, the Adam state, the batch and the noise (drawn
outside, from the run's generator, in the order the eager ``SAC.update`` draws it) and returns
the new state: the critic step, the actor (and temperature) step when asked, the Polyak average.
Forward and backward are written out: the tanh-Gaussian actor with its log-probability in closed
form, the ensemble critic as ``baddbmm`` layers (LayerNorm without affine, ReLU), Adam and Polyak
as flat ops, so there is no autograd and no graph break, and Inductor fuses the element-wise work
between the matmuls. With a target subset only the drawn target members are evaluated (the
others' values are never used). ``FusedSAC`` is ``SAC`` with this update: the same modules,
optimisers and ``state_dict``, so a run resumes on either path (``--update``).
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import torch
from torch.nn import functional as F

from hilserl.learners.nets import LOG_STD_MAX, LOG_STD_MIN

HALF_LOG_2PI, LOG2 = 0.5 * math.log(2 * math.pi), math.log(2.0)
COMPILE_SECONDS: dict = {}  # spec -> seconds its first call took (compile, paid once a process)
_COMPILED: dict = {}


class State(NamedTuple):
    actor: torch.Tensor
    actor_m: torch.Tensor
    actor_v: torch.Tensor
    critic: torch.Tensor
    critic_m: torch.Tensor
    critic_v: torch.Tensor
    target: torch.Tensor
    log_alpha: torch.Tensor
    alpha_m: torch.Tensor
    alpha_v: torch.Tensor


@dataclass(frozen=True)
class Spec:
    """Everything the compiled graph specialises on (the compile cache's key)."""

    actor_shapes: tuple
    critic_shapes: tuple
    subset: int  # target members drawn (0: all)
    layer_norm: float  # LayerNorm's eps (0: none)
    actor_q: str
    update_actor: bool
    bc: bool
    auto_alpha: bool
    gamma: float
    tau: float
    betas: tuple
    adam_eps: float
    target_entropy: float
    batch: int
    corr_batch: int


def _views(flat: torch.Tensor, shapes) -> list[torch.Tensor]:
    out, off = [], 0
    for s in shapes:
        n = math.prod(s)
        out.append(flat[off : off + n].view(s))
        off += n
    return out


def _flat(grads) -> torch.Tensor:
    return torch.cat([g.reshape(-1) for g in grads])


def _adam(p, m, v, g, step, bc2, spec: Spec):
    """One Adam step, the eager optimisers' formula; ``step`` = -lr / (1 - b1^t)."""
    b1, b2 = spec.betas
    m = m + (1 - b1) * (g - m)
    v = v * b2 + (1 - b2) * g * g
    return p + step * (m / (v.sqrt() / bc2 + spec.adam_eps)), m, v


def _actor_fwd(p, x):
    """Trunk activations (input first), mean and raw log-std heads."""
    hs = [x]
    for w, b in zip(p[0:-4:2], p[1:-4:2], strict=True):
        hs.append(torch.relu(torch.addmm(b, hs[-1], w.t())))
    h = hs[-1]
    return hs, torch.addmm(p[-3], h, p[-4].t()), torch.addmm(p[-1], h, p[-2].t())


def _squash(mean, raw, eps):
    """a = tanh(mean + std eps) and its log-probability (``nets.squashed_log_prob``)."""
    log_std = raw.clamp(LOG_STD_MIN, LOG_STD_MAX)
    std = log_std.exp()
    pre = mean + std * eps
    jac = 2.0 * (LOG2 - pre - F.softplus(-2.0 * pre))
    logp = (-0.5 * eps * eps - log_std - HALF_LOG_2PI - jac).sum(-1)
    return torch.tanh(pre), logp, std


def _actor_bwd(p, hs, dmean, draw) -> list[torch.Tensor]:
    """Gradients of the actor's parameters (flat order) from those of its two heads."""
    h = hs[-1]
    head = [dmean.t() @ h, dmean.sum(0), draw.t() @ h, draw.sum(0)]
    dh = torch.addmm(dmean @ p[-4], draw, p[-2])
    trunk: list[torch.Tensor] = []
    for i in range(len(hs) - 1, 0, -1):
        dz = dh * (hs[i] > 0)
        trunk = [dz.t() @ hs[i - 1], dz.sum(0), *trunk]
        if i > 1:
            dh = dz @ p[2 * (i - 1)]
    return trunk + head


def _critic_fwd(c, x, ln: float):
    """Q (E, B), and each layer's input: x, then each hidden layer's pre-activation (after the
    LayerNorm), with the LayerNorms' 1/sigma."""
    e = c[0].shape[0]
    saved, rstds = [x.expand(e, *x.shape)], []
    h = saved[0]
    for w, b in zip(c[0:-2:2], c[1:-2:2], strict=True):
        z = torch.baddbmm(b, h, w)
        if ln:
            z = z - z.mean(-1, keepdim=True)
            rstd = torch.rsqrt(z.pow(2).mean(-1, keepdim=True) + ln)
            z = z * rstd
            rstds.append(rstd)
        saved.append(z)
        h = torch.relu(z)
    # the (H, 1) output layer as a product and a sum, not a bmm: MKL's batched GEMV runs at
    # ~1 GFLOP/s here, where Inductor fuses this into one reduction (benchmarks/profile_update)
    return (h * c[-2].transpose(1, 2)).sum(-1) + c[-1][..., 0], saved, rstds


def _critic_bwd(c, saved, rstds, dq, ln: float, act_dim: int = 0):
    """From dL/dQ (E, B): the weights' gradients (flat order), or with ``act_dim`` the summed
    gradient w.r.t. the action columns of the input (no weight gradients)."""
    g = dq.unsqueeze(-1)
    weights = not act_dim
    grads = [(torch.relu(saved[-1]) * g).sum(1).unsqueeze(-1), g.sum(1, keepdim=True)]
    dh = g * c[-2].transpose(1, 2)
    for i in range(len(saved) - 1, 0, -1):
        pre = saved[i]
        dz = dh * (pre > 0)
        if ln:
            mean_dz = dz.mean(-1, keepdim=True)
            dz = rstds[i - 1] * (dz - mean_dz - pre * (dz * pre).mean(-1, keepdim=True))
        w = c[2 * (i - 1)]
        if weights:
            prev = saved[0] if i == 1 else torch.relu(saved[i - 1])
            grads = [torch.bmm(prev.transpose(1, 2), dz), dz.sum(1, keepdim=True), *grads]
        if i > 1:
            dh = torch.bmm(dz, w.transpose(1, 2))
        elif not weights:
            return torch.bmm(dz, w[:, -act_dim:, :].transpose(1, 2)).sum(0)
    return grads


def _actor_step(spec: Spec, s: State, cp, obs, eps, cobs, cact, scal, sa, sc, alpha):
    """The actor's (and temperature's) step on the updated critic: new state, info."""
    ap = _views(s.actor, spec.actor_shapes)
    b = obs.shape[0]
    hs, mean, raw = _actor_fwd(ap, (torch.cat([obs, cobs]) if spec.bc else obs) / sa)
    a, logp, std = _squash(mean[:b], raw[:b], eps)
    q, saved, rstds = _critic_fwd(cp, torch.cat([obs / sc, a], -1), spec.layer_norm)
    if spec.actor_q == "min":
        qv, idx = q.min(0)
        members = torch.arange(q.shape[0], device=q.device).unsqueeze(1)
        dq = (members == idx.unsqueeze(0)).to(q.dtype) * (-1.0 / b)
    else:
        qv, dq = q.mean(0), torch.full_like(q, -1.0 / (b * q.shape[0]))
    da = _critic_bwd(cp, saved, rstds, dq, spec.layer_norm, a.shape[-1])
    loss = (alpha * logp - qv).mean()
    dlogp = alpha / b
    dpre = dlogp * 2.0 * a + da * (1.0 - a * a)
    clamp = (raw[:b] >= LOG_STD_MIN) & (raw[:b] <= LOG_STD_MAX)
    dmean, draw = dpre, (dpre * std * eps - dlogp) * clamp
    if spec.bc:  # lam * mean ||tanh(mean(s_c)) - a_c||^2 on the corrections batch
        tc = torch.tanh(mean[b:])
        r = tc - cact
        loss = loss + scal[6] * r.pow(2).sum(-1).mean()
        dmean = torch.cat([dpre, scal[6] * (2.0 / cobs.shape[0]) * r * (1.0 - tc * tc)])
        draw = torch.cat([draw, torch.zeros_like(cact)])
    grads = _flat(_actor_bwd(ap, hs, dmean, draw))
    new_a = _adam(s.actor, s.actor_m, s.actor_v, grads, scal[0], scal[1], spec)
    la, lm, lv = s.log_alpha, s.alpha_m, s.alpha_v
    if spec.auto_alpha:
        g = -(logp + spec.target_entropy).mean()
        la, lm, lv = _adam(la, lm, lv, g, scal[4], scal[5], spec)
    return (*new_a, la, lm, lv), [loss, -logp.mean(), alpha]


def fused_update(spec: Spec, s: State, obs, act, rew, nobs, term, eps1, perm, eps2, cobs, cact,
                 scal, sa, sc):  # fmt: skip
    """One SAC update, pure: (new State, info vector). ``scal``: the Adam step sizes and
    bias corrections (actor, critic, temperature) and the BC weight; ``sa``/``sc``: the actor's
    and the critic's input scales."""
    cp, tp = _views(s.critic, spec.critic_shapes), _views(s.target, spec.critic_shapes)
    alpha = s.log_alpha.exp()
    ln = spec.layer_norm
    _, nmean, nraw = _actor_fwd(_views(s.actor, spec.actor_shapes), nobs / sa)
    na, nlogp, _ = _squash(nmean, nraw, eps1)
    if spec.subset:  # the drawn members only: the others' values are never used
        tp = [t.index_select(0, perm[: spec.subset]) for t in tp]
    qt = _critic_fwd(tp, torch.cat([nobs / sc, na], -1), ln)[0]
    y = rew + spec.gamma * (1.0 - term) * (qt.min(0).values - alpha * nlogp)
    q, saved, rstds = _critic_fwd(cp, torch.cat([obs / sc, act], -1), ln)
    diff = q - y.unsqueeze(0)
    grads = _flat(_critic_bwd(cp, saved, rstds, diff * (2.0 / obs.shape[0]), ln))
    critic, cm, cv = _adam(s.critic, s.critic_m, s.critic_v, grads, scal[2], scal[3], spec)
    target = s.target + spec.tau * (critic - s.target)
    info = [diff.pow(2).mean(1).sum(), q.mean()]
    rest = (s.actor, s.actor_m, s.actor_v, s.log_alpha, s.alpha_m, s.alpha_v)
    if spec.update_actor:
        cp = _views(critic, spec.critic_shapes)
        rest, more = _actor_step(spec, s, cp, obs, eps2, cobs, cact, scal, sa, sc, alpha)
        info += more
    a, am, av, la, lm, lv = rest
    return State(a, am, av, critic, cm, cv, target, la, lm, lv), torch.stack(info)


def _step_(spec: Spec, s: State, *args) -> torch.Tensor:
    """``fused_update``, its new state written back into ``s``'s buffers (the modules' views)."""
    new, info = fused_update(spec, s, *args)
    n = 10 if spec.update_actor and spec.auto_alpha else 7 if spec.update_actor else 4
    for i in (3, 4, 5, 6, 0, 1, 2, 7, 8, 9)[:n]:
        s[i].copy_(new[i])
    return info


def cache_dir() -> Path:
    """Inductor's cache: the project's ignored ``.cache/`` (as ``eval/plots.py`` puts
    matplotlib's), so a compiled update is reused across processes."""
    repo = Path(__file__).resolve().parents[2]
    return (repo if (repo / "pyproject.toml").is_file() else Path.cwd()) / ".cache" / "inductor"


def compiled(spec: Spec):
    """The compiled ``_step_`` for ``spec``: made once a process, reused by every later run."""
    fn = _COMPILED.get(spec)
    if fn is None:
        # Inductor is imported here, not at the top: it adds seconds to every CLI start
        from torch._inductor.runtime.cache_dir_utils import default_cache_dir

        # torch writes its /tmp default into the environment once anything asks for the
        # cache; only a folder the user chose is kept
        got = os.environ.get("TORCHINDUCTOR_CACHE_DIR")
        if got is None or Path(got) == Path(default_cache_dir()).absolute():
            os.environ["TORCHINDUCTOR_CACHE_DIR"] = str(cache_dir())
        dyn = torch._dynamo.config
        dyn.recompile_limit = max(getattr(dyn, "recompile_limit", 8), 64)
        part = functools.partial(_step_, spec)
        fn = _COMPILED[spec] = torch.compile(part, fullgraph=True, dynamic=False)
    return fn
