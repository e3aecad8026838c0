"""Typed configs, one per command. Each field's ``help`` is its ``--help`` text; the resolved config
is written beside every run's results (``config.json``). The CLI builds its parser from these, so
tests and notebooks call ``run(RunConfig(...))`` with exactly the same knobs."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from hilserl.env import ENV_ID

# Seed layout, in one visible place. Every source of randomness derives from these ranges, which
# never overlap: correction episodes, the online training env, and the two held-out eval sets.
CORR_SEED_BASE = 1_000_000  # correction episode i of training seed s: BASE + 10_000 s + i
CORR_SEEDS_PER_RUN = 10_000
TRAIN_SEED_BASE = 2_000_000  # online env of training seed s: BASE + s
EVAL_SEED_START = 3_000_000  # validation rollouts: the learning curve and best-checkpoint choice
TEST_SEED_START = 4_000_000  # test rollouts: every reported success rate (never used to select)


# The recommended online fine-tuning setting, chosen from the measured ablation
# (benchmarks/ablation.py, README). The README's `Recommended:` line must match (tested).
RECOMMENDED = ["--utd", "4", "--actor-objective", "sac_bc"]


def opt(default: Any, help: str, **kw) -> Any:
    """A dataclass field carrying its help text."""
    if isinstance(default, (list, dict, tuple)):
        return field(default_factory=lambda: type(default)(default), metadata={"help": help, **kw})
    return field(default=default, metadata={"help": help, **kw})


@dataclass
class RunConfig:
    """One HIL-SERL experiment: corrections -> AWAC prior -> online SAC, HIL-SERL vs scratch."""

    # ---- experiment --------------------------------------------------------------------------
    seed: int = opt(0, "training seed: networks, replay sampling, online env and corrections")
    out: str = opt("", "run directory (default runs/seed<SEED>)")
    env_id: str = opt(ENV_ID, "gymnasium id of the task")
    corr_episodes: int = opt(60, "expert correction episodes (the only data the prior sees)")
    prior_steps: int = opt(5_000, "AWAC gradient steps on the corrections")
    hil_steps: int = opt(5_000, "online env steps for the HIL-SERL arm")
    scratch_steps: int = opt(10_000, "online env steps for the from-scratch arm")
    eval_interval: int = opt(1_000, "online steps between evaluations")
    eval_episodes: int = opt(30, "held-out rollouts pooled per evaluation")
    threshold: float = opt(0.10, "samples-to-threshold: eval mean final distance below this (m)")
    success_radius: float = opt(
        0.05, "an episode succeeds when its final distance is below this (m)"
    )
    eval_seed_start: int = opt(EVAL_SEED_START, "first validation seed (curve, checkpoint choice)")
    test_seed_start: int = opt(TEST_SEED_START, "first test seed (every reported success rate)")
    # ---- networks ----------------------------------------------------------------------------
    hidden: list = opt([256, 256], "hidden layer sizes of actor and critics", nargs="+", type=int)
    activation: str = opt("relu", "hidden activation: relu, tanh, elu, gelu, silu")
    log_std_init: float = opt(
        -3.0, "initial actor log-std (small: a primed policy starts near-deterministic)"
    )
    # ---- AWAC prior --------------------------------------------------------------------------
    awac_beta: float = opt(1.0, "AWAC advantage temperature beta")
    awac_max_weight: float = opt(20.0, "clip for AWAC's exp(A/beta) weights")
    # ---- online SAC (both arms) --------------------------------------------------------------
    batch_size: int = opt(256, "minibatch size for every gradient step")
    lr: float = opt(3e-4, "Adam learning rate (actor, critics, temperature)")
    gamma: float = opt(0.99, "discount")
    tau: float = opt(0.005, "Polyak rate of the target critics")
    alpha: float = opt(0.01, "SAC temperature (initial value when --auto-alpha)")
    auto_alpha: bool = opt(False, "tune the temperature towards --target-entropy")
    target_entropy: float | None = opt(None, "target entropy for --auto-alpha (default -|A|)")
    utd: int = opt(1, "critic gradient steps per env step (update-to-data ratio)")
    learning_starts: int = opt(1_000, "scratch arm: uniform-random warm-up steps before learning")
    # ---- stabilizers and objectives (issue: make online fine-tuning improve the prior) ------
    symmetric: bool = opt(
        False, "RLPD symmetric sampling: each batch half corrections, half online"
    )
    layer_norm: bool = opt(False, "LayerNorm after every hidden layer of the critics (RLPD)")
    n_critics: int = opt(2, "critic ensemble size E")
    target_subset: int | None = opt(
        None, "TD target: min over a random subset of this many critics"
    )
    actor_q: str = opt("min", "actor's reduction of the ensemble: min (SAC) or mean (RLPD)")
    actor_objective: str = opt("sac", "online actor objective: sac, awac, sac_bc")
    bc_weight: float = opt(1.0, "sac_bc: initial weight of the BC term on corrections")
    bc_decay_steps: int = opt(5_000, "sac_bc: actor updates over which the BC weight decays to 0")
    interventions: bool = opt(False, "live expert interventions during HIL-SERL online training")
    intervene_patience: int = opt(
        5, "intervene after this many steps without the distance improving"
    )
    intervene_steps: int = opt(10, "steps the expert drives once it takes over")
    intervene_min_dist: float = opt(0.03, "never intervene while the fingertip is this close (m)")
    arms: str = opt(
        "hil,scratch", "online arms to run, comma-separated (ablations may skip scratch)"
    )
    # ---- machinery ---------------------------------------------------------------------------
    device: str = opt("cpu", "torch device: cpu or cuda")
    torch_threads: int = opt(1, "torch intra-op threads (1 per worker; results depend on it)")
    parallel_arms: bool = opt(
        True,
        "run the scratch arm in a second process beside prior and "
        "HIL-SERL (same numbers; ~2x faster on 2 cores)",
    )
    smoke: bool = opt(False, "tiny budgets for a seconds-long end-to-end check")
    force: bool = opt(False, "overwrite a finished run in --out")
    resume: bool = opt(False, "continue an interrupted run in --out from its last saved state")
    video: bool = opt(False, "render HIL-SERL and scratch rollouts to video.mp4 at the end")
    rerun: bool = opt(False, "write a Rerun recording serl.rrd into the run directory")
    quiet: bool = opt(False, "no progress bars")
    swept: str = opt(
        "", "set by `hilserl sweep`: the flag this run's group varies (in metrics.json)"
    )

    def resolved(self) -> RunConfig:
        """Apply --smoke budgets and the default output folder."""
        c = dataclasses.replace(self)
        if c.smoke:
            c.corr_episodes = min(c.corr_episodes, 4)
            c.prior_steps = min(c.prior_steps, 200)
            c.hil_steps = min(c.hil_steps, 200)
            c.scratch_steps = min(c.scratch_steps, 200)
            c.eval_interval = min(c.eval_interval, 100)
            c.eval_episodes = min(c.eval_episodes, 5)
            c.learning_starts = min(c.learning_starts, 50)
            c.batch_size = min(c.batch_size, 64)
        if not c.out:
            c.out = f"runs/seed{c.seed}" + ("-smoke" if c.smoke else "")
        return c

    def arm_list(self) -> list[str]:
        return [a.strip() for a in self.arms.split(",") if a.strip()]

    def validate(self) -> None:
        """Raise ValueError (one clear line) for nonsensical settings."""
        positive = [
            "corr_episodes",
            "prior_steps",
            "hil_steps",
            "scratch_steps",
            "eval_interval",
            "eval_episodes",
            "batch_size",
            "utd",
            "n_critics",
            "torch_threads",
        ]
        for name in positive:
            if getattr(self, name) < 1:
                raise ValueError(
                    f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}"
                )
        for name in ["threshold", "success_radius", "lr", "alpha", "tau", "awac_beta"]:
            v = getattr(self, name)
            if not v > 0 or v != v or v == float("inf"):
                raise ValueError(f"--{name.replace('_', '-')} must be a finite number > 0, got {v}")
        if not 0 < self.gamma < 1:
            raise ValueError(f"--gamma must be in (0, 1), got {self.gamma}")
        if self.tau > 1:
            raise ValueError(f"--tau must be <= 1, got {self.tau}")
        budgets = {"hil": self.hil_steps, "scratch": self.scratch_steps}
        if self.eval_interval > min(budgets[a] for a in self.arm_list() if a in budgets):
            raise ValueError("--eval-interval is larger than an arm's online budget")
        if self.corr_episodes > CORR_SEEDS_PER_RUN:
            raise ValueError(f"--corr-episodes must be <= {CORR_SEEDS_PER_RUN}")
        if self.learning_starts < 0 or self.learning_starts >= self.scratch_steps:
            raise ValueError("--learning-starts must be >= 0 and below --scratch-steps")
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError("--hidden needs one or more positive sizes")
        if self.target_subset is not None and not 1 <= self.target_subset <= self.n_critics:
            raise ValueError("--target-subset must be between 1 and --n-critics")
        if self.actor_objective not in ("sac", "awac", "sac_bc"):
            raise ValueError(
                f"--actor-objective must be sac, awac or sac_bc, got {self.actor_objective!r}"
            )
        if self.actor_q not in ("min", "mean"):
            raise ValueError(f"--actor-q must be min or mean, got {self.actor_q!r}")
        if self.device not in ("cpu", "cuda") and not self.device.startswith("cuda:"):
            raise ValueError(f"--device must be cpu or cuda, got {self.device!r}")
        if self.intervene_patience < 1 or self.intervene_steps < 1:
            raise ValueError("--intervene-patience and --intervene-steps must be >= 1")
        arms = self.arm_list()
        if not arms or any(a not in ("hil", "scratch") for a in arms) or len(set(arms)) < len(arms):
            raise ValueError(f"--arms must name hil and/or scratch, got {self.arms!r}")
        check_seed_sets(self)
        check_env_id(self.env_id)


def check_env_id(env_id: str) -> None:
    """The id must be registered and have pusher_reach's spaces (the expert reads its obs)."""
    import gymnasium as gym

    from hilserl.env import ACT_DIM, OBS_DIM

    if env_id not in gym.registry:
        raise ValueError(
            f"unknown env id {env_id!r}; registered hilserl ids: "
            + ", ".join(k for k in gym.registry if k.startswith("hilserl/"))
        )
    env = gym.make(env_id)
    shapes = env.observation_space.shape, env.action_space.shape
    env.close()
    if shapes != ((OBS_DIM,), (ACT_DIM,)):
        raise ValueError(f"env {env_id!r} has obs/action shapes {shapes}, not pusher_reach's")


def seed_sets(cfg: RunConfig) -> dict[str, range]:
    corr0 = CORR_SEED_BASE + CORR_SEEDS_PER_RUN * cfg.seed
    return {
        "corrections": range(corr0, corr0 + cfg.corr_episodes),
        "training": range(TRAIN_SEED_BASE + cfg.seed, TRAIN_SEED_BASE + cfg.seed + 1),
        "validation": range(cfg.eval_seed_start, cfg.eval_seed_start + cfg.eval_episodes),
        "test": range(cfg.test_seed_start, cfg.test_seed_start + cfg.eval_episodes),
    }


def check_seed_sets(cfg: RunConfig) -> None:
    """Held-out eval seeds must never overlap correction or training seeds (or each other)."""
    if cfg.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {cfg.seed}")
    sets = seed_sets(cfg)
    names = list(sets)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            ra, rb = sets[a], sets[b]
            if max(ra.start, rb.start) < min(ra.stop, rb.stop):
                raise ValueError(
                    f"{a} seeds [{ra.start}, {ra.stop}) overlap {b} seeds [{rb.start}, {rb.stop});"
                    " choose --eval-seed-start/--test-seed-start outside the other ranges"
                )


@dataclass
class BaselineConfig:
    """Calibration: mean final distance, return and success of the random or expert policy."""

    policy: str = opt("random", "random or expert")
    episodes: int = opt(500, "episodes to roll out")
    seed_start: int = opt(EVAL_SEED_START, "first env seed")
    success_radius: float = opt(0.05, "success radius (m)")
    json: bool = opt(False, "print one JSON object instead of text")
