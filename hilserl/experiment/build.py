"""Assembling the learners of a run from its config and its task: networks built from the env's
spaces, learner configs derived from the run config, replays, and the AWAC prior."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

from hilserl.config import RunConfig
from hilserl.core.errors import NumericalFault
from hilserl.core.seeding import stream_seed, torch_gen
from hilserl.core.system import resolve_precision
from hilserl.experiment.corrections import COLUMNS
from hilserl.learners.awac import AWACConfig, train_prior
from hilserl.learners.nets import Actor, EnsembleCritic, ResidualActor
from hilserl.learners.nstep import episodes_to_windows
from hilserl.learners.replay import Replay
from hilserl.learners.sac import SACConfig
from hilserl.tasks import TaskSpec


@dataclass(frozen=True)
class Dims:
    """What the learners need to know of a task: its sizes (from the spaces) and obs scale."""

    obs_dim: int
    act_dim: int
    obs_scale: tuple[float, ...] | None = None

    @classmethod
    def of(cls, spec: TaskSpec) -> Dims:
        env = spec.make_env()
        obs_space, act_space = env.observation_space, env.action_space
        env.close()
        if len(obs_space.shape or ()) != 1 or len(act_space.shape or ()) != 1:
            raise ValueError(
                f"{spec.env_id}: needs flat Box observations and actions, got "
                f"{obs_space} and {act_space}"
            )
        if not ((act_space.low == -1).all() and (act_space.high == 1).all()):
            raise ValueError(
                f"{spec.env_id}: actions must lie in [-1, 1] (the actor is tanh-squashed); wrap "
                "the env in gymnasium.wrappers.RescaleAction(env, -1, 1)"
            )
        scale = spec.obs_scale
        if scale is not None and len(scale) != obs_space.shape[0]:
            raise ValueError(
                f"{spec.name}: obs_scale has {len(scale)} entries, obs has {obs_space.shape[0]}"
            )
        return cls(int(obs_space.shape[0]), int(act_space.shape[0]), scale)


def make_nets(cfg: RunConfig, dims: Dims, stream: str) -> tuple[Actor, EnsembleCritic]:
    gen = torch_gen(cfg.seed, stream, "cpu")  # built on the CPU, then moved to cfg.device
    o, a, s = dims.obs_dim, dims.act_dim * cfg.chunk, dims.obs_scale  # --chunk: a whole chunk
    actor = Actor(o, a, cfg.actor_layers(), cfg.activation, cfg.log_std_init, gen, s, cfg.chunk)
    critic = EnsembleCritic(
        o, a, cfg.n_critics, tuple(cfg.hidden), cfg.activation, cfg.layer_norm, gen, s
    )
    return actor.to(cfg.device), critic.to(cfg.device)


def residual_actor(cfg: RunConfig, dims: Dims, base: Actor, stream: str) -> ResidualActor:
    """``--residual``: a residual actor on ``base`` (frozen, not copied), the run's architecture."""
    gen = torch_gen(cfg.seed, stream, "cpu")
    actor = ResidualActor(
        base, cfg.actor_layers(), cfg.activation, cfg.log_std_init, gen, dims.obs_scale
    )
    return actor.to(cfg.device)


def actor_shell(cfg: RunConfig, dims: Dims, primed: bool) -> torch.nn.Module:
    """An arm's deployed policy, for loading a state dict into: the actor, or for a primed arm a
    residual one (--residual) or IBRL's actor, proposal and critics (--ibrl)."""
    actor, critic = make_nets(cfg, dims, "eval/shell")
    if primed and cfg.residual:
        return residual_actor(cfg, dims, actor, "eval/shell")
    if primed and cfg.ibrl:
        from hilserl.learners.ibrl import ProposalPolicy

        return ProposalPolicy(actor, make_nets(cfg, dims, "eval/shell")[0], critic, cfg.actor_q)
    return actor


# the learner configs' keys are the run config's, except the one learning rate both nets share
_RENAMED = {
    "actor_lr": "lr",
    "critic_lr": "lr",
    "beta": "awac_beta",
    "max_weight": "awac_max_weight",
    "loss": "awac_loss",
}


def _derive(cls, groups, **fixed):
    """A learner's config from the run config's groups it reads (each field from its group)."""
    values = {k: v for g in groups for k, v in dataclasses.asdict(g).items()}
    names = [f.name for f in dataclasses.fields(cls) if f.name not in fixed]
    return cls(**{n: values[_RENAMED.get(n, n)] for n in names}, **fixed)


def sac_config(cfg: RunConfig) -> SACConfig:
    """Online SAC's config: the online group (and the prior's AWAC form, for --actor-objective
    awac), in the precision the system group resolves to."""
    precision = resolve_precision(cfg.precision, cfg.device)
    return _derive(SACConfig, (cfg.online, cfg.prior), precision=precision)


def awac_config(cfg: RunConfig) -> AWACConfig:
    """The AWAC prior's config: the prior group, the online group's optimiser and discount."""
    # entropy-consistent: the prior's critics learn the soft value online SAC continues from
    prior, online = cfg.prior, cfg.online
    alpha = online.alpha if prior.prior_entropy else 0.0
    precision = resolve_precision(cfg.precision, cfg.device)
    return _derive(AWACConfig, (prior, online), steps=cfg.prior_steps, alpha=alpha,
                   precision=precision)  # fmt: skip


def make_replay(
    cfg: RunConfig,
    dims: Dims,
    arm: str,
    corr: dict | None,
    online_capacity: int,
    extra_corr: int = 0,
) -> Replay:
    """A replay for one phase: the corrections pre-loaded (when given) in its permanent region,
    with ``extra_corr`` spare rows there for live interventions."""
    n = corr["obs"].shape[0] if corr is not None else 0
    rp = Replay(
        dims.obs_dim,
        dims.act_dim * cfg.chunk,
        n + extra_corr,
        online_capacity,
        seed=stream_seed(cfg.seed, f"{arm}/replay"),
        device=cfg.device,
    )
    if corr is not None:
        # n = 1: the rows as they are; --chunk H: H-step windows with the H actions as one
        corr = episodes_to_windows(corr, window_steps(cfg), cfg.gamma, cfg.chunk)
        rp.add_corrections(*(corr[k].to(cfg.device) for k in COLUMNS))
    return rp


def window_steps(cfg: RunConfig) -> int:
    """How many env steps one replay row spans: --n-step's N, or --chunk's H."""
    return max(cfg.n_step, cfg.chunk)


def check_finite(info: dict, phase: str, step: int) -> None:
    vals = torch.stack([v.float().reshape(()) for v in info.values()])
    if not torch.isfinite(vals).all():
        bad = [k for k, v in info.items() if not torch.isfinite(v).all()]
        raise NumericalFault(f"non-finite {', '.join(bad)} in phase {phase} at step {step}")


def build_prior(cfg: RunConfig, dims: Dims, corr: dict, on_step=None):
    """AWAC on the corrections alone. Returns (actor, critic, critic_target, loss history)."""
    actor, critic = make_nets(cfg, dims, "prior/init")
    hist: dict[str, list] = {"step": [], "critic_loss": [], "actor_loss": []}

    def log(step: int, info: dict) -> None:
        check_finite(info, "prior", step)
        hist["step"].append(step)
        hist["critic_loss"].append(float(info["critic_loss"]))
        hist["actor_loss"].append(float(info["actor_loss"]))
        if on_step is not None:
            on_step(step, info)

    actor, critic, critic_target = train_prior(
        make_replay(cfg, dims, "prior", corr, 0),
        actor,
        critic,
        awac_config(cfg),
        torch_gen(cfg.seed, "prior/sample", cfg.device),
        log,
    )
    return actor, critic, critic_target, hist


def memory_estimate(cfg: RunConfig, dims: Dims) -> dict[str, int]:
    """Bytes a run will hold at its peak, by part (float32 everywhere): the largest replay, the
    networks with their Adam moments and target copies, and one update's activations."""
    o, a, e = dims.obs_dim, dims.act_dim * cfg.chunk, cfg.n_critics
    width = 2 * o + a + 3
    extra = cfg.hil_steps if cfg.interventions else 0
    rows = max(cfg.corr_episodes * 1_000 + cfg.hil_steps + extra, cfg.scratch_steps)

    def mlp(sizes: list[int]) -> int:
        return sum(i * j + j for i, j in zip(sizes[:-1], sizes[1:], strict=True))

    actor = cfg.actor_layers()
    params = mlp([o, *actor, 2 * a]) + 2 * e * mlp([o + a, *cfg.hidden, 1])  # + target critics
    activations = cfg.batch_size * (sum(actor) + e * sum(cfg.hidden)) * 4  # fwd + bwd, roughly
    return {
        "replay": 4 * rows * width,
        "networks": 4 * params * 3,  # weights and two Adam moments
        "activations": 4 * activations,
    }


def check_memory(cfg: RunConfig, dims: Dims, fraction: float = 0.8) -> None:
    """Refuse, in one line and before anything is written, a run that cannot fit in memory."""
    import os

    need = memory_estimate(cfg, dims)
    try:
        have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return
    total = sum(need.values())
    if total > fraction * have:
        parts = ", ".join(f"{k} {v / 2**30:.1f} GiB" for k, v in need.items())
        raise ValueError(
            f"this run needs about {total / 2**30:.1f} GiB ({parts}); the machine has "
            f"{have / 2**30:.1f} GiB: lower --hidden, --actor-hidden, --n-critics, --batch-size "
            "or the budgets"
        )
