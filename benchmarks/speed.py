"""Speed benchmark: hilserl's SAC against Stable-Baselines3's, side by side on one machine.

    .venv/bin/pip install -e ".[bench]"          # stable-baselines3, optional
    .venv/bin/python benchmarks/speed.py [--steps 1500] [--reps 3] [--threads 1 2] [--utd 1] \
        [--run runs/seed0] [--no-extras] [--precision fp32|bf16|auto]

Prints env steps/s (raw env and through ``gymnasium.make``), training env steps/s of the
project's online loop and of SB3's ``SAC.learn`` with the same networks ([256, 256]), batch
(256) and update-to-data ratio (1), their ratio, AWAC updates/s, eval rollouts/s, and (with
``--run``) the wall-clock of each phase of a finished ``hilserl run``. The two contenders are
alternated A B A B and medians reported, since a shared machine is noisy. Not a test: nothing
here asserts a speed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from hilserl.config import ARMS as ONLINE_ARMS
from hilserl.config import RunConfig, seed_sets
from hilserl.core.evaluate import Evaluator
from hilserl.core.policies import TorchPolicy
from hilserl.core.system import tune_malloc
from hilserl.experiment import (
    Dims,
    collect_corrections,
    make_arm,
    make_nets,
    make_replay,
    torch_gen,
    train_arm,
)
from hilserl.experiment.hooks import Hooks
from hilserl.learners.awac import AWACConfig, train_prior
from hilserl.tasks.pusher_reach import SPEC, PusherReachEnv

DIMS = Dims.of(SPEC)


def env_steps_per_s(make, n: int = 5000) -> float:
    env = make()
    env.reset(seed=0)
    a = np.zeros(2, dtype=np.float32)
    t = time.perf_counter()
    for _ in range(n):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return n / (time.perf_counter() - t)


def ours_train_steps_per_s(
    steps: int, threads: int, utd: int = 1, precision: str = "fp32"
) -> float:
    """The real online loop (``train_arm``) of the scratch arm, after its warm-up."""
    torch.set_num_threads(threads)
    warm = 300
    cfg = RunConfig(
        seed=0,
        scratch_steps=warm + steps,
        eval_interval=warm + steps,
        learning_starts=warm,
        quiet=True,
        utd=utd,
        **({"precision": precision} if precision != "fp32" else {}),  # older checkouts: fp32 only
    ).resolved(SPEC)
    ev = Evaluator(SPEC, [seed_sets(cfg)["validation"].start])
    stamps = {}

    class Clock(Hooks):
        def on_eval(self, arm, step, r, **_):
            stamps[step] = time.perf_counter()

    with tempfile.TemporaryDirectory() as d:
        hooks = Clock(cfg, Path(d))
        arm = make_arm("scratch", cfg, SPEC, DIMS, state_path=Path(d) / "s.pt")
        sac = arm.sac
        # time from the first learning step on: the warm-up is random actions, no updates
        orig = sac.update
        first = {}

        def timed_update(*a, **k):
            first.setdefault("t", time.perf_counter())
            return orig(*a, **k)

        sac.update = timed_update
        train_arm(arm, ev, hooks)
    return steps / (stamps[cfg.scratch_steps] - first["t"])


def sb3_train_steps_per_s(steps: int, threads: int, utd: int = 1) -> float | None:
    try:
        from stable_baselines3 import SAC as SB3SAC
    except ImportError:
        return None
    torch.set_num_threads(threads)
    env = SPEC.make_env()
    model = SB3SAC(
        "MlpPolicy",
        env,
        learning_starts=300,
        batch_size=256,
        train_freq=1,
        gradient_steps=utd,
        policy_kwargs={"net_arch": [256, 256]},
        seed=0,
        device="cpu",
        verbose=0,
    )
    model.learn(300 + 50)  # warm-up and the first updates
    t = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t)


def awac_updates_per_s(steps: int, threads: int) -> float:
    torch.set_num_threads(threads)
    cfg = RunConfig(seed=0, corr_episodes=60).resolved(SPEC)
    corr = collect_corrections(SPEC, seed_sets(cfg)["corrections"])
    actor, critic = make_nets(cfg, DIMS, "bench")
    replay = make_replay(cfg, DIMS, "bench", corr, 0)
    train_prior(replay, actor, critic, AWACConfig(steps=50), torch_gen(0, "a", "cpu"))  # warm-up
    t = time.perf_counter()
    train_prior(replay, actor, critic, AWACConfig(steps=steps), torch_gen(0, "a", "cpu"))
    return steps / (time.perf_counter() - t)


def eval_rollouts_per_s(threads: int, n: int = 30) -> float:
    torch.set_num_threads(threads)
    cfg = RunConfig().resolved(SPEC)
    actor, _ = make_nets(cfg, DIMS, "bench")
    ev = Evaluator(SPEC, seed_sets(cfg)["validation"][:n])
    ev(TorchPolicy(actor))
    t = time.perf_counter()
    reps = 5
    for _ in range(reps):
        ev(TorchPolicy(actor))
    return reps * n / (time.perf_counter() - t)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1500, help="timed training env steps per trial")
    p.add_argument("--reps", type=int, default=3, help="A B alternations per thread count")
    p.add_argument("--utd", type=int, default=1, help="critic updates per env step (both sides)")
    p.add_argument("--no-extras", action="store_true", help="training figures only")
    p.add_argument("--precision", default="fp32", help="hilserl's --precision (SB3 stays fp32)")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="torch thread counts")
    p.add_argument("--run", default=None, help="a finished default run: print its phase times")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    malloc = tune_malloc()
    out: dict = {"torch": torch.__version__, "malloc_tuned": malloc}
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} cores visible, "
        f"malloc tuned: {malloc}"
    )

    raw = env_steps_per_s(PusherReachEnv)
    made = env_steps_per_s(SPEC.make_env)
    out["env"] = {"raw": raw, "gym_make": made}
    print(f"\nenv steps/s: raw {raw:,.0f}, through gymnasium.make {made:,.0f}")

    print(
        f"\ntraining env steps/s ([256, 256], batch 256, UTD {args.utd}; median of {args.reps}, "
        "alternating A B)"
    )
    print(f"  {'threads':>7} {'hilserl':>9} {'SB3':>9} {'ratio':>7}")
    out["train"] = {}
    for th in args.threads:
        ours, sb3 = [], []
        for _ in range(args.reps):
            ours.append(ours_train_steps_per_s(args.steps, th, args.utd, args.precision))
            s = sb3_train_steps_per_s(args.steps, th, args.utd)
            if s is not None:
                sb3.append(s)
        mo = statistics.median(ours)
        ms = statistics.median(sb3) if sb3 else None
        ratio = f"{mo / ms:6.2f}x" if ms else "   n/a"
        print(f"  {th:>7} {mo:>9.1f} {ms if ms else float('nan'):>9.1f} {ratio}")
        out["train"][th] = {"hilserl": ours, "sb3": sb3, "median_hilserl": mo, "median_sb3": ms}
    if not out["train"][args.threads[0]]["sb3"]:
        print("  (SB3 not installed: pip install -e '.[bench]')")

    if args.no_extras:
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=2, default=str))
        return 0
    print("\nAWAC updates/s and eval rollouts/s (30 episodes, one batched forward per step)")
    out["awac"], out["eval"] = {}, {}
    for th in args.threads:
        a = statistics.median(awac_updates_per_s(1000, th) for _ in range(args.reps))
        e = statistics.median(eval_rollouts_per_s(th) for _ in range(args.reps))
        out["awac"][th], out["eval"][th] = a, e
        print(f"  threads {th}: AWAC {a:.1f} updates/s, eval {e:.0f} rollouts/s")

    if args.run:
        m = json.loads((Path(args.run) / "metrics.json").read_text())
        wc = m["wall_clock"]
        evals = sum(len(m["curves"][a]["steps"]) for a in ONLINE_ARMS)
        print(f"\nphases of {args.run} (seconds):")
        for k, v in wc.items():
            print(f"  {k:>16} {v:8.1f}")
        out["run_phases"] = wc
        per_eval = 30 / statistics.median(out["eval"].values())
        share = evals * per_eval / wc["total"]
        print(f"  eval share of the run: ~{100 * share:.1f}% ({evals} evaluations)")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
