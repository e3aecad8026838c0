"""Speed benchmark: hilserl's SAC against Stable-Baselines3's and SBX's, side by side.

    .venv/bin/pip install -e ".[bench]"          # stable-baselines3 and sbx-rl, optional
    .venv/bin/python benchmarks/speed.py [--steps 1500] [--reps 3] [--threads 1 2] [--utd 1] \
        [--n-critics 2] [--updates eager compiled] [--run runs/seed0] [--no-extras] \
        [--precision fp32|bf16|auto]

Prints env steps/s (raw env and through ``gymnasium.make``), training env steps/s of the
project's online loop (``--update eager`` and ``--update compiled``) and of SB3's and SBX's
``SAC.learn`` with the same networks ([256, 256]), batch (256), update-to-data ratio and ensemble
size, their ratios, the compiled update's compile time (paid once a process), AWAC updates/s,
eval rollouts/s, and (with ``--run``) the wall-clock of each phase of a finished ``hilserl run``.
The contenders are alternated A B C D and medians reported, since a shared machine is noisy.
SBX (JAX) runs in a worker process per thread count (XLA's threads are fixed at its start). Not
a test: nothing here asserts a speed.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import multiprocessing as mp
import os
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
    steps: int,
    threads: int,
    utd: int = 1,
    precision: str = "fp32",
    update: str = "eager",
    n_critics: int = 2,
) -> float:
    """The real online loop (``train_arm``) of the scratch arm, after its warm-up. With more
    than 2 critics the TD target takes the min over a subset of 2 (RLPD)."""
    torch.set_num_threads(threads)
    warm = 300
    extra = {"precision": precision} if precision != "fp32" else {}  # older checkouts: fp32 only
    extra |= {"update": update} if update != "eager" else {}  # older checkouts: eager only
    extra |= {"n_critics": n_critics, "target_subset": 2} if n_critics > 2 else {}
    cfg = RunConfig(
        seed=0,
        scratch_steps=warm + steps,
        eval_interval=warm + steps,
        learning_starts=warm,
        quiet=True,
        utd=utd,
        **extra,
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


def sb3_train_steps_per_s(
    steps: int, threads: int, utd: int = 1, n_critics: int = 2, sbx: bool = False
) -> float | None:
    """SB3's (or, ``sbx``, SBX's) ``SAC.learn`` after its warm-up and first updates (SBX: its
    JIT compile). SBX takes the actor step on the last of ``utd`` critic steps, as hilserl does
    (``policy_delay``); SB3's SAC has no such option and takes ``utd`` actor steps."""
    try:
        if sbx:
            from sbx import SAC as SB3SAC
        else:
            from stable_baselines3 import SAC as SB3SAC
    except ImportError:
        return None
    torch.set_num_threads(threads)
    env = SPEC.make_env()
    kw = {"policy_delay": utd} if sbx else {"device": "cpu"}
    model = SB3SAC(
        "MlpPolicy",
        env,
        learning_starts=300,
        batch_size=256,
        train_freq=1,
        gradient_steps=utd,
        policy_kwargs={"net_arch": [256, 256], "n_critics": n_critics},
        seed=0,
        verbose=0,
        **kw,
    )
    model.learn(300 + 50)  # warm-up and the first updates
    t = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t)


def _sbx_worker(threads: int, conn) -> None:
    """A process running SBX trials with XLA held to ``threads`` threads (set before jax loads)."""
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "") + " --xla_cpu_multi_thread_eigen="
        f"{'true' if threads > 1 else 'false'} intra_op_parallelism_threads={threads}"
    )
    os.environ["JAX_PLATFORMS"] = "cpu"
    tune_malloc()
    while (job := conn.recv()) is not None:
        try:
            conn.send(sb3_train_steps_per_s(*job, sbx=True))
        except Exception as e:  # noqa: BLE001 - reported, not raised: SBX is optional
            conn.send(f"{type(e).__name__}: {e}")


class SBX:
    """SBX trials in a worker process per thread count, kept for the whole benchmark."""

    def __init__(self):
        self.workers: dict = {}

    def __call__(self, steps: int, threads: int, utd: int, n_critics: int) -> float | None:
        if importlib.util.find_spec("sbx") is None:
            return None
        if threads not in self.workers:
            ctx = mp.get_context("spawn")
            here, there = ctx.Pipe()
            proc = ctx.Process(target=_sbx_worker, args=(threads, there), daemon=True)
            proc.start()
            self.workers[threads] = (proc, here)
        conn = self.workers[threads][1]
        conn.send((steps, threads, utd, n_critics))
        got = conn.recv()
        if isinstance(got, str):
            print(f"  (SBX failed: {got})")
            return None
        return got

    def close(self) -> None:
        for proc, conn in self.workers.values():
            conn.send(None)
            proc.join(30)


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


def _compile_once(args, th: int) -> float:
    """Compile the fused update (a short throwaway trial): the seconds it took, paid once a
    process; the timed trials after it reuse the compiled function."""
    from hilserl.learners import fused

    before = sum(fused.COMPILE_SECONDS.values())
    ours_train_steps_per_s(5, th, args.utd, args.precision, "compiled", args.n_critics)
    return sum(fused.COMPILE_SECONDS.values()) - before


def _notes(utd: int, n: int) -> list[str]:
    out = ["SB3 and SBX tune the temperature (their default); hilserl's scratch arm keeps it fixed"]
    if utd > 1:
        out.append(f"SB3 takes {utd} actor and temperature steps per env step (its SAC has no "
                   "policy delay); SBX and hilserl take one, on the last critic step")  # fmt: skip
    if n > 2:
        out.append(
            f"hilserl's TD target is the min over a random 2 of the {n} target critics (RLPD; "
            "only those 2 are evaluated); SB3's and SBX's over all"
        )
    return out


def train_table(args, out: dict) -> None:
    """Training env steps/s of every contender at each thread count, alternated A B C D."""
    sbx = SBX()
    names = [f"hilserl {u}" for u in args.updates] + ["SB3", "SBX"]
    print(
        f"\ntraining env steps/s ([256, 256], batch 256, UTD {args.utd}, {args.n_critics} critics; "
        f"{args.steps} steps, median of {args.reps}, alternating {' '.join(names)})"
    )
    for note in _notes(args.utd, args.n_critics):
        print(f"  not like for like: {note}")
    out["train"], out["compile_s"] = {}, {}
    print("  " + f"{'threads':>7} " + " ".join(f"{n:>16}" for n in names) + "   ratios")
    for th in args.threads:
        if "compiled" in args.updates:
            out["compile_s"][th] = _compile_once(args, th)
        got: dict = {n: [] for n in names}
        for _ in range(args.reps):
            for u in args.updates:
                got[f"hilserl {u}"].append(ours_train_steps_per_s(
                    args.steps, th, args.utd, args.precision, u, args.n_critics))  # fmt: skip
            for n, f in (("SB3", sb3_train_steps_per_s), ("SBX", sbx)):
                v = f(args.steps, th, args.utd, args.n_critics)
                if v is not None:
                    got[n].append(v)
        med = {n: statistics.median(v) if v else None for n, v in got.items()}
        best = max((med[f"hilserl {u}"], u) for u in args.updates)
        ratios = [f"{best[1]}/{n} {best[0] / med[n]:.2f}x" for n in ("SB3", "SBX") if med[n]]
        cells = " ".join(f"{med[n] if med[n] else float('nan'):>16.1f}" for n in names)
        print(f"  {th:>7} {cells}   {', '.join(ratios)}")
        out["train"][th] = {"runs": got, "median": med}
    for th, c in out["compile_s"].items():
        print(f"  compile of the fused update ({th} thread(s)): {c:.1f} s, once a process")
    for n in ("SB3", "SBX"):
        if not any(out["train"][th]["runs"][n] for th in args.threads):
            print(f"  ({n} not installed: pip install -e '.[bench]')")
    sbx.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1500, help="timed training env steps per trial")
    p.add_argument("--reps", type=int, default=3, help="A B C D alternations per thread count")
    p.add_argument("--utd", type=int, default=1, help="critic updates per env step (both sides)")
    p.add_argument("--no-extras", action="store_true", help="training figures only")
    p.add_argument("--precision", default="fp32", help="hilserl's --precision (SB3 stays fp32)")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="torch thread counts")
    p.add_argument("--n-critics", type=int, default=2, help="critic ensemble size (all sides)")
    p.add_argument(
        "--updates", nargs="+", default=["eager", "compiled"], choices=("eager", "compiled"),
        help="hilserl's --update paths to time",
    )  # fmt: skip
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

    train_table(args, out)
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
