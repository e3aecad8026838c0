"""An outside reference: Stable-Baselines3's SAC, trained from scratch on a suite task with the
task's online budget, graded on the same held-out test seeds and radius as every hilserl arm.

    .venv/bin/pip install -e ".[bench]"          # stable-baselines3, optional
    .venv/bin/python benchmarks/sb3_reference.py --env pusher_push [--seeds 0 1 2] \
        [--steps 20000] [--json runs/sb3_push.json]

SB3's defaults are kept (MlpPolicy [256, 256], batch 256, gamma 0.99, auto entropy, UTD 1),
except ``learning_starts``, set to the task's random warm-up as hilserl's scratch arm has it.
Prints, per seed and pooled, success at the task's radius with its Wilson interval and the mean
final distance. Seeds are SB3's ``seed=`` (networks, replay, exploration) and the training env's.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

from eval.stats import wilson_interval
from hilserl import tasks
from hilserl.config import RunConfig, seed_sets
from hilserl.core.evaluate import Evaluator
from hilserl.core.io import atomic_write_json


class SB3Policy:
    def __init__(self, model):
        self.model = model

    def act(self, obs, deterministic: bool = True):
        return self.model.predict(obs, deterministic=deterministic)[0]


def train_and_grade(spec, seed: int, steps: int, learning_starts: int, save: str = "") -> dict:
    from stable_baselines3 import SAC

    env = spec.make_env()
    env.reset(seed=seed)
    env.action_space.seed(seed)
    model = SAC("MlpPolicy", env, learning_starts=learning_starts, seed=seed, verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, progress_bar=False)
    wall = time.perf_counter() - t0
    if save:  # `hilserl grade --policy DIR/seedS.zip` grades the same model again
        Path(save).mkdir(parents=True, exist_ok=True)
        model.save(Path(save) / f"seed{seed}.zip")
    test = Evaluator(spec, seed_sets(RunConfig(env_id=spec.env_id).resolved(spec))["test"])
    r = test(SB3Policy(model))
    test.close()
    env.close()
    return {
        "seed": seed,
        "successes": r.successes,
        "n": r.n,
        "metric": r.mean_metric,
        "wall_s": wall,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="pusher_push", help="a suite task")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=None, help="online steps [task scratch budget]")
    p.add_argument("--json", default="", help="also write the results here")
    p.add_argument("--save", default="", help="save each seed's model as DIR/seed<S>.zip")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    spec = tasks.get(a.env)
    steps = a.steps or spec.budgets.scratch_steps
    rows = []
    for seed in a.seeds:
        row = train_and_grade(spec, seed, steps, spec.budgets.learning_starts, a.save)
        lo, hi = wilson_interval(row["successes"], row["n"])
        print(f"SB3 SAC, {spec.name}, seed {seed}, {steps:,} steps: success "
              f"{row['successes']}/{row['n']} [{lo:.2f}, {hi:.2f}], mean final distance "
              f"{row['metric']:.4f} m ({row['wall_s']:.0f} s)", flush=True)  # fmt: skip
        rows.append(row)
    k, n = sum(r["successes"] for r in rows), sum(r["n"] for r in rows)
    lo, hi = wilson_interval(k, n)
    dist = statistics.fmean(r["metric"] for r in rows)
    print(f"pooled over seeds {a.seeds}: {k}/{n} = {k / n:.2f} [{lo:.2f}, {hi:.2f}], "
          f"mean final distance {dist:.4f} m")  # fmt: skip
    if a.json:
        out = {"env_id": spec.env_id, "steps": steps, "rows": rows, "pooled": [k, n, lo, hi]}
        atomic_write_json(a.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
