"""The online arms, built in one place: ``make_arm`` wires the learner, replay, env and intervener
that the online loop runs, for the run itself, the speed benchmark and the tests alike.

The arms differ only in what they start from: HIL-SERL from the AWAC prior's actor and critics,
with the corrections in its replay (and room there for live interventions), and no warm-up;
scratch from fresh networks, an empty replay and a random warm-up, in its own setting
(``RunConfig.scratch_config``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import torch

from hilserl.config import RunConfig
from hilserl.core.seeding import torch_gen
from hilserl.experiment.build import Dims, make_nets, make_replay, residual_actor, sac_config
from hilserl.experiment.interventions import Intervening, NoIntervener, make_intervener
from hilserl.experiment.kinds import HIL, KINDS, SCRATCH, ArmKind, arm_config  # noqa: F401
from hilserl.learners.fused_sac import FusedSAC
from hilserl.learners.ibrl import ProposalPolicy
from hilserl.learners.replay import Replay
from hilserl.learners.sac import SAC
from hilserl.tasks import TaskSpec


@dataclass
class Arm:
    """Everything one online arm runs with."""

    kind: ArmKind
    cfg: RunConfig  # the arm's own config (scratch: its scratch_config)
    spec: TaskSpec
    sac: SAC
    replay: Replay
    env: gym.Env  # the learner's env (classifier mode: the classifier's reward)
    intervener: Intervening
    intervened: bool  # the intervener may take over (HIL-SERL with --interventions)
    budget: int
    learning_starts: int
    state_path: Path
    policy: torch.nn.Module  # what acts and is evaluated: the actor, or IBRL's ProposalPolicy

    @property
    def name(self) -> str:
        return self.kind.name


def make_arm(
    name: str,
    cfg: RunConfig,
    spec: TaskSpec,
    dims: Dims,
    prior=None,
    corrections: dict | None = None,
    reward=None,
    state_path: Path | None = None,
) -> Arm:
    """One online arm. ``prior``: (actor, critic, critic_target) for a primed arm (copied, never
    changed); ``corrections``: the replay's permanent rows; ``reward``: a ``LearnedReward``
    whose env the arm steps instead of the task's."""
    kind = KINDS[name]
    acfg = arm_config(cfg, name)
    if kind.primed:
        if prior is None:
            raise ValueError(f"arm {name!r} starts from the prior: pass prior=(actor, critics)")
        actor, critic, target = (copy.deepcopy(n) for n in prior)
        if acfg.residual:  # the prior's actor frozen under a residual that starts at zero
            actor = residual_actor(acfg, dims, actor, f"{name}/residual")
        gen = torch_gen(cfg.seed, f"{name}/sample", cfg.device)
    else:
        actor, critic = make_nets(acfg, dims, f"{name}/init")
        gen = torch_gen(cfg.seed, f"{name}/sample", cfg.device)
        target = copy.deepcopy(critic)
    learner = FusedSAC if cfg.update == "compiled" else SAC  # --update: the same update, fused
    if kind.primed and acfg.ibrl:  # the prior's actor, frozen, proposes beside the learner's
        proposal = copy.deepcopy(prior[0]).requires_grad_(False)
        sac = learner(actor, critic, target, sac_config(acfg), gen, proposal=proposal)
        policy = ProposalPolicy(actor, proposal, critic, acfg.actor_q)
    else:
        sac = learner(actor, critic, target, sac_config(acfg), gen)
        policy = sac.actor
    budget = getattr(cfg, kind.budget_field)
    intervened = kind.intervened and bool(cfg.interventions)
    spare = budget if intervened else 0  # room in the permanent region for live interventions
    replay = make_replay(acfg, dims, name, corrections if kind.primed else None, budget, spare)
    env = (
        reward.make_env(cfg.success_radius)
        if reward is not None
        else spec.make_env(cfg.success_radius)
    )
    intervener = (
        make_intervener(cfg.iv, spec, env, cfg.out, cfg.seed) if intervened else NoIntervener()
    )
    return Arm(
        kind, acfg, spec, sac, replay, env, intervener, intervened, budget,
        learning_starts=0 if kind.primed else acfg.learning_starts,
        state_path=state_path or Path(cfg.out) / "state" / f"{name}.pt", policy=policy,
    )  # fmt: skip
