"""Budget curves: each arm's success at each online budget, from one long run per seed.

    .venv/bin/python benchmarks/budget_curves.py runs/budget_push [--episodes 100] [--target 0.9]
        [--figure docs/budget_push.png] [--json FILE] [--against runs/other_setting]

A run made with ``--save-at 10000 20000 40000 ...`` keeps each arm's actor at those steps
(``budget/<arm>_step<N>_final.pt``: exactly what a run of that budget ends with, since nothing
in training depends on the total budget). Every such actor, and the prior, is graded here on
the task's *test* seeds (never used to train or select), ``--episodes`` of them. Printed: per arm
and budget, the success pooled over seeds (Wilson 95 %), the IQM over seeds (stratified
bootstrap 95 %), each seed's rate, the expert steps behind it (demonstrations plus the
interventions taken up to that budget), and per seed the samples to ``--target`` success
("not reached" where no saved budget reaches it). Grades are cached beside each actor
(``*.grade.json``); runs still in progress contribute the budgets they have saved. A finished
run's final actor (``<arm>_final_actor.pt``) is one more budget, its own, so plain runs count.

``--against`` grades a second folder the same way and prints, per arm and budget both have, the
difference in success: pooled (Newcombe 95 %) and the mean per-seed difference over the seeds
both ran (bootstrap 95 %), ranked as ``hilserl report --ablation`` ranks variants.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
from pathlib import Path

import torch

from eval.ablation import ranked
from eval.stats import newcombe_diff_interval, stratified_bootstrap, wilson_interval
from hilserl import tasks
from hilserl.core.evaluate import Evaluator
from hilserl.core.io import atomic_write_json, read_json
from hilserl.core.policies import TorchPolicy, load_actor
from hilserl.core.seeding import TEST_SEED_START

NAME = re.compile(r"(?P<arm>\w+?)_step(?P<step>\d+)_final\.pt$")


def _grade(path: Path, spec, evaluator: Evaluator, n: int) -> dict:
    """The actor's test grade, from its cache while that names this file's bytes (a cache from
    before it named them: while it is newer than the file)."""
    cache, sha = path.with_suffix(".grade.json"), hashlib.sha256(path.read_bytes()).hexdigest()
    if cache.is_file():
        g = read_json(cache)
        fresh = g.get("sha256") == sha or (
            "sha256" not in g and cache.stat().st_mtime >= path.stat().st_mtime
        )
        if g.get("episodes") == n and fresh:
            return g
    r = evaluator(TorchPolicy(load_actor(path, expect_dims=None)))
    g = {"episodes": r.n, "successes": r.successes, "mean_metric": r.mean_metric, "sha256": sha}
    atomic_write_json(cache, g)
    return g


def _interventions_at(run: Path, step: int) -> int:
    """Expert steps the HIL-SERL arm took online up to ``step`` (its curve, finished or not)."""
    m = run / "metrics.json"
    if m.is_file():
        curve = json.loads(m.read_text())["curves"]["hil"]
    else:
        snap = torch.load(run / "state" / "hil.pt", weights_only=False)
        curve = snap["result"]["curve"]
    at = dict(zip(curve["steps"], curve["interventions"], strict=True))
    return int(at.get(step, 0))


def _actors(run: Path, cfg: dict) -> list[tuple[str, int, Path]]:
    """(arm, online step, actor file): the saved budgets, and a finished run's final actors."""
    out = [(m["arm"], int(m["step"]), p) for p in sorted((run / "budget").glob("*_final.pt"))
           if (m := NAME.match(p.name))]  # fmt: skip
    if (run / "metrics.json").is_file():
        for arm in ("hil", "scratch"):
            if (run / f"{arm}_final_actor.pt").is_file():
                out.append((arm, int(cfg[f"{arm}_steps"]), run / f"{arm}_final_actor.pt"))
    return out


def collect(root: Path, episodes: int) -> dict:
    """{arm: {budget: {seed: grade}}} over every seed run under ``root`` (``root`` itself, or
    the runs one or two levels down; ``*`` follows symlinked runs, where ``**`` would not)."""
    out: dict = {}
    found = [root, *root.glob("*"), *root.glob("*/*")]
    runs = [p for p in found if (p / "config.json").is_file() and (p / "prior_actor.pt").is_file()]
    for run in sorted(set(runs)):
        cfg = read_json(run / "config.json")
        actors = _actors(run, cfg)
        if not actors:
            continue
        spec = tasks.get(cfg["env_id"])
        seeds = range(TEST_SEED_START, TEST_SEED_START + episodes)
        ev = Evaluator(spec, seeds, cfg.get("success_radius"))
        corr = int(torch.load(run / "corrections.pt", weights_only=False)["obs"].shape[0])
        prior = _grade(run / "prior_actor.pt", spec, ev, episodes)
        out.setdefault("prior", {}).setdefault(0, {})[cfg["seed"]] = prior | {"expert": corr}
        for arm, step, path in actors:
            g = _grade(path, spec, ev, episodes)
            live = _interventions_at(run, step) if arm == "hil" else 0
            g["expert"] = 0 if arm == "scratch" else corr + live
            out.setdefault(arm, {}).setdefault(step, {})[cfg["seed"]] = g
        ev.close()
    return out


def _pooled(g: dict) -> tuple[int, int]:
    """(successes, episodes) over the seeds of one arm's budget point."""
    return sum(x["successes"] for x in g.values()), sum(x["episodes"] for x in g.values())


def _rate(x: dict) -> float:
    return x["successes"] / x["episodes"]


def table(res: dict, target: float) -> tuple[str, dict]:
    lines = ["arm       budget  seeds  pooled success [95% CI]    IQM [95% CI]        expert "
             "steps  per seed"]  # fmt: skip
    summary: dict = {}
    for arm, by_budget in res.items():
        for step in sorted(by_budget):
            g = by_budget[step]
            k, n = _pooled(g)
            lo, hi = wilson_interval(k, n)
            rates = [_rate(x) for x in g.values()]
            iqm, ilo, ihi = stratified_bootstrap({"push": rates})
            expert = sum(x["expert"] for x in g.values()) / len(g)
            per = " ".join(f"{s}:{_rate(x):.2f}" for s, x in sorted(g.items()))
            lines.append(f"{arm:<9} {step:>6,}  {len(g):>5}  {k:>4}/{n:<5} {k / n:.2f} "
                         f"[{lo:.2f}, {hi:.2f}]  {iqm:.2f} [{ilo:.2f}, {ihi:.2f}]  "
                         f"{expert:>12,.0f}  {per}")  # fmt: skip
            summary.setdefault(arm, {})[step] = {
                "successes": k, "n": n, "ci": [lo, hi], "iqm": iqm, "iqm_ci": [ilo, ihi],
                "expert_steps": expert, "per_seed": {s: _rate(x) for s, x in g.items()},
            }  # fmt: skip
    lines.append("")
    lines.append(f"samples to {target:.2f} test success (first saved budget reaching it):")
    for arm, by_budget in res.items():
        seeds = sorted({s for g in by_budget.values() for s in g})
        cells = []
        for s in seeds:
            hit = [b for b in sorted(by_budget)
                   if s in by_budget[b] and _rate(by_budget[b][s]) >= target]  # fmt: skip
            cells.append(f"seed {s}: {f'{hit[0]:,}' if hit else 'not reached'}")
        lines.append(f"  {arm:<8} " + ", ".join(cells))
    return "\n".join(lines), summary


def against(res: dict, other: dict) -> str:
    """``res`` - ``other`` per arm and budget both have, on the seeds both have: pooled and
    per-seed, with the verdict."""
    lines = ["arm       budget  seeds  success - other, pooled [Newcombe 95%]  per seed "
             "[bootstrap 95%]  verdict"]  # fmt: skip
    for arm in res:
        for step in sorted(set(res[arm]) & set(other.get(arm, {}))):
            common = sorted(set(res[arm][step]) & set(other[arm][step]))
            if not common:
                continue
            a = {s: res[arm][step][s] for s in common}
            b = {s: other[arm][step][s] for s in common}
            (ka, na), (kb, nb) = _pooled(a), _pooled(b)
            lo, hi = newcombe_diff_interval(ka, na, kb, nb)
            d = [_rate(a[s]) - _rate(b[s]) for s in common]
            per, verdict = "-", "not ranked (under two common seeds)"
            if len(d) > 1:
                m, plo, phi = stratified_bootstrap({"seeds": d}, lambda x: float(x.mean()))
                per, verdict = f"{m:+.2f} [{plo:+.2f}, {phi:+.2f}]", ranked((lo, hi), (plo, phi))
            lines.append(f"{arm:<9} {step:>6,}  {len(common):>5}  {ka / na - kb / nb:+.2f} "
                         f"[{lo:+.2f}, {hi:+.2f}] ({ka}/{na} against {kb}/{nb})  {per}  "
                         f"{verdict}")  # fmt: skip
    return "\n".join(lines)


def figure(summary: dict, path: Path, extra: dict | None = None) -> None:
    """Success against expert steps for every arm, one point per budget (the human-effort axis)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    for arm, by_budget in summary.items():
        steps = sorted(by_budget)
        x = [by_budget[b]["expert_steps"] for b in steps]
        y = [by_budget[b]["successes"] / by_budget[b]["n"] for b in steps]
        err = [[yy - by_budget[b]["ci"][0] for b, yy in zip(steps, y, strict=True)],
               [by_budget[b]["ci"][1] - yy for b, yy in zip(steps, y, strict=True)]]  # fmt: skip
        ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=arm)
        for b, xx, yy in zip(steps, x, y, strict=True):
            ax.annotate(f"{b // 1000}k", (xx, yy), textcoords="offset points", xytext=(4, 4),
                        fontsize=7)  # fmt: skip
    for i, (name, e) in enumerate((extra or {}).items()):  # imitation arms: one point each
        y = e["successes"] / e["n"]
        ax.errorbar([e["expert_steps"]], [y], yerr=[[y - e["ci"][0]], [e["ci"][1] - y]],
                    marker="sdP^v"[i % 5], capsize=3, linestyle="none", label=name)  # fmt: skip
    ax.set_xlabel("expert steps (demonstrations + interventions)")
    ax.set_ylabel("test success (pooled over seeds, 95% CI)")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=120)


def _only(res: dict, seeds: list[int] | None) -> dict:
    """``res`` restricted to the seed runs in ``seeds`` (all when None)."""
    if seeds is None:
        return res
    res = {arm: {b: {s: g for s, g in by.items() if s in seeds} for b, by in r.items()}
           for arm, r in res.items()}  # fmt: skip
    return {arm: {b: by for b, by in r.items() if by} for arm, r in res.items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root", help="a sweep folder of runs made with --save-at")
    p.add_argument("--episodes", type=int, default=100, help="test episodes per actor")
    p.add_argument("--target", type=float, default=0.9, help="success for samples-to-target")
    p.add_argument("--figure", default="", help="write the success-vs-expert-steps figure here")
    p.add_argument("--json", default="", help="write the table's figures here")
    p.add_argument("--seeds", type=int, nargs="*", default=None, help="only these seed runs")
    p.add_argument("--imitation", default="", help="imitation.py --json output: drawn as points")
    p.add_argument("--against", default="", help="a second folder: the differences from it")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    res = _only(collect(Path(a.root), a.episodes), a.seeds)
    if not res:
        print(f"no finished run or budget/*_final.pt under {a.root}", file=sys.stderr)
        return 2
    text, summary = table(res, a.target)
    print(text)
    if a.against:
        other = _only(collect(Path(a.against), a.episodes), a.seeds)
        print(f"\n{a.root} against {a.against}:\n" + against(res, other))
    if a.figure:
        extra = read_json(a.imitation) if a.imitation else {}
        figure(summary, Path(a.figure), extra)
    if a.json:
        atomic_write_json(a.json, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
