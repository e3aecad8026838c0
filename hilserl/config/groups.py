"""The run config's groups, one dataclass each: what a phase of the run is handed. A field's
``help`` is its ``--help`` text; ``domain`` bounds a number; a field made with ``ref`` is a learner
setting a task preset may set (``None`` until resolved, its ``reference`` value by default);
``cli=False`` keeps a field off the command line."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from hilserl.core.seeding import CORR_SEEDS_PER_RUN, EVAL_SEED_START, TEST_SEED_START

DEFAULT_TASK = "hilserl/PusherReach-v0"
MAX_STEPS = 10_000_000  # bound on every step budget: what a run can finish


def opt(default: Any, help: str, **kw) -> Any:
    """A dataclass field carrying its help text (and ``domain``, ``reference``, ``cli`` ...)."""
    if isinstance(default, (list, dict, tuple)):
        return field(default_factory=lambda: type(default)(default), metadata={"help": help, **kw})
    return field(default=default, metadata={"help": help, **kw})


def ref(value: Any, help: str, **kw) -> Any:
    """A learner field a task preset may set: ``None`` until resolved, ``value`` by reference."""
    return opt(None, help, reference=value, **kw)


@dataclass
class TaskGroup:
    """task: what to learn, and where the corrections come from"""

    env_id: str = opt(
        DEFAULT_TASK,
        "task: a suite name or id (`hilserl tasks`), or 'module:SPEC' for a TaskSpec of your own",
        aliases=("--env",), sweep=False,
    )  # fmt: skip
    corrections_from: str = opt(
        "",
        "take the corrections from a Minari dataset (an id, found under MINARI_DATASETS_PATH, "
        "or a dataset folder) instead of the task's expert; --corr-episodes of its episodes",
    )


@dataclass
class BudgetGroup:
    """budgets: [task default] where not given"""

    corr_episodes: int | None = opt(
        None, "expert correction episodes (the only data the prior sees)",
        domain=(1, CORR_SEEDS_PER_RUN),
    )  # fmt: skip
    prior_steps: int | None = opt(
        None, "AWAC gradient steps on the corrections", domain=(1, MAX_STEPS)
    )
    hil_steps: int | None = opt(
        None, "online env steps for the HIL-SERL arm", domain=(1, MAX_STEPS)
    )
    scratch_steps: int | None = opt(
        None, "online env steps for the scratch arm", domain=(1, MAX_STEPS)
    )
    learning_starts: int | None = opt(
        None, "scratch arm: uniform-random warm-up steps before learning", domain=(0, MAX_STEPS)
    )


@dataclass
class PriorGroup:
    """prior: the AWAC prior trained on the corrections alone"""

    log_std_init: float | None = ref(
        -3.0,
        "initial actor log-std of the prior and HIL-SERL (small: a primed policy starts "
        "near-deterministic)", domain=(-20.0, 2.0),
    )  # fmt: skip
    awac_beta: float | None = ref(1.0, "AWAC advantage temperature beta", domain=(0, None, "open"))
    awac_max_weight: float | None = ref(
        20.0, "clip for AWAC's exp(A/beta) weights", domain=(0, None, "open")
    )
    awac_loss: Literal["mse", "loglik"] | None = ref(
        "mse",
        "AWAC actor regression: mse (weighted MSE on the deterministic action, the reference "
        "chapter's) or loglik (weighted log-likelihood, Nair et al.: the log-std learns too)",
    )
    prior_entropy: bool | None = ref(
        False, "entropy-consistent prior: the prior's TD target has online SAC's -alpha log pi term"
    )


@dataclass
class OnlineGroup:
    """online learner: networks and SAC, both arms"""

    hidden: list | None = ref(
        [256, 256], "hidden layer sizes of actor and critics", nargs="+", type=int
    )
    actor_hidden: list | None = ref(
        [], "the actor's own hidden layer sizes (the prior's, a residual's trunk and IBRL's "
        "proposal alike), the critics keeping --hidden; none: --hidden's", nargs="+", type=int,
    )  # fmt: skip
    activation: Literal["relu", "tanh", "elu", "gelu", "silu"] | None = ref(
        "relu", "hidden activation"
    )
    batch_size: int | None = ref(256, "minibatch size for every gradient step", domain=(1, 65_536))
    lr: float | None = ref(
        3e-4, "Adam learning rate (actor, critics, temperature)", domain=(0, 1.0, "open")
    )
    gamma: float | None = ref(0.99, "discount", domain=(0, 1, "open"))
    tau: float | None = ref(0.005, "Polyak rate of the target critics", domain=(0, 1, "lo-open"))
    alpha: float | None = ref(
        0.01, "SAC temperature (initial value when --auto-alpha)", domain=(0, None, "open")
    )
    auto_alpha: bool | None = ref(False, "tune the temperature towards --target-entropy")
    target_entropy: float | None = opt(
        None, "target entropy for --auto-alpha (default -|A|)", domain=(-1e3, 1e3)
    )
    n_step: int | None = ref(
        1, "multi-step backups: each transition spans up to N env steps (N-step TD targets, "
        "for the prior's corrections and online alike)", domain=(1, 100),
    )  # fmt: skip
    chunk: int | None = ref(
        1, "Q-chunking: the actor emits N consecutive actions, run open-loop; the critics score "
        "the chunk and back up N steps (the prior, both arms, and evaluation alike; with "
        "--residual or --ibrl, the prior's chunks)",
        domain=(1, 50),
    )  # fmt: skip
    utd: int | None = ref(
        1, "critic gradient steps per env step (update-to-data ratio)", domain=(1, 64)
    )
    actor_utd: int | None = ref(
        1, "actor (and temperature) gradient steps per env step, on the last of the --utd "
        "critic steps' batches (at most --utd); sac_bc's BC term decays per env step whatever "
        "it is", domain=(1, 64),
    )  # fmt: skip
    update: Literal["eager", "compiled", "auto"] | None = ref(
        "eager", "SAC's update: eager (the reference), compiled (one fused torch.compile'd "
        "function, the same update to float32 rounding, compiled once a process; sac and "
        "sac_bc, fp32, relu) or auto (compiled where it does what the run asks, else eager). "
        "auto and a preset's compiled give way to eager under --smoke and for flags the "
        "compiled update lacks (--residual, --ibrl, --chunk, awac, bf16, other activations)",
    )  # fmt: skip
    symmetric: bool | None = ref(
        False, "RLPD symmetric sampling: each batch half corrections, half online"
    )
    layer_norm: bool | None = ref(False, "LayerNorm after every hidden layer of the critics (RLPD)")
    n_critics: int | None = ref(2, "critic ensemble size E", domain=(1, 64))
    target_subset: int | None = opt(
        None, "TD target: min over a random subset of this many critics", domain=(1, 64)
    )
    actor_q: Literal["min", "mean"] | None = ref(
        "min", "actor's reduction of the ensemble: min (SAC) or mean (RLPD)"
    )
    actor_objective: Literal["sac", "awac", "sac_bc"] | None = ref("sac", "online actor objective")
    residual: bool | None = ref(
        False, "HIL-SERL's actor as residual RL on the frozen prior: tanh(prior mean + a learned "
        "residual), the residual's output layer zero at the start (scratch unaffected)",
    )  # fmt: skip
    ibrl: bool | None = ref(
        False, "IBRL: the frozen prior proposes an action beside HIL-SERL's actor; the one the "
        "critics value higher acts, is evaluated and bootstraps the TD target (scratch unaffected)",
    )  # fmt: skip
    bc_weight: float | None = ref(
        1.0, "sac_bc: initial weight of the BC term on corrections", domain=(0, 1e6)
    )
    bc_decay_steps: int | None = ref(
        5_000,
        "sac_bc: env steps (of actor updates) over which the BC weight decays to 0",
        domain=(1, MAX_STEPS),
    )


@dataclass
class InterventionGroup:
    """interventions: the expert (or you) taking over during HIL-SERL's online phase"""

    interventions: bool | None = ref(
        False,
        "live expert interventions during HIL-SERL online training: its steps go into both "
        "buffers and count as online samples (`--interventions human`: you take over, in a "
        "live window)",
    )
    intervene_patience: int | None = ref(
        5, "intervene after this many policy steps without the task's progress signal improving",
        domain=(1, 10_000),
    )  # fmt: skip
    intervene_steps: int | None = ref(
        10, "steps the expert drives once it takes over", domain=(1, 10_000)
    )
    intervene_min_metric: float | None = ref(
        0.03, "never intervene while the task's metric is below this", domain=(0, None),
        aliases=("--intervene-min-dist",),
    )  # fmt: skip
    intervene_mode: Literal["stall", "episode"] | None = ref(
        "stall",
        "scripted intervener's rule: stall (take over when progress stalls) or episode (HIL-SERL's "
        "operators: after --intervene-after policy steps, in a share of episodes that tapers "
        "from --intervene-prob to 0 over --intervene-taper online steps, drive "
        "--intervene-steps steps, once per episode)",
    )
    intervene_after: int | None = ref(
        25,
        "episode mode: policy steps before the takeover (0: from the first step)",
        domain=(0, 10_000),
    )
    intervene_prob: float | None = ref(
        1.0, "episode mode: share of episodes with a takeover at the start", domain=(0, 1)
    )
    intervene_taper: int | None = ref(
        10_000, "episode mode: online steps over which that share falls to 0", domain=(1, None)
    )
    intervener: Literal["scripted", "human"] = opt(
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


@dataclass
class RewardGroup:
    """reward: the env's, or a learned success classifier"""

    reward: Literal["", "dense", "sparse", "classifier", "oracle"] = opt(
        "",
        "dense or sparse (the task's env reward of that type) or classifier (a success "
        "classifier trained on labelled states rewards the learner; evaluation stays on true "
        "success, the sparse env) or oracle (the classifier pipeline with the true success as "
        "its verdict: the control that isolates what the learned reward costs) [the task's own]",
    )
    classifier_tau: float = opt(
        0.75,
        "classifier mode: success when P(success) > tau (HIL-SERL: 0.7-0.85)",
        domain=(0, 1, "open"),
    )
    classifier_steps: int = opt(
        3_000, "classifier mode: gradient steps per classifier training", domain=(1, MAX_STEPS)
    )
    classifier_extra: list = opt(
        [], "classifier mode: finished classifier runs whose online mistakes (with true labels) "
        "join the classifier's data (a second-round classifier)", nargs="*", sweep=False,
    )  # fmt: skip
    classifier_extra_kind: Literal["all", "false_positives"] = opt(
        "all",
        "--classifier-extra: which mistakes join: all (false positives as negatives and false "
        "negatives as positives) or false_positives (only the failure states it called "
        "successes, HIL-SERL's 'failure modes')",
    )


@dataclass
class EvalGroup:
    """evaluation: validation picks checkpoints, test gives every reported rate [task default]"""

    eval_interval: int | None = opt(None, "online steps between evaluations", domain=(1, MAX_STEPS))
    eval_episodes: int | None = opt(
        None, "validation rollouts per evaluation (the curve, the checkpoint choice)",
        domain=(1, 10_000),
    )  # fmt: skip
    test_episodes: int | None = opt(
        None, "test rollouts per final policy: every reported success rate", domain=(1, 100_000)
    )
    threshold: float | None = opt(
        None, "samples-to-threshold: eval mean final metric below this", domain=(0, None, "open")
    )
    success_radius: float | None = opt(
        None, "an episode succeeds when its final metric is below this", domain=(0, None, "open")
    )
    select: Literal["metric", "success"] | None = opt(
        None, "checkpoint choice on validation: lowest mean metric, or highest success rate "
        "with the metric breaking ties [task default]",
    )  # fmt: skip
    eval_seed_start: int = opt(EVAL_SEED_START, "first validation seed", domain=(0, 2**62))
    test_seed_start: int = opt(TEST_SEED_START, "first test seed", domain=(0, 2**62))


@dataclass
class SystemGroup:
    """system: where and how it runs (changes no number, but --torch-threads and --precision)"""

    out: str = opt("", "run directory (default runs/seed<SEED>)", sweep=False)
    device: str = opt("cpu", "torch device: cpu, cuda or cuda:N")
    precision: Literal["fp32", "bf16", "auto"] | None = ref(
        "fp32",
        "learners' matmul precision: fp32, bf16 (bfloat16 matmuls under autocast; float32 "
        "weights, optimiser, losses) or auto (bf16 where the hardware has it natively: AMX or "
        "AVX-512 BF16, a bf16 GPU; else fp32). A preset's compiled update gives way to eager "
        "where it resolves to bf16",
    )
    torch_threads: int = opt(
        1, "torch intra-op threads (1 per worker; results depend on it)", domain=(1, 256)
    )
    parallel_arms: bool | None = opt(
        None,
        "run the scratch arm in a second process beside prior and HIL-SERL (default: on; "
        "off under --smoke, whose few seconds of training cost less than a second process's "
        "start; the same numbers either way)",
    )
    smoke: bool = opt(False, "tiny budgets for a seconds-long end-to-end check")
    force: bool = opt(False, "overwrite a finished run in --out")
    resume: bool = opt(False, "continue an interrupted run in --out from its last saved state")
    extend: bool = opt(
        False, "continue the run in --out (finished or not) to a larger --hil-steps or "
        "--scratch-steps, from its end: the same numbers as a run made to the larger budget "
        "from the start; the old end's actors and metrics are kept in budget/",
    )  # fmt: skip
    video: bool = opt(False, "render HIL-SERL and scratch rollouts to video.mp4 at the end")
    rerun: bool = opt(False, "write a Rerun recording serl.rrd into the run directory")
    quiet: bool = opt(False, "no progress bars")
    save_at: list = opt(
        [], "also save each online arm's actor at these online steps, final and validation-best "
        "so far (budget curves: budget/<arm>_step<N>_final.pt, _best.pt)",
        nargs="*", type=int, sweep=False,
    )  # fmt: skip
