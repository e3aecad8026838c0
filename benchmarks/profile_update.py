"""Where one SAC update spends its time, split by phase, at a fixed thread count.

    .venv/bin/python benchmarks/profile_update.py [--threads 1] [--updates 300] [--utd 1]
        [--actor-utd 1] [--n-critics 2] [--target-subset 2] [--layer-norm] [--ops] [--no-compiled]
        [--hidden 256 256] [--actor-hidden 512 512 512]

Builds the learners of the speed benchmark's workload (networks [256, 256] unless --hidden or
--actor-hidden say otherwise, batch 256, the reach task's sizes), fills a replay with random
transitions, and times each phase of ``SAC.update`` separately (median over updates,
``time.perf_counter`` around each phase): the batch gather, the TD target (actor on s', target
critics), the critic's forward + backward, its optimiser step, the actor's forward + backward
through the critics, its optimiser step, and the Polyak average. Then the compiled update
(``--update compiled``: one graph, so two phases: the critic-only update of a UTD step's first
calls and the one with the actor), alternated with the eager ``SAC.update``, and each against
its matmul floor (its matmul FLOPs at the rate a lone (E, 256, 256) ``bmm`` reaches here).
``--ops`` also prints torch.profiler's top operators.
Not a test.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import sys
import time

import torch

from hilserl.config import RunConfig
from hilserl.core.system import tune_malloc
from hilserl.experiment import Dims, make_nets, make_replay, sac_config, torch_gen
from hilserl.learners.nets import polyak_
from hilserl.learners.sac import SAC, sac_actor_loss
from hilserl.learners.td import critic_loss, td_target

try:
    from hilserl.core.system import autocast
except ImportError:  # a checkout from before --precision: float32 only

    def autocast(precision):
        import contextlib

        return contextlib.nullcontext()


from hilserl.tasks.pusher_reach import SPEC

PHASES = ("sample", "target", "critic_fwd_bwd", "critic_opt", "actor_fwd_bwd", "actor_opt",
          "polyak")  # fmt: skip


def build(args) -> tuple[SAC, object, RunConfig]:
    extra = {"precision": args.precision} if args.precision != "fp32" else {}
    if args.target_subset:
        extra["target_subset"] = args.target_subset
    cfg = RunConfig(seed=0, n_critics=args.n_critics, layer_norm=args.layer_norm,
                    hidden=args.hidden, actor_hidden=args.actor_hidden or [], **extra)  # fmt: skip
    cfg = cfg.resolved(SPEC)
    dims = Dims.of(SPEC)
    actor, critic = make_nets(cfg, dims, "bench")
    sac = SAC(actor, critic, copy.deepcopy(critic), sac_config(cfg), torch_gen(0, "bench", "cpu"))
    replay = make_replay(cfg, dims, "bench", None, 20_000)
    g = torch.Generator().manual_seed(0)
    for _ in range(5_000):
        o = torch.randn(dims.obs_dim, generator=g)
        a = torch.rand(dims.act_dim, generator=g) * 2 - 1
        replay.add(o, a, torch.rand(1, generator=g), o + 0.01, 0.0, 0.0)
    return sac, replay, cfg


def phased_update(sac: SAC, replay, cfg) -> dict[str, float]:
    """``SAC.update`` with the sac objective, each phase timed (the same ops in the same order)."""
    c, t = sac.cfg, {}
    clock = time.perf_counter
    t0 = clock()
    batch = replay.sample(cfg.batch_size)
    t1 = clock()
    precision = getattr(c, "precision", "fp32")
    with autocast(precision):
        target = td_target(
            sac.actor, sac.critic_target, batch, c.gamma, sac.gen, sac.alpha, c.target_subset
        )
    t2 = clock()
    with autocast(precision):
        q_loss, _ = critic_loss(sac.critic, batch, target)
    sac.critic_opt.zero_grad()
    q_loss.backward()
    t3 = clock()
    sac.critic_opt.step()
    t4 = clock()
    sac.critic.requires_grad_(False)
    with autocast(precision):
        a_loss, _ = sac_actor_loss(sac.actor, sac.critic, batch.obs, sac.alpha, sac.gen, c.actor_q)
    sac.critic.requires_grad_(True)
    sac.actor_opt.zero_grad()
    a_loss.backward()
    t5 = clock()
    sac.actor_opt.step()
    t6 = clock()
    polyak_(sac.critic_target, sac.critic, c.tau)
    t7 = clock()
    stamps = (t0, t1, t2, t3, t4, t5, t6, t7)
    for i, name in enumerate(PHASES):
        t[name] = stamps[i + 1] - stamps[i]
    return t


def matmul_flops(cfg: RunConfig, dims) -> dict[str, float]:
    """The update's matmul FLOPs by phase (2 m n k each): what no fusion can remove."""
    b, e = cfg.batch_size, cfg.n_critics
    s = cfg.target_subset if cfg.target_subset and cfg.target_subset < e else e
    a_sizes = [dims.obs_dim, *cfg.actor_layers()]
    c_sizes = [dims.obs_dim + dims.act_dim, *cfg.hidden, 1]
    pairs = zip(a_sizes, a_sizes[1:], strict=False)
    actor = sum(2 * b * i * o for i, o in pairs) + 2 * b * a_sizes[-1] * 2 * dims.act_dim
    actor_in = actor - 2 * b * a_sizes[0] * a_sizes[1]  # input grads: not of the first layer
    critic = sum(2 * b * i * o for i, o in zip(c_sizes, c_sizes[1:], strict=False))
    critic_in = critic - 2 * b * c_sizes[0] * c_sizes[1]
    return {
        "target": actor + s * critic,
        "critic_fwd_bwd": e * (2 * critic + critic_in),
        "actor_fwd_bwd": 2 * actor + actor_in + e * (2 * critic),
    }


def gflops(e: int) -> float:
    """GFLOP/s of a lone (E, 256, 256) x (E, 256, 256) bmm on this thread count (best of 30)."""
    x, w = torch.randn(e, 256, 256), torch.randn(e, 256, 256)
    ts = []
    for _ in range(30):
        t = time.perf_counter()
        torch.bmm(x, w)
        ts.append(time.perf_counter() - t)
    return 2 * e * 256**3 / min(ts) / 1e9


def compiled_phases(sac: SAC, replay, cfg, n: int) -> None:
    """The compiled update beside the eager one, alternated, from the same state."""
    from hilserl.learners.fused_sac import FusedSAC

    a, c, t = (copy.deepcopy(m) for m in (sac.actor, sac.critic, sac.critic_target))
    fast = FusedSAC(a, c, t, sac.cfg, torch_gen(0, "bench", "cpu"))
    fast.load_state_dict(sac.state_dict())
    t0 = time.perf_counter()
    for ua in (False, True):
        fast.update(replay.sample(cfg.batch_size), ua)
    print(f"compiled update: {time.perf_counter() - t0:.1f} s to compile (once a process)")
    rows: dict = {k: [] for k in ("eager critic-only", "eager with actor", "compiled critic-only",
                                  "compiled with actor")}  # fmt: skip
    for _ in range(n):
        batch = replay.sample(cfg.batch_size)
        for name, learner in (("eager", sac), ("compiled", fast)):
            for ua, what in ((False, "critic-only"), (True, "with actor")):
                t = time.perf_counter()
                learner.update(batch, ua)
                rows[f"{name} {what}"].append(time.perf_counter() - t)
    fl = matmul_flops(cfg, Dims.of(SPEC))
    rate = gflops(cfg.n_critics) * 1e9
    floor = {"critic-only": (fl["target"] + fl["critic_fwd_bwd"]) / rate,
             "with actor": sum(fl.values()) / rate}  # fmt: skip
    print(f"eager vs compiled, median of {n} alternated (floor at {rate / 1e9:.0f} GFLOP/s):")
    for k, v in rows.items():
        f = floor[k.split(" ", 1)[1]]
        print(f"  {k:>21} {statistics.median(v) * 1e3:7.2f} ms   floor {f * 1e3:6.2f} ms")


def utd_step(sac: SAC, replay, cfg, args) -> float:
    """Median seconds of one env step's updates at ``args.utd`` (eager), the actor on the last
    ``args.actor_utd``."""
    times = []
    for _ in range(max(args.updates // args.utd, 20)):
        t = time.perf_counter()
        for k in range(args.utd):
            sac.update(replay.sample(cfg.batch_size), k >= args.utd - args.actor_utd)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--updates", type=int, default=300)
    p.add_argument("--n-critics", type=int, default=2)
    p.add_argument("--layer-norm", action="store_true")
    p.add_argument("--target-subset", type=int, default=0, help="TD target's subset (0: all)")
    p.add_argument("--no-compiled", action="store_true", help="skip the compiled update")
    p.add_argument("--precision", default="fp32", choices=("fp32", "bf16", "auto"))
    p.add_argument("--ops", action="store_true", help="also print torch.profiler's top ops")
    p.add_argument("--utd", type=int, default=1,
                   help="also time one env step's updates at this UTD: critic-only ones, the "
                   "actor on the last (as a run does)")  # fmt: skip
    p.add_argument("--actor-utd", type=int, default=1,
                   help="with --utd: the actor steps on the last N (at most --utd)")  # fmt: skip
    p.add_argument("--hidden", type=int, nargs="+", default=[256, 256], help="the critics' layers")
    p.add_argument("--actor-hidden", type=int, nargs="+", default=None,
                   help="the actor's layers (default: --hidden's)")  # fmt: skip
    args = p.parse_args(argv)
    if not 1 <= args.actor_utd <= args.utd:
        p.error("--actor-utd must be between 1 and --utd")
    tune_malloc()
    torch.set_num_threads(args.threads)
    sac, replay, cfg = build(args)
    for _ in range(50):
        phased_update(sac, replay, cfg)
    rows = [phased_update(sac, replay, cfg) for _ in range(args.updates)]
    whole = []
    for _ in range(args.updates):
        batch = replay.sample(cfg.batch_size)
        t = time.perf_counter()
        sac.update(batch)
        whole.append(time.perf_counter() - t)
    med = {k: statistics.median(r[k] for r in rows) * 1e3 for k in PHASES}
    nets = f"critics {cfg.hidden}, actor {list(cfg.actor_layers())}"
    print(f"one update, {args.threads} thread(s), E={args.n_critics}, {nets}, "
          f"median of {args.updates}:")  # fmt: skip
    for k, v in med.items():
        print(f"  {k:>15} {v:6.2f} ms")
    print(f"  {'sum':>15} {sum(med.values()):6.2f} ms;  SAC.update alone "
          f"{statistics.median(whole) * 1e3:.2f} ms")  # fmt: skip
    if args.utd > 1:
        print(f"  one env step at UTD {args.utd}: {utd_step(sac, replay, cfg, args) * 1e3:.2f} ms "
              f"({args.utd - args.actor_utd} critic-only updates, then {args.actor_utd} with "
              "the actor; median)")  # fmt: skip
    fl = matmul_flops(cfg, Dims.of(SPEC))
    rate = gflops(args.n_critics) * 1e9
    print(f"  matmul floor (at {rate / 1e9:.0f} GFLOP/s): "
          + ", ".join(f"{k} {v / rate * 1e3:.2f} ms" for k, v in fl.items()))  # fmt: skip
    if not args.no_compiled and args.precision == "fp32":
        compiled_phases(sac, replay, cfg, args.updates)
    if args.ops:
        from torch.profiler import ProfilerActivity, profile

        with profile(activities=[ProfilerActivity.CPU]) as prof:
            for _ in range(50):
                sac.update(replay.sample(cfg.batch_size))
        print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=25))
    return 0


if __name__ == "__main__":
    sys.exit(main())
