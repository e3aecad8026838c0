"""The online fine-tuning ablation (what makes HIL-SERL *improve* its prior), on seeds 0-2.

    .venv/bin/python benchmarks/ablation.py [--seeds 0 1 2] [--workers 2] [--only ref bc ...]
    .venv/bin/python benchmarks/ablation.py --env pusher_push [--seeds 0] [--only rec no_iv ...]

On reach the variants add one stabilizer to the reference setting; on push (``PUSH_VARIANTS``)
each takes one away from, or changes one thing in, the contact preset (leave-one-out: UTD 2 on
the eager update, ``PUSH_BASE``; the dense push's own preset is UTD 10), the preset applied first
as ``hilserl run --env`` does.

Every variant is plain ``hilserl run`` flags, run HIL-SERL-only (``--arms hil``: the comparison
here is the online policy against the prior alone) into ``runs/ablation/<variant>/seed<S>``,
all jobs in one process pool; finished runs are skipped, so an interrupted ablation resumes.
Then it prints ``hilserl report --ablation`` over the variants. The recommended setting is run
with both arms by ``hilserl sweep`` (docs/studies/reach.md), so scratch SAC gets the same
stabilizers.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from eval import ablation
from hilserl.cli import _config, build_parser
from hilserl.config import RunConfig
from hilserl.experiment.sweep import _prepare, plan, run_local

# name -> flags, in the order of docs/studies/reach.md's table
VARIANTS = {
    "ref": [],  # the reference chapter's setting: plain SAC, uniform replay, UTD 1, twin critics
    "symmetric": ["--symmetric"],
    "layernorm": ["--layer-norm"],
    "utd4": ["--utd", "4"],
    "ensemble10": ["--n-critics", "10", "--target-subset", "2", "--actor-q", "mean"],
    "autoalpha": ["--auto-alpha", "--target-entropy", "-1"],
    "awac": ["--actor-objective", "awac"],
    "sac_bc": ["--actor-objective", "sac_bc"],
    "combo": ["--symmetric", "--layer-norm", "--actor-objective", "sac_bc"],
    "combo_iv": ["--symmetric", "--layer-norm", "--actor-objective", "sac_bc", "--interventions"],
    # added after utd4 alone was the only variant without a dip on its first seeds
    "utd4_bc": ["--utd", "4", "--actor-objective", "sac_bc"],
    "utd4_bc_iv": ["--utd", "4", "--actor-objective", "sac_bc", "--interventions"],
    # the online issue's review: the prior's critics trained with online SAC's entropy term
    "prior_entropy": ["--prior-entropy"],
    "utd4_bc_pe": ["--utd", "4", "--actor-objective", "sac_bc", "--prior-entropy"],
}


# push: leave-one-out from the recommended preset (docs/studies/push.md)
PUSH_VARIANTS = {
    "rec": [],
    "no_iv": ["--no-interventions"],
    "no_bc": ["--actor-objective", "sac"],
    "bc_held": ["--bc-decay-steps", "20000"],
    "no_symmetric": ["--no-symmetric"],
    "no_layernorm": ["--no-layer-norm"],
    "utd1": ["--utd", "1"],
    "utd4": ["--utd", "4"],
    "ensemble10": ["--n-critics", "10", "--target-subset", "2", "--actor-q", "mean"],
    "autoalpha": ["--auto-alpha"],
    "gamma99": ["--gamma", "0.99"],
    "prior_entropy": ["--prior-entropy"],
    "awac_loglik": ["--awac-loss", "loglik"],
}
VARIANT_SETS = {"pusher_push": PUSH_VARIANTS, "pusher_push_sparse": PUSH_VARIANTS}
# every push variant starts from the contact preset (UTD 2, the eager update, float32), which
# the push pages' leave-one-out was measured from; the dense push's own preset is UTD 10
PUSH_BASE = ["--utd", "2", "--update", "eager", "--precision", "fp32"]


def variant_config(flags: list[str], env: str = "") -> RunConfig:
    # the task as the user spelled it (runs record it; reach: the default id, as its sweeps)
    argv = ["run", *(["--env", env] if env else []), "--arms", "hil", "--quiet", *flags]
    return _config(RunConfig, build_parser().parse_args(argv))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--env", default="", help="a suite task (default: pusher_reach)")
    p.add_argument("--out", default="", help="default runs/ablation (reach), runs/ablation_<task>")
    p.add_argument("--only", nargs="+", default=None)
    args = p.parse_args(argv)
    from hilserl import tasks

    task = tasks.get(args.env or "pusher_reach").name
    variants = VARIANT_SETS.get(task, VARIANTS)
    names = args.only or list(variants)
    unknown = [n for n in names if n not in variants]
    if unknown:
        p.error(f"unknown variant {unknown[0]!r}; {task} has: {', '.join(variants)}")
    out = Path(args.out or ("runs/ablation" if task == "pusher_reach" else f"runs/ablation_{task}"))
    jobs = []
    for name in names:
        flags = [*(PUSH_BASE if variants is PUSH_VARIANTS else []), *variants[name]]
        for cfg in plan(variant_config(flags, args.env), args.seeds, out / name):
            prepared = _prepare(cfg)
            if prepared is not None:
                jobs.append((cfg, prepared))
    print(
        f"ablation: {len(names)} variants x {len(args.seeds)} seeds, {len(jobs)} runs to do",
        flush=True,
    )
    t = time.perf_counter()
    results: list[dict] = []
    if jobs:
        run_local(jobs, args.workers, _NoBar(), results)
    failed = [r for r in results if "error" in r]
    print(f"ablation wall-clock: {time.perf_counter() - t:.0f} s, {len(failed)} failed")
    rows = ablation.build([out / n for n in names])
    print(ablation.to_text(rows))
    (out / "ablation.md").write_text(ablation.to_text(rows, markdown=True))
    return 1 if failed else 0


class _NoBar:
    def update(self, n: int) -> None:
        print(".", end="", flush=True)


if __name__ == "__main__":
    sys.exit(main())
