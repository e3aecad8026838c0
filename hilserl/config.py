"""Typed configs, one per command. Each field's ``help`` is its ``--help`` text; the resolved config
is written beside every run's results (``config.json``). The CLI builds its parser from these, so
tests and notebooks call ``run(RunConfig(...))`` with exactly the same knobs."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from hilserl.core.checks import ACTIVATIONS, check_device, check_domains, parse_overrides
from hilserl.core.seeding import (  # noqa: F401  (seed_sets re-exported for callers)
    CORR_SEEDS_PER_RUN,
    EVAL_SEED_START,
    TEST_SEED_START,
    check_seed_sets,
    seed_sets,
)
from hilserl.core.system import PRECISIONS

DEFAULT_TASK = "hilserl/PusherReach-v0"
PRESETS = ("recommended", "reference")
# online flags the scratch arm may set for itself (--scratch-set); the rest have no meaning for
# an arm without corrections (symmetric, sac_bc's BC term, interventions) or are the run's
SCRATCH_FIELDS = (
    "batch_size", "lr", "gamma", "tau", "alpha", "auto_alpha", "target_entropy", "utd",
    "learning_starts", "layer_norm", "n_critics", "target_subset", "actor_q", "hidden",
    "activation",
)  # fmt: skip
MAX_STEPS = 10_000_000  # bound on every step budget: what a run can finish
# fields that default to None and are filled from the task's spec (its Budgets, threshold, radius)
TASK_DEFAULTS = (
    "corr_episodes", "prior_steps", "hil_steps", "scratch_steps", "eval_interval",
    "eval_episodes", "learning_starts",
)  # fmt: skip


def opt(default: Any, help: str, **kw) -> Any:
    """A dataclass field carrying its help text."""
    if isinstance(default, (list, dict, tuple)):
        return field(default_factory=lambda: type(default)(default), metadata={"help": help, **kw})
    return field(default=default, metadata={"help": help, **kw})


@dataclass
class RunConfig:
    """One HIL-SERL experiment: corrections -> AWAC prior -> online SAC, HIL-SERL vs scratch."""

    # ---- experiment --------------------------------------------------------------------------
    seed: int = opt(
        0,
        "training seed: networks, replay sampling, online env and corrections",
        domain=(0, 1_000_000),
    )
    out: str = opt("", "run directory (default runs/seed<SEED>)", sweep=False)
    env_id: str = opt(
        DEFAULT_TASK,
        "task: a suite name or id (`hilserl tasks`), or 'module:SPEC' for a TaskSpec of your own",
        aliases=("--env",),
        sweep=False,
    )
    corr_episodes: int | None = opt(
        None,
        "expert correction episodes (the only data the prior sees) [task default]",
        domain=(1, CORR_SEEDS_PER_RUN),
    )
    prior_steps: int | None = opt(
        None, "AWAC gradient steps on the corrections [task default]", domain=(1, MAX_STEPS)
    )
    hil_steps: int | None = opt(
        None, "online env steps for the HIL-SERL arm [task default]", domain=(1, MAX_STEPS)
    )
    scratch_steps: int | None = opt(
        None, "online env steps for the from-scratch arm [task default]", domain=(1, MAX_STEPS)
    )
    eval_interval: int | None = opt(
        None, "online steps between evaluations [task default]", domain=(1, MAX_STEPS)
    )
    eval_episodes: int | None = opt(
        None, "held-out rollouts pooled per evaluation [task default]", domain=(1, 10_000)
    )
    threshold: float | None = opt(
        None,
        "samples-to-threshold: eval mean final metric below this [task default]",
        domain=(0, None, "open"),
    )
    success_radius: float | None = opt(
        None,
        "an episode succeeds when its final metric is below this [task default]",
        domain=(0, None, "open"),
    )
    eval_seed_start: int = opt(
        EVAL_SEED_START, "first validation seed (curve, checkpoint choice)", domain=(0, 2**62)
    )
    test_seed_start: int = opt(
        TEST_SEED_START, "first test seed (every reported success rate)", domain=(0, 2**62)
    )
    corrections_from: str = opt(
        "",
        "take the corrections from a Minari dataset (an id, or a dataset folder) instead of "
        "the task's expert; --corr-episodes of its episodes are used",
    )
    minari_root: str = opt("", "datasets folder for --corrections-from ids (default: Minari's)")
    # ---- networks ----------------------------------------------------------------------------
    hidden: list = opt([256, 256], "hidden layer sizes of actor and critics", nargs="+", type=int)
    activation: str = opt("relu", "hidden activation: relu, tanh, elu, gelu, silu")
    log_std_init: float = opt(
        -3.0,
        "initial actor log-std of the prior and HIL-SERL (small: a primed policy starts "
        "near-deterministic)",
        domain=(-20.0, 2.0),
    )
    # ---- AWAC prior --------------------------------------------------------------------------
    awac_beta: float = opt(1.0, "AWAC advantage temperature beta", domain=(0, None, "open"))
    awac_max_weight: float = opt(
        20.0, "clip for AWAC's exp(A/beta) weights", domain=(0, None, "open")
    )
    awac_loss: str = opt(
        "mse",
        "AWAC actor regression: mse (weighted MSE on the deterministic action, the reference "
        "chapter's) or loglik (weighted log-likelihood, Nair et al.: the log-std learns too)",
    )
    prior_entropy: bool = opt(
        False,
        "entropy-consistent prior: the prior's TD target has online SAC's -alpha log pi term",
    )
    # ---- online SAC (both arms) --------------------------------------------------------------
    batch_size: int = opt(256, "minibatch size for every gradient step", domain=(1, 65_536))
    lr: float = opt(
        3e-4, "Adam learning rate (actor, critics, temperature)", domain=(0, 1.0, "open")
    )
    gamma: float = opt(0.99, "discount", domain=(0, 1, "open"))
    tau: float = opt(0.005, "Polyak rate of the target critics", domain=(0, 1, "lo-open"))
    alpha: float = opt(
        0.01, "SAC temperature (initial value when --auto-alpha)", domain=(0, None, "open")
    )
    auto_alpha: bool = opt(False, "tune the temperature towards --target-entropy")
    target_entropy: float | None = opt(
        None, "target entropy for --auto-alpha (default -|A|)", domain=(-1e3, 1e3)
    )
    utd: int = opt(1, "critic gradient steps per env step (update-to-data ratio)", domain=(1, 64))
    learning_starts: int | None = opt(
        None,
        "scratch arm: uniform-random warm-up steps before learning [task default]",
        domain=(0, MAX_STEPS),
    )
    # ---- stabilizers and objectives (issue: make online fine-tuning improve the prior) ------
    symmetric: bool = opt(
        False, "RLPD symmetric sampling: each batch half corrections, half online"
    )
    layer_norm: bool = opt(False, "LayerNorm after every hidden layer of the critics (RLPD)")
    n_critics: int = opt(2, "critic ensemble size E", domain=(1, 64))
    target_subset: int | None = opt(
        None, "TD target: min over a random subset of this many critics", domain=(1, 64)
    )
    actor_q: str = opt("min", "actor's reduction of the ensemble: min (SAC) or mean (RLPD)")
    actor_objective: str = opt("sac", "online actor objective: sac, awac, sac_bc")
    bc_weight: float = opt(
        1.0, "sac_bc: initial weight of the BC term on corrections", domain=(0, 1e6)
    )
    bc_decay_steps: int = opt(
        5_000, "sac_bc: actor updates over which the BC weight decays to 0", domain=(1, MAX_STEPS)
    )
    interventions: bool = opt(
        False,
        "live expert interventions during HIL-SERL online training: its steps go into both "
        "buffers and count as online samples (`--interventions human`: you take over, in a "
        "live window)",
    )
    intervene_patience: int = opt(
        5,
        "intervene after this many policy steps without the task's progress signal improving",
        domain=(1, 10_000),
    )
    intervene_steps: int = opt(10, "steps the expert drives once it takes over", domain=(1, 10_000))
    intervene_min_dist: float = opt(
        0.03, "never intervene while the task's metric is below this", domain=(0, None)
    )
    intervener: str = opt(
        "scripted",
        "who intervenes: scripted (the task's expert behind the stall rule) or human (you, in "
        "a live window: `--interventions human` is short for --interventions --intervener human)",
    )
    human_speed: float = opt(
        1.0, "human intervener: the window's pace, x real time (0: as fast as it goes)",
        domain=(0, 100),
    )  # fmt: skip
    human_replay: str = opt(
        "", "human intervener: replay the recorded session of this finished run (no window)"
    )
    # ---- the reward (issue: HIL-SERL's learned reward) ---------------------------------------
    reward: str = opt(
        "",
        "dense or sparse (the task's env reward of that type) or classifier (a success "
        "classifier trained on labelled states rewards the learner; evaluation stays on true "
        "success, the sparse env) or oracle (the classifier pipeline with the true success as "
        "its verdict: the control that isolates what the learned reward costs) [the task's own]",
    )
    classifier_tau: float = opt(
        0.75, "classifier mode: success when P(success) > tau (HIL-SERL: 0.7-0.85)",
        domain=(0, 1, "open"),
    )  # fmt: skip
    classifier_steps: int = opt(
        3_000, "classifier mode: gradient steps per classifier training", domain=(1, MAX_STEPS)
    )
    classifier_extra: list = opt(
        [],
        "classifier mode: finished classifier runs whose online mistakes (with true labels) "
        "join the classifier's data (a second-round classifier)",
        nargs="*",
        sweep=False,
    )
    classifier_extra_kind: str = opt(
        "all",
        "--classifier-extra: which mistakes join: all (false positives as negatives and false "
        "negatives as positives) or false_positives (only the failure states it called "
        "successes, HIL-SERL's 'failure modes')",
    )
    arms: str = opt(
        "hil,scratch", "online arms to run, comma-separated (ablations may skip scratch)"
    )
    # ---- the scratch arm's own setting ------------------------------------------------------
    scratch_log_std_init: float = opt(
        0.0,
        "scratch arm's initial actor log-std (SAC's usual std ~1: it starts from nothing and "
        "must explore)",
        domain=(-20.0, 2.0),
    )
    scratch_set: list = opt(
        [],
        "scratch arm only: FIELD=VALUE overrides of the online flags, e.g. utd=2 "
        "auto_alpha=true (the flags it can take: " + ", ".join(SCRATCH_FIELDS) + ")",
        nargs="*",
        sweep=False,
    )
    preset: str = opt(
        "",
        "flag preset: recommended (the task's recommended flags, applied before the ones "
        "given, so given flags win) or reference (the flag defaults: the reference "
        "chapter's setting) [task default]",
        sweep=False,
    )
    # ---- machinery ---------------------------------------------------------------------------
    device: str = opt("cpu", "torch device: cpu or cuda")
    precision: str = opt(
        "fp32",
        "learners' matmul precision: fp32, bf16 (bfloat16 matmuls under autocast; float32 "
        "weights, optimiser, losses) or auto (bf16 where the hardware has it natively: AMX or "
        "AVX-512 BF16, a bf16 GPU; else fp32)",
    )
    torch_threads: int = opt(
        1, "torch intra-op threads (1 per worker; results depend on it)", domain=(1, 256)
    )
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
    save_at: list = opt(
        [],
        "also save each online arm's actor at these online steps, final and validation-best "
        "so far (budget curves: budget/<arm>_step<N>_final.pt, _best.pt); changes no number",
        nargs="*",
        type=int,
        sweep=False,
    )
    swept: str = opt(
        "", "set by `hilserl sweep`: the flag this run's group varies (in metrics.json)"
    )

    def task(self):
        """The task's spec (hilserl.tasks.get of ``env_id``)."""
        from hilserl import tasks

        return tasks.get(self.env_id)

    def resolved(self, spec=None) -> RunConfig:
        """Fill task defaults from the spec, apply --smoke budgets and the default out folder."""
        c = dataclasses.replace(self)
        spec = spec if spec is not None else c.task()
        for name in TASK_DEFAULTS:
            if getattr(c, name) is None:
                setattr(c, name, getattr(spec.budgets, name))
        if c.threshold is None:
            c.threshold = spec.threshold
        if c.success_radius is None:
            c.success_radius = spec.success_radius
        if c.smoke:
            c.corr_episodes = min(c.corr_episodes, 4)
            c.prior_steps = min(c.prior_steps, 200)
            c.hil_steps = min(c.hil_steps, 200)
            c.scratch_steps = min(c.scratch_steps, 200)
            c.eval_interval = min(c.eval_interval, 100)
            c.eval_episodes = min(c.eval_episodes, 5)
            c.learning_starts = min(c.learning_starts, 50)
            c.batch_size = min(c.batch_size, 64)
            c.classifier_steps = min(c.classifier_steps, 200)
        if not c.out:
            c.out = f"runs/seed{c.seed}" + ("-smoke" if c.smoke else "")
        return c

    def scratch_config(self) -> RunConfig:
        """The config the scratch arm runs with: its own log-std and --scratch-set overrides."""
        return dataclasses.replace(
            self,
            log_std_init=self.scratch_log_std_init,
            **parse_overrides(self.scratch_set, RunConfig, SCRATCH_FIELDS),
        )

    def arm_list(self) -> list[str]:
        return [a.strip() for a in self.arms.split(",") if a.strip()]

    def validate(self) -> None:
        """Raise ValueError (one clear line) for nonsensical settings (of a resolved config)."""
        if any(getattr(self, k) is None for k in (*TASK_DEFAULTS, "threshold", "success_radius")):
            return self.resolved().validate()  # task defaults first
        check_domains(self)
        arms = self.arm_list()
        if not arms or any(a not in ("hil", "scratch") for a in arms) or len(set(arms)) < len(arms):
            raise ValueError(f"--arms must name hil and/or scratch, got {self.arms!r}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"--activation must be one of {', '.join(ACTIVATIONS)}, got {self.activation!r}"
            )
        check_device(self.device)
        if self.precision not in PRECISIONS:
            raise ValueError(f"--precision must be fp32, bf16 or auto, got {self.precision!r}")
        budgets = {"hil": self.hil_steps, "scratch": self.scratch_steps}
        if self.eval_interval > min(budgets[a] for a in self.arm_list() if a in budgets):
            raise ValueError("--eval-interval is larger than an arm's online budget")
        if self.learning_starts >= self.scratch_steps:
            raise ValueError("--learning-starts must be >= 0 and below --scratch-steps")
        if (
            not self.hidden
            or min(self.hidden) < 1
            or max(self.hidden) > 4096
            or len(self.hidden) > 8
        ):
            raise ValueError("--hidden needs 1 to 8 layer sizes, each in [1, 4096]")
        if self.target_subset is not None and not 1 <= self.target_subset <= self.n_critics:
            raise ValueError("--target-subset must be between 1 and --n-critics")
        if self.actor_objective not in ("sac", "awac", "sac_bc"):
            raise ValueError(
                f"--actor-objective must be sac, awac or sac_bc, got {self.actor_objective!r}"
            )
        if self.actor_q not in ("min", "mean"):
            raise ValueError(f"--actor-q must be min or mean, got {self.actor_q!r}")
        if self.awac_loss not in ("mse", "loglik"):
            raise ValueError(f"--awac-loss must be mse or loglik, got {self.awac_loss!r}")
        if self.reward not in ("", "dense", "sparse", "classifier", "oracle"):
            raise ValueError(
                f"--reward must be dense, sparse, classifier or oracle, got {self.reward!r}"
            )
        if self.intervener not in ("scripted", "human"):
            raise ValueError(f"--intervener must be scripted or human, got {self.intervener!r}")
        if self.intervener == "human" and not self.interventions:
            raise ValueError("--intervener human needs --interventions")
        if self.human_replay and self.intervener != "human":
            raise ValueError("--human-replay needs --interventions human")
        if self.classifier_extra_kind not in ("all", "false_positives"):
            raise ValueError(
                "--classifier-extra-kind must be all or false_positives, got "
                f"{self.classifier_extra_kind!r}"
            )
        if self.classifier_extra and self.reward != "classifier":
            raise ValueError("--classifier-extra needs --reward classifier")
        if self.preset not in ("", *PRESETS):
            raise ValueError(f"--preset must be one of {', '.join(PRESETS)}, got {self.preset!r}")
        check_seed_sets(self)
        if any(not 1 <= n <= MAX_STEPS for n in self.save_at):
            raise ValueError(f"--save-at steps must be in [1, {MAX_STEPS}], got {self.save_at}")
        if self.scratch_set:
            sc = self.scratch_config()
            if sc.target_subset is not None and not 1 <= sc.target_subset <= sc.n_critics:
                raise ValueError("--scratch-set: target_subset must be between 1 and n_critics")
            check_domains(sc, prefix="--scratch-set ")


@dataclass
class BaselineConfig:
    """Calibration: mean final distance, return and success of the random or expert policy."""

    policy: str = opt("random", "random or expert")
    env_id: str = opt(
        DEFAULT_TASK, "task (a suite name or id, or 'module:SPEC')", aliases=("--env",)
    )
    episodes: int = opt(500, "episodes to roll out")
    seed_start: int = opt(EVAL_SEED_START, "first env seed")
    success_radius: float | None = opt(None, "success radius [task default]")
    json: bool = opt(False, "print one JSON object instead of text")
