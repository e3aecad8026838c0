"""The experiment: corrections -> AWAC prior -> online SAC, HIL-SERL arm vs from-scratch arm.

One module per job: ``build`` (learners from the config and the task's spaces), ``arms`` (the
online arms, wired by ``make_arm``), ``corrections``, ``interventions`` (who takes over),
``online`` (the loop both arms run), ``tracking`` (its tape, diagnostics and checkpoints),
``snapshot`` (the run folder and resumes), ``extend`` (a run carried on to larger budgets),
``hooks`` (progress, recording, signals), ``metrics`` (the metrics.json schema), ``summary``
(the printed headline), ``runner`` (``run``: the phases in order), ``sweep`` and ``baseline``.
The names below are imported on first use.
"""

import importlib

# name -> the module that defines it; imported on first use (PEP 562), so that
# `from hilserl.experiment.sweep import sweep` does not pay for torch and every learner
_WHERE = {
    "Interrupted": "hilserl.core.errors",
    "NumericalFault": "hilserl.core.errors",
    "stream_seed": "hilserl.core.seeding",
    "torch_gen": "hilserl.core.seeding",
    "Arm": "hilserl.experiment.arms",
    "make_arm": "hilserl.experiment.arms",
    "Dims": "hilserl.experiment.build",
    "build_prior": "hilserl.experiment.build",
    "make_nets": "hilserl.experiment.build",
    "make_replay": "hilserl.experiment.build",
    "sac_config": "hilserl.experiment.build",
    "collect_corrections": "hilserl.experiment.corrections",
    "Intervener": "hilserl.experiment.interventions",
    "build_metrics": "hilserl.experiment.metrics",
    "train_arm": "hilserl.experiment.online",
    "run": "hilserl.experiment.runner",
    "format_summary": "hilserl.experiment.summary",
    "ArmResult": "hilserl.experiment.tracking",
}
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_WHERE[name]), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))
