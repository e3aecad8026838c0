"""The experiment: corrections -> AWAC prior -> online SAC, HIL-SERL arm vs from-scratch arm.

One module per job: ``build`` (learners from the config and the task's spaces), ``arms`` (the
online arms, wired by ``make_arm``), ``corrections``, ``interventions`` (who takes over),
``online`` (the loop both arms run), ``tracking`` (its tape, diagnostics and checkpoints),
``snapshot`` (the run folder and resumes), ``hooks`` (progress, recording, signals), ``metrics``
(the metrics.json schema), ``summary`` (the printed headline), ``run`` (the phases in order),
``sweep`` and ``baseline``.
"""

from hilserl.core.seeding import stream_seed, torch_gen
from hilserl.experiment.arms import Arm, make_arm
from hilserl.experiment.build import Dims, build_prior, make_nets, make_replay, sac_config
from hilserl.experiment.corrections import collect_corrections
from hilserl.experiment.errors import Interrupted, NumericalFault
from hilserl.experiment.interventions import Intervener
from hilserl.experiment.metrics import build_metrics
from hilserl.experiment.online import train_arm
from hilserl.experiment.run import run
from hilserl.experiment.summary import format_summary
from hilserl.experiment.tracking import ArmResult

__all__ = [
    "Arm", "ArmResult", "Dims", "Interrupted", "Intervener", "NumericalFault", "build_metrics",
    "build_prior", "collect_corrections", "format_summary", "make_arm", "make_nets",
    "make_replay", "run", "sac_config", "stream_seed", "torch_gen", "train_arm",
]  # fmt: skip
