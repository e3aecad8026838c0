"""Where one SAC update spends its time, split by phase, at a fixed thread count.

    .venv/bin/python benchmarks/profile_update.py [--threads 1] [--updates 300] [--utd 1]
        [--n-critics 2] [--layer-norm] [--ops]

Builds the learners of the speed benchmark's workload (networks [256, 256], batch 256, the
reach task's sizes), fills a replay with random transitions, and times each phase of
``SAC.update`` separately (median over updates, ``time.perf_counter`` around each phase): the
batch gather, the TD target (actor on s', target critics), the critic's forward + backward,
its optimiser step, the actor's forward + backward through the critics, its optimiser step,
and the Polyak average. ``--ops`` also prints torch.profiler's top operators. Not a test.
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
    cfg = RunConfig(seed=0, n_critics=args.n_critics, layer_norm=args.layer_norm, **extra).resolved(
        SPEC
    )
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
        target = td_target(sac.actor, sac.critic_target, batch, c.gamma, sac.gen, sac.alpha)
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


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--updates", type=int, default=300)
    p.add_argument("--n-critics", type=int, default=2)
    p.add_argument("--layer-norm", action="store_true")
    p.add_argument("--precision", default="fp32", choices=("fp32", "bf16", "auto"))
    p.add_argument("--ops", action="store_true", help="also print torch.profiler's top ops")
    args = p.parse_args(argv)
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
    print(f"one update, {args.threads} thread(s), E={args.n_critics}, median of {args.updates}:")
    for k, v in med.items():
        print(f"  {k:>15} {v:6.2f} ms")
    print(f"  {'sum':>15} {sum(med.values()):6.2f} ms;  SAC.update alone "
          f"{statistics.median(whole) * 1e3:.2f} ms")  # fmt: skip
    if args.ops:
        from torch.profiler import ProfilerActivity, profile

        with profile(activities=[ProfilerActivity.CPU]) as prof:
            for _ in range(50):
                sac.update(replay.sample(cfg.batch_size))
        print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=25))
    return 0


if __name__ == "__main__":
    sys.exit(main())
