"""Does the fixed observation scale make the corrections learnable? Plain behaviour cloning.

    .venv/bin/python benchmarks/bc_obs_scale.py [--seeds 0 1 2] [--steps 5000]

For each training seed: the 60 default correction episodes, an actor regressed onto the expert's
actions (MSE of tanh(mean), batch 256, Adam 3e-4) with and without ``OBS_SCALE``, evaluated on
the 30 held-out validation and test seeds. Prints mean final distance per seed.
"""

from __future__ import annotations

import argparse
import sys

import torch

from hilserl.config import RunConfig, seed_sets
from hilserl.core.evaluate import Evaluator
from hilserl.core.policies import TorchPolicy
from hilserl.experiment import collect_corrections, torch_gen
from hilserl.learners.nets import Actor
from hilserl.learners.sac import bc_loss
from hilserl.tasks.pusher_reach import OBS_SCALE, SPEC


def clone(corr: dict, seed: int, steps: int, scale) -> Actor:
    gen = torch_gen(seed, "bc", "cpu")
    actor = Actor(corr["obs"].shape[1], corr["action"].shape[1], gen=gen, obs_scale=scale)
    opt = torch.optim.Adam(actor.parameters(), lr=3e-4)
    obs, act = corr["obs"], corr["action"]
    for _ in range(steps):
        i = torch.randint(len(obs), (256,), generator=gen)
        batch = type("B", (), {"obs": obs[i], "action": act[i]})
        loss = bc_loss(actor, batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return actor


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=5000)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    print(f"{'seed':>4}  {'scale':>5}  {'validation (m)':>14}  {'test (m)':>8}")
    for seed in args.seeds:
        cfg = RunConfig(seed=seed).resolved(SPEC)
        seeds = seed_sets(cfg)
        corr = collect_corrections(SPEC, seeds["corrections"])
        val, test = Evaluator(SPEC, seeds["validation"]), Evaluator(SPEC, seeds["test"])
        for name, scale in (("none", None), ("fixed", OBS_SCALE)):
            pol = TorchPolicy(clone(corr, seed, args.steps, scale))
            print(
                f"{seed:>4}  {name:>5}  {val(pol).mean_metric:>14.4f}  "
                f"{test(pol).mean_metric:>8.4f}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
