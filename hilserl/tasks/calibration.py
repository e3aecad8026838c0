"""A task's calibration, measured before any online run: its expert, uniform random, and a clone.

``measure(spec, episodes)`` rolls the task's scripted expert and a uniform-random policy on fresh
layouts (seeds 6,000,000+ and 6,500,000+, as ``benchmarks/push_calibration.py`` uses) and grades
each episode at its last step with the spec's own metric and success. With ``bc=True`` it also
clones the expert as that script does: an actor (``hilserl`` ``Actor``, 256x256) regressed by MSE
of tanh(mean) onto the expert's deterministic actions from 60 expert episodes (seeds
1,000,000..), batch 256, Adam 3e-4, 5,000 steps, evaluated on 100 seeds (4,000,000+).

The suite's bounds (a task that misses them is redesigned, never tuned toward an RL answer):
expert success >= 0.98 on 400 seeds, random <= 0.05, the clone of 60 episodes 0.05 - 0.40 (the
headroom the online phase needs). Deterministic: the same arguments give the same numbers.

    .venv/bin/python -m hilserl.tasks.calibration pusher_push --episodes 400 --bc

Importing this module is cheap (torch is imported only for the clone): the suite imports every
module of ``hilserl.tasks`` to collect the specs.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time

import numpy as np

__all__ = [
    "BC_EVAL_SEEDS",
    "BOUNDS",
    "DEMO_SEEDS",
    "EXPERT_SEEDS",
    "RANDOM_SEEDS",
    "measure",
    "within_bounds",
]

DEMO_SEEDS = 1_000_000  # the clone's 60 expert episodes
BC_EVAL_SEEDS = 4_000_000  # the clone's evaluation
EXPERT_SEEDS = 6_000_000
RANDOM_SEEDS = 6_500_000
# (lowest, highest) allowed: expert success, random success, the clone's success
BOUNDS = {"expert_success": (0.98, 1.0), "random_success": (0.0, 0.05),
          "bc60_success": (0.05, 0.40)}  # fmt: skip


def rollout(spec, policy, seeds, batch: int = 100, record: bool = False) -> dict:
    """One episode per seed, ``batch`` envs in lockstep; ``policy(obs (n, d), seeds) -> (n, a)``.

    Graded at each episode's last step (termination or the TimeLimit's truncation). With
    ``record`` the (obs, action) pairs of the live episodes are kept, step by step, rows in seed
    order (the order ``benchmarks/push_calibration.py``'s vector env gives).
    """
    seeds = [int(s) for s in seeds]
    final, success = np.zeros(len(seeds)), np.zeros(len(seeds), bool)
    first = np.full(len(seeds), -1)  # the first step that ends inside the success region
    data_obs, data_act = [], []
    envs = [spec.make_env() for _ in range(min(batch, len(seeds)))]
    try:
        for start in range(0, len(seeds), batch):
            chunk = seeds[start : start + batch]
            obs = np.stack([e.reset(seed=s)[0] for e, s in zip(envs, chunk, strict=False)])
            live, steps = np.ones(len(chunk), bool), np.zeros(len(chunk), int)
            while live.any():
                idx = np.flatnonzero(live)
                action = np.asarray(policy(obs[idx], [chunk[i] for i in idx]), np.float32)
                if record:
                    data_obs.append(obs[idx].copy())
                    data_act.append(action.copy())
                for a, i in zip(action, idx, strict=True):
                    obs[i], _, term, trunc, info = envs[i].step(a)
                    steps[i] += 1
                    if first[start + i] < 0 and spec.read_success(info):
                        first[start + i] = steps[i]
                    if term or trunc:
                        live[i] = False
                        final[start + i] = spec.read_metric(info)
                        success[start + i] = spec.read_success(info)
    finally:
        for e in envs:
            e.close()
    out = {"final": final, "success": success, "first_success": first}
    if record:
        out["obs"], out["action"] = np.concatenate(data_obs), np.concatenate(data_act)
    return out


def expert_policy(spec):
    expert = spec.make_expert()
    return lambda obs, seeds: expert.act(obs, deterministic=True)


def random_policy(act_dim: int):
    """Uniform over [-1, 1]^act_dim, one generator per episode (seeded by its seed), so the
    figures do not depend on how episodes are batched."""
    rngs: dict[int, np.random.Generator] = {}

    def act(obs, seeds):
        return np.stack([rngs.setdefault(s, np.random.default_rng(s)).uniform(-1, 1, act_dim)
                         for s in seeds])  # fmt: skip

    return act


def _clone(spec, obs: np.ndarray, action: np.ndarray, seed: int, steps: int):
    """The clone exactly as ``benchmarks/push_calibration.py`` trains it (same generator use)."""
    import torch

    try:
        from hilserl.learners.nets import Actor
    except ImportError:  # before the learners moved into their subpackage
        from hilserl.nets import Actor

    gen = torch.Generator().manual_seed(seed)
    actor = Actor(obs.shape[1], action.shape[1], hidden=(256, 256), gen=gen,
                  obs_scale=spec.obs_scale)  # fmt: skip
    opt = torch.optim.Adam(actor.parameters(), lr=3e-4)
    obs_t = torch.as_tensor(obs, dtype=torch.float32)
    act_t = torch.as_tensor(action, dtype=torch.float32)
    for _ in range(steps):
        i = torch.randint(len(obs_t), (256,), generator=gen, device="cpu")
        _, _, mean_action = actor(obs_t[i], gen)
        loss = (mean_action - act_t[i]).pow(2).sum(-1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return actor


@contextlib.contextmanager
def _torch_threads(n: int | None):
    if n is None:
        yield
        return
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def measure(
    spec,
    episodes: int = 400,
    bc: bool = False,
    *,
    bc_seeds: tuple[int, ...] = (0, 1, 2),
    bc_steps: int = 5_000,
    demo_episodes: int = 60,
    bc_eval_episodes: int = 100,
    batch: int = 100,
    threads: int | None = 1,
) -> dict:
    """The calibration figures of ``spec`` (a ``TaskSpec`` or anything ``hilserl.tasks.get``
    takes): ``expert_success``, ``expert_final`` (mean final metric), ``random_success``,
    ``random_final`` on ``episodes`` fresh seeds each; with ``bc`` also ``bc60_success`` and
    ``bc60_final`` (means over ``bc_seeds``, one clone per training seed; per seed in
    ``bc60_success_per_seed``) and ``demo_transitions``. ``threads``: torch's thread count while
    cloning (restored after; ``None`` leaves it)."""
    from hilserl.tasks import get

    spec = get(spec)
    t0 = time.perf_counter()
    env = spec.make_env()
    act_dim = int(env.action_space.shape[0])
    env.close()
    out: dict = {"task": spec.name, "episodes": int(episodes)}
    policies = {"expert": (expert_policy(spec), EXPERT_SEEDS),
                "random": (random_policy(act_dim), RANDOM_SEEDS)}  # fmt: skip
    for name, (policy, base) in policies.items():
        res = rollout(spec, policy, range(base, base + episodes), batch)
        out[f"{name}_success"] = float(res["success"].mean())
        out[f"{name}_final"] = float(res["final"].mean())
        if name == "expert":  # how long the expert takes: what the horizon must leave room for
            reached = res["first_success"][res["first_success"] > 0]
            out["expert_steps_to_success"] = float(np.median(reached)) if reached.size else -1.0
    if bc:
        import torch

        demo_seeds = range(DEMO_SEEDS, DEMO_SEEDS + demo_episodes)
        demos = rollout(
            spec, expert_policy(spec), demo_seeds, max(batch, demo_episodes), record=True
        )
        out["demo_transitions"] = len(demos["obs"])
        eval_seeds = range(BC_EVAL_SEEDS, BC_EVAL_SEEDS + bc_eval_episodes)
        wins, finals = [], []
        with _torch_threads(threads):
            for seed in bc_seeds:
                actor = _clone(spec, demos["obs"], demos["action"], seed, bc_steps)

                def act(obs, seeds, actor=actor):
                    return actor.deterministic(torch.as_tensor(obs, dtype=torch.float32)).numpy()

                res = rollout(spec, act, eval_seeds, batch)
                wins.append(float(res["success"].mean()))
                finals.append(float(res["final"].mean()))
        out["bc60_success"], out["bc60_final"] = float(np.mean(wins)), float(np.mean(finals))
        out["bc60_success_per_seed"] = wins
    out["seconds"] = round(time.perf_counter() - t0, 1)
    return out


def within_bounds(figures: dict) -> dict[str, bool]:
    """Each bound of ``BOUNDS`` that ``figures`` has, and whether it holds."""
    return {k: lo <= figures[k] <= hi for k, (lo, hi) in BOUNDS.items() if k in figures}


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(description="measure a task's calibration (expert, random, BC)")
    p.add_argument("task", help="a suite task's name or env id, or a module:SPEC import path")
    p.add_argument("--episodes", type=int, default=400, help="expert and random episodes each")
    p.add_argument("--bc", action="store_true", help="also clone 60 expert episodes")
    p.add_argument("--bc-seeds", type=int, nargs="+", default=[0, 1, 2], help="clone seeds")
    p.add_argument("--bc-steps", type=int, default=5_000)
    args = p.parse_args(argv)
    fig = measure(args.task, args.episodes, args.bc, bc_seeds=tuple(args.bc_seeds),
                  bc_steps=args.bc_steps)  # fmt: skip
    fig["within_bounds"] = within_bounds(fig)
    print(json.dumps(fig, indent=1))
    return 0 if all(fig["within_bounds"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
