"""A small HIL-SERL arm primed from fresh networks as its prior, for tests of what the online
phase does with the prior (--residual, --ibrl): a reach config of 200 online steps."""

import copy
from dataclasses import dataclass

from hilserl.config import RunConfig, seed_sets
from hilserl.core.evaluate import Evaluator
from hilserl.experiment import Dims, collect_corrections, make_arm, make_nets
from hilserl.experiment.arms import Arm
from hilserl.experiment.hooks import Hooks
from hilserl.learners.nets import Actor


@dataclass
class Primed:
    cfg: RunConfig
    dims: Dims
    corr: dict
    prior: Actor  # the prior's actor the arm was handed (its copy is what the arm changes)
    arm: Arm
    evaluator: Evaluator
    hooks: Hooks


def primed_hil_arm(tmp_path, **flags) -> Primed:
    cfg = RunConfig(seed=0, corr_episodes=2, hil_steps=200, eval_interval=100, eval_episodes=2,
                    batch_size=32, hidden=[32, 32], quiet=True, out=str(tmp_path),
                    **flags)  # fmt: skip
    spec = cfg.task()
    cfg = cfg.resolved(spec)
    dims = Dims.of(spec)
    corr = collect_corrections(spec, seed_sets(cfg)["corrections"])
    actor, critic = make_nets(cfg, dims, "t")
    arm = make_arm("hil", cfg, spec, dims, (actor, critic, copy.deepcopy(critic)), corr,
                   state_path=tmp_path / "s.pt")  # fmt: skip
    ev = Evaluator(spec, seed_sets(cfg)["validation"])
    return Primed(cfg, dims, corr, actor, arm, ev, Hooks(cfg, tmp_path))
