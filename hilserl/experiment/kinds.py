"""What sets the two online arms apart, as data: a module with no heavy imports, so that the
metrics schema (and the report reading it) need not load torch."""

from __future__ import annotations

from dataclasses import dataclass

from hilserl.config import RunConfig


@dataclass(frozen=True)
class ArmKind:
    """What sets an arm apart, as data (no string checks on its name in the loop)."""

    name: str
    primed: bool  # starts from the prior's networks, with the corrections in its replay
    intervened: bool  # live interventions may take over (when the run has them)
    budget_field: str  # the RunConfig field with its online budget


HIL = ArmKind("hil", primed=True, intervened=True, budget_field="hil_steps")
SCRATCH = ArmKind("scratch", primed=False, intervened=False, budget_field="scratch_steps")
KINDS = {k.name: k for k in (HIL, SCRATCH)}


def arm_config(cfg: RunConfig, name: str) -> RunConfig:
    """The config an arm runs with: the run's, or scratch's own (``scratch_config``)."""
    return cfg if KINDS[name].primed else cfg.scratch_config()
