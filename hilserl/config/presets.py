"""Resolving a run config, in one place for every entry point, and checking it.

Order: a value given (flag, ``--config`` file, keyword) wins; a learner field left ``None`` takes
the task's preset (``TaskSpec.recommended``, typed overrides) under ``preset="recommended"``, else
its ``reference=`` value; budgets and evaluation sizes left ``None`` take the task's ``Budgets``.
"""

from __future__ import annotations

import copy
from typing import Any

from hilserl.config import MAX_STEPS, PRESETS, RunConfig, fields
from hilserl.core.checks import check_domains
from hilserl.core.system import resolve_precision

# fields that default to None and are filled from the task's spec (its Budgets)
TASK_DEFAULTS = (
    "corr_episodes", "prior_steps", "hil_steps", "scratch_steps", "eval_interval",
    "eval_episodes", "test_episodes", "learning_starts",
)  # fmt: skip
SMOKE = {
    "corr_episodes": 4, "prior_steps": 200, "hil_steps": 200, "scratch_steps": 200,
    "eval_interval": 100, "eval_episodes": 5, "test_episodes": 5, "learning_starts": 50,
    "batch_size": 64, "classifier_steps": 200,
}  # fmt: skip


def presettable() -> dict[str, Any]:
    """The fields a preset may set, with their reference values."""
    return {f.name: f.metadata["reference"] for f in fields() if "reference" in f.metadata}


def preset_values(spec, preset: str) -> dict[str, Any]:
    """The learner settings of one of a task's presets (every presettable field)."""
    values = copy.deepcopy(presettable())
    if preset == "recommended":
        given = dict(spec.recommended)
        unknown = sorted(set(given) - set(values))
        if unknown:
            raise ValueError(
                f"task {spec.name!r}: its preset sets {', '.join(unknown)}, which a preset "
                f"cannot set (it may set: {', '.join(values)})"
            )
        values |= copy.deepcopy(given)
    return values


def preset_flags(spec) -> list[str]:
    """The task's recommended preset as the `hilserl run` flags that give it (for the docs)."""
    out: list[str] = []
    for name, v in spec.recommended.items():
        flag = "--" + name.replace("_", "-")
        if isinstance(v, bool):
            out.append(flag if v else "--no-" + flag[2:])
        elif isinstance(v, (list, tuple)):
            out += [flag, *map(str, v)]
        else:
            out += [flag, str(v)]
    return out


def apply_preset(c: RunConfig, spec) -> RunConfig:
    """Fill ``c`` (a copy) in place: preset, task defaults, --smoke budgets, the out folder."""
    preset = c.preset or spec.default_preset
    if preset not in PRESETS:
        raise ValueError(f"--preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    c.preset = preset
    update_given = c.update is not None
    for name, v in preset_values(spec, preset).items():
        if getattr(c, name) is None:
            setattr(c, name, v)
    if c.precision == "auto":  # stored as what it runs in: a resume elsewhere cannot change it
        c.precision = resolve_precision("auto", c.device)
        if update_given and c.update == "compiled" and c.precision == "bf16":
            raise ValueError("--update compiled needs --precision fp32 (auto is bf16 on this "
                             "hardware); use --update eager")  # fmt: skip
    if c.update == "auto" or (not update_given and c.update == "compiled"):
        # the compiled update is a speed-up: it gives way where compiling costs more than a
        # smoke run trains, or to what it lacks (the same update, to float32 rounding)
        c.update = "compiled" if not c.smoke and compiles(c) else "eager"
    for name in TASK_DEFAULTS:
        if getattr(c, name) is None:
            setattr(c, name, getattr(spec.budgets, name))
    if c.test_episodes is None:  # a spec whose Budgets predate the field: test as validation
        c.test_episodes = c.eval_episodes
    if c.select is None:
        c.select = spec.select
    if c.threshold is None:
        c.threshold = spec.threshold
    if c.success_radius is None:
        c.success_radius = spec.success_radius
    if c.smoke:
        for name, cap in SMOKE.items():
            setattr(c, name, min(getattr(c, name), cap))
    if c.parallel_arms is None:
        c.parallel_arms = not c.smoke
    if not c.out:
        c.out = f"runs/seed{c.seed}" + ("-smoke" if c.smoke else "")
    return c


def compiles(c: RunConfig) -> bool:
    """Whether the compiled update does what ``c`` asks: plain one-step SAC or SAC+BC, relu,
    float32 (no residual, IBRL or chunks)."""
    fp32 = resolve_precision(c.precision or "fp32", c.device) == "fp32"  # auto: as it resolves
    return (c.actor_objective != "awac" and c.activation == "relu" and fp32
            and not (c.residual or c.ibrl) and c.chunk == 1)  # fmt: skip


def validate(c: RunConfig) -> None:
    """The cross-field checks of a resolved config, each one ValueError line."""
    budgets = {"hil": c.hil_steps, "scratch": c.scratch_steps}
    if c.eval_interval > min(budgets[a] for a in c.arm_list() if a in budgets):
        raise ValueError("--eval-interval is larger than an arm's online budget")
    if c.learning_starts >= c.scratch_steps:
        raise ValueError("--learning-starts must be >= 0 and below --scratch-steps")
    _check_layers(c)
    if c.target_subset is not None and not 1 <= c.target_subset <= c.n_critics:
        raise ValueError("--target-subset must be between 1 and --n-critics")
    if c.actor_utd > c.utd:
        raise ValueError("--actor-utd must be at most --utd: the actor steps on the critics' "
                         "last --actor-utd batches")  # fmt: skip
    if c.intervener == "human" and not c.interventions:
        raise ValueError("--intervener human needs --interventions")
    if c.human_replay and c.intervener != "human":
        raise ValueError("--human-replay needs --interventions human")
    if c.classifier_extra and c.reward != "classifier":
        raise ValueError("--classifier-extra needs --reward classifier")
    if any(not 1 <= n <= MAX_STEPS for n in c.save_at):
        raise ValueError(f"--save-at steps must be in [1, {MAX_STEPS}], got {c.save_at}")
    if c.update == "compiled" and (c.residual or c.ibrl):
        raise ValueError("--residual and --ibrl need --update eager (compiled is plain SAC's)")
    if c.residual and c.ibrl:
        raise ValueError("--residual and --ibrl are two uses of the prior: pick one")
    if c.chunk > 1 and c.n_step not in (1, c.chunk):
        raise ValueError(f"--chunk {c.chunk} backs up {c.chunk} steps: leave --n-step at 1")
    if c.chunk > 1 and c.update == "compiled":
        raise ValueError("--chunk needs --update eager (compiled is one-step SAC's)")
    if c.update == "compiled" and not compiles(c):  # what is left: objective, activation, bf16
        raise ValueError("--update compiled needs --actor-objective sac or sac_bc, --activation "
                         "relu and --precision fp32; use --update eager")  # fmt: skip
    if c.scratch_set:
        sc = c.scratch_config()
        if sc.target_subset is not None and not 1 <= sc.target_subset <= sc.n_critics:
            raise ValueError("--scratch-set: target_subset must be between 1 and n_critics")
        if sc.chunk > 1 and sc.n_step not in (1, sc.chunk):
            raise ValueError("--scratch-set: chunk H backs up H steps: leave n_step at 1")
        check_domains(sc, prefix="--scratch-set ")
        if sc.actor_utd > sc.utd:
            raise ValueError("--scratch-set: actor_utd must be at most utd")
        _check_layers(sc, "--scratch-set ")


def _check_layers(c: RunConfig, prefix: str = "") -> None:
    for flag, sizes in (("--hidden", c.hidden), ("--actor-hidden", c.actor_layers())):
        if not sizes or min(sizes) < 1 or max(sizes) > 4096 or len(sizes) > 8:
            flag = f"{prefix}{flag[2:].replace('-', '_')}" if prefix else flag
            raise ValueError(f"{flag} needs 1 to 8 layer sizes, each in [1, 4096]")


def from_mapping(values: dict, where: str = "config") -> dict[str, Any]:
    """Flat field values from a ``--config`` TOML's contents: top-level fields, or one table per
    group (``[online] utd = 10``); unknown names and fields in the wrong table are refused."""
    from hilserl.config import GROUPS, group_of

    names = {f.name for f in fields() if f.metadata.get("cli", True)}
    out: dict[str, Any] = {}
    for key, v in values.items():
        if isinstance(v, dict):
            if key not in GROUPS:
                raise ValueError(f"{where}: unknown table [{key}] (groups: {', '.join(GROUPS)})")
            for name, x in v.items():
                if group_of(name) != key:
                    raise ValueError(f"{where}: [{key}] has no field {name!r}")
                out[name] = x
        elif key in names:
            out[key] = v
        else:
            raise ValueError(f"{where}: unknown field {key!r}")
    return out


def load_toml(path: str) -> dict[str, Any]:
    """A research variant's settings from a TOML file (see ``from_mapping``)."""
    import tomllib

    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ValueError(f"--config {path}: no such file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"--config {path}: not valid TOML ({e})") from None
    return from_mapping(data, f"--config {path}")


def config_from(path: str | None = None, **flags) -> RunConfig:
    """A ``RunConfig`` from a TOML file (optional) and keyword fields, the keywords winning."""
    values = load_toml(path) if path else {}
    known = {f.name for f in fields() if f.metadata.get("cli", True)}
    unknown = sorted(set(flags) - known)
    if unknown:
        raise ValueError(f"unknown run field(s): {', '.join(unknown)}")
    return RunConfig(**(values | flags))
