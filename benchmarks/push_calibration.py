"""Calibration of pusher_push: the scripted expert, a uniform-random policy, and behaviour cloning.

    .venv/bin/python benchmarks/push_calibration.py [--seeds 0 1 2] [--steps 5000]

Every policy runs on held-out layouts, one lockstep batch of environments at a time, and is
graded on the final puck-goal distance (``info["distance"]`` at the episode's last step):

- the expert and the random policy on 400 seeds each (6,000,000+ and 6,500,000+);
- a clone of the expert: an actor regressed onto the expert's deterministic actions (MSE of
  tanh(mean), batch 256, Adam 3e-4) from 60 expert episodes (seeds 1,000,000..1,000,059), for
  each training seed, evaluated on 100 seeds (4,000,000+).

The clone is meant to be clearly imperfect: that is what leaves the online phase room to improve
(the prototype's clone: 0.19-0.30 success at 0.05 m). Prints one table; a few minutes on CPU.
"""

from __future__ import annotations

import argparse
import sys
import time

import gymnasium as gym
import numpy as np
import torch

from hilserl.learners.nets import Actor
from hilserl.tasks.pusher_push import ENV_ID, MAX_EPISODE_STEPS
from scripted_expert.push import PushExpert

CORRECTION_SEEDS = range(1_000_000, 1_000_060)
BC_EVAL_SEEDS = range(4_000_000, 4_000_100)
EXPERT_SEEDS = range(6_000_000, 6_000_400)
RANDOM_SEEDS = range(6_500_000, 6_500_400)
RADII = (0.02, 0.03, 0.05)


def make_envs(n: int) -> gym.vector.VectorEnv:
    if ENV_ID not in gym.registry:  # the suite registers it; this keeps the script standalone
        gym.register(
            ENV_ID, "hilserl.tasks.pusher_push:PusherPushEnv", max_episode_steps=MAX_EPISODE_STEPS
        )
    return gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync")


def rollout(policy, seeds, record: bool = False) -> dict:
    """One episode per seed, all in lockstep; ``policy(obs (N, 18)) -> actions (N, 2)``.

    An env that ends early is reset by the vector env on the next step; its later steps are
    ignored. With ``record`` the (obs, action) pairs of live episodes are kept too.
    """
    seeds = list(seeds)
    envs = make_envs(len(seeds))
    obs, _ = envs.reset(seed=seeds)
    n = len(seeds)
    final, out, done = np.zeros(n), np.zeros(n, bool), np.zeros(n, bool)
    data_obs, data_act = [], []
    while not done.all():
        action = policy(obs)
        if record:
            data_obs.append(obs[~done])
            data_act.append(action[~done])
        obs, _, terminated, truncated, info = envs.step(action)
        end = (terminated | truncated) & ~done
        final[end], out[end] = info["distance"][end], info["out_of_reach"][end]
        done |= end
    envs.close()
    result = {"final": final, "out_of_reach": out}
    if record:
        result["obs"], result["action"] = np.concatenate(data_obs), np.concatenate(data_act)
    return result


def random_policy(seed: int):
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-1.0, 1.0, (len(obs), 2)).astype(np.float32)


def clone(obs: np.ndarray, action: np.ndarray, seed: int, steps: int) -> Actor:
    """The clone as the suite's calibration trains it (``hilserl.tasks.calibration``)."""
    from hilserl.tasks.calibration import _clone
    from hilserl.tasks.pusher_push import SPEC

    return _clone(SPEC, obs, action, seed, steps)


def row(name: str, n: int, res: dict) -> str:
    final = res["final"]
    rates = " / ".join(f"{(final < r).mean():.3f}" for r in RADII)
    extra = f"  (worst {final.max():.3f}, out of reach {res['out_of_reach'].mean():.3f})"
    return f"| {name:<22} | {n:>5} | {rates} | {final.mean():.4f} m{extra} |"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="BC training seeds")
    p.add_argument("--steps", type=int, default=5000, help="BC gradient steps")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    expert = PushExpert()
    rows = [
        row("expert", len(EXPERT_SEEDS), rollout(expert.act, EXPERT_SEEDS)),
        row("uniform random", len(RANDOM_SEEDS), rollout(random_policy(0), RANDOM_SEEDS)),
    ]
    demos = rollout(expert.act, CORRECTION_SEEDS, record=True)
    print(f"{len(CORRECTION_SEEDS)} expert episodes: {len(demos['obs'])} transitions", flush=True)
    for seed in args.seeds:
        actor = clone(demos["obs"], demos["action"], seed, args.steps)

        def bc(obs, actor=actor):
            return actor.deterministic(torch.as_tensor(obs, dtype=torch.float32)).numpy()

        name = f"BC on 60 eps, seed {seed}"
        rows.append(row(name, len(BC_EVAL_SEEDS), rollout(bc, BC_EVAL_SEEDS)))
    print(
        "| policy                 | seeds | success @ 0.02 / 0.03 / 0.05 m | mean final distance |"
    )
    print("| --- | --- | --- | --- |")
    print("\n".join(rows))
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
