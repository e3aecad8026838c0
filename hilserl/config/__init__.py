"""The run config, in groups. Each group is a dataclass of its own, handed to the phase that reads
it (``cfg.online`` to the online loop, ``cfg.prior`` to the AWAC prior, ...); ``RunConfig`` is all
of them at once, a flat dataclass whose fields are the flags of ``hilserl run`` and the keys of
``config.json``. A field's ``help`` is its ``--help`` text; ``--help`` lists the groups.

Settings resolve in one place, ``RunConfig.resolved(spec)``, for every entry point (CLI, sweep,
``hilserl.api``, a notebook): a field given a value keeps it; a learner field left at ``None`` takes
the task's preset (``recommended``: the spec's typed overrides) or the reference setting (the
``reference=`` value below); a budget left at ``None`` takes the task's ``Budgets``.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from typing import Any, Literal

from hilserl.config.groups import (  # noqa: F401  (the groups, re-exported)
    DEFAULT_TASK,
    MAX_STEPS,
    BudgetGroup,
    EvalGroup,
    InterventionGroup,
    OnlineGroup,
    PriorGroup,
    RewardGroup,
    SystemGroup,
    TaskGroup,
    opt,
)
from hilserl.core.checks import (
    check_choices,
    check_compiler,
    check_device,
    check_domains,
    parse_overrides,
)
from hilserl.core.seeding import (  # noqa: F401  (seed_sets re-exported for callers)
    EVAL_SEED_START,
    check_seed_sets,
    seed_sets,
)

PRESETS = ("recommended", "reference")
ARMS = ("hil", "scratch")  # HIL-SERL (primed by the prior, corrections kept) and from scratch


GROUPS = {
    "task": TaskGroup, "budgets": BudgetGroup, "prior": PriorGroup, "online": OnlineGroup,
    "interventions": InterventionGroup, "reward": RewardGroup, "evaluation": EvalGroup,
    "system": SystemGroup,
}  # fmt: skip
# online flags the scratch arm may set for itself (--scratch-set); the rest have no meaning for
# an arm without corrections (symmetric, sac_bc's BC term, interventions) or are the run's
SCRATCH_FIELDS = (
    "log_std_init", "n_step", "chunk", "batch_size", "lr", "gamma", "tau", "alpha", "auto_alpha",
    "target_entropy", "utd", "actor_utd", "learning_starts", "layer_norm", "n_critics",
    "target_subset", "actor_q", "hidden", "actor_hidden", "activation",
)  # fmt: skip


@dataclass
class RunConfig(  # fields in --help order: dataclasses take the last base's first
    SystemGroup, EvalGroup, RewardGroup, InterventionGroup, OnlineGroup, PriorGroup, BudgetGroup,
    TaskGroup,
):  # fmt: skip
    """One HIL-SERL experiment: corrections -> AWAC prior -> online SAC, HIL-SERL vs scratch."""

    seed: int = opt(
        0, "training seed (networks, replay, online env, corrections)", domain=(0, 10**6)
    )
    arms: str = opt(
        "hil,scratch", "online arms to run, comma-separated (ablations may skip scratch)"
    )
    preset: Literal["", "recommended", "reference"] = opt(
        "", "recommended (the task's preset: its overrides of the learner fields not given) or "
        "reference (the reference chapter's setting) [the task's default]", sweep=False,
    )  # fmt: skip
    scratch_set: list = opt(
        [], "scratch arm only: FIELD=VALUE overrides, e.g. utd=2 auto_alpha=true log_std_init=-1 "
        "(its fields: " + ", ".join(SCRATCH_FIELDS) + ")", nargs="*", sweep=False,
    )  # fmt: skip
    # the scratch arm's own log-std (SAC's usual std ~1: it starts from nothing and must explore);
    # set through --scratch-set log_std_init=...
    scratch_log_std_init: float = opt(0.0, "", domain=(-20.0, 2.0), cli=False)
    swept: str = opt("", "", cli=False)  # set by `hilserl sweep`: the flag its group varies

    def group(self, name: str):
        """One group's fields as that group's dataclass: what a phase is handed."""
        cls = GROUPS[name]
        return cls(**{f.name: getattr(self, f.name) for f in dataclasses.fields(cls)})

    task_group = property(lambda self: self.group("task"))
    budgets = property(lambda self: self.group("budgets"))
    prior = property(lambda self: self.group("prior"))
    online = property(lambda self: self.group("online"))
    iv = property(lambda self: self.group("interventions"))
    reward_group = property(lambda self: self.group("reward"))
    evaluation = property(lambda self: self.group("evaluation"))
    system = property(lambda self: self.group("system"))

    def task(self):
        """The task's spec (hilserl.tasks.get of ``env_id``)."""
        from hilserl import tasks

        return tasks.get(self.env_id)

    def resolved(self, spec=None) -> RunConfig:
        """Every entry point's settings: the task preset's (or the reference) values for the
        learner fields left ``None``, task defaults for budgets, --smoke budgets, the out folder."""
        from hilserl.config.presets import apply_preset

        spec = spec if spec is not None else self.task()
        return apply_preset(dataclasses.replace(self), spec)

    def scratch_config(self) -> RunConfig:
        """The config the scratch arm runs with: its own log-std and --scratch-set overrides."""
        return dataclasses.replace(
            self,
            log_std_init=self.scratch_log_std_init,
            **parse_overrides(self.scratch_set, RunConfig, SCRATCH_FIELDS),
        )

    def actor_layers(self) -> tuple[int, ...]:
        """The actor's hidden sizes: --actor-hidden, or --hidden where that is empty."""
        return tuple(int(h) for h in (self.actor_hidden or self.hidden))

    def arm_list(self) -> list[str]:
        return [a.strip() for a in self.arms.split(",") if a.strip()]

    def validate(self) -> None:
        """Raise ValueError (one clear line) for nonsensical settings."""
        if any(getattr(self, f.name) is None and "reference" in f.metadata for f in fields()):
            return self.resolved().validate()  # the preset and task defaults first
        from hilserl.config.presets import validate

        check_domains(self)
        check_choices(self)
        arms = self.arm_list()
        if not arms or any(a not in ARMS for a in arms) or len(set(arms)) < len(arms):
            raise ValueError(f"--arms must name hil and/or scratch, got {self.arms!r}")
        if "hil" not in arms and (self.residual or self.ibrl):
            raise ValueError("--residual and --ibrl change HIL-SERL's arm: add hil to --arms")
        check_device(self.device)
        validate(self)
        check_seed_sets(self)
        check_compiler(self.update, self.device)  # last: it imports torch's inductor


def fields() -> tuple[dataclasses.Field, ...]:
    return dataclasses.fields(RunConfig)


def group_of(name: str) -> str | None:
    """The group a field belongs to (None: the run's own fields, seed, arms, ...)."""
    for g, cls in GROUPS.items():
        if name in {f.name for f in dataclasses.fields(cls)}:
            return g
    return None


def field_types() -> dict[str, Any]:
    return typing.get_type_hints(RunConfig)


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

    def validate(self) -> None:
        """Raise ValueError (one clear line) for a bad flag; needs no torch."""
        if self.policy not in ("random", "expert"):
            raise ValueError(f"--policy must be random or expert, got {self.policy!r}")
        if self.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {self.episodes}")
        if self.seed_start < 0:
            raise ValueError(f"--seed-start must be >= 0, got {self.seed_start}")
        if self.success_radius is not None and not self.success_radius > 0:
            raise ValueError(f"--success-radius must be > 0, got {self.success_radius}")
