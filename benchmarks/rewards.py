"""What a learned reward costs: HIL-SERL on push with the dense, the true sparse and the learned
(classifier) reward, side by side, from finished run folders.

    .venv/bin/python benchmarks/rewards.py --run dense=runs/push_rec sparse=runs/push_sparse_rec \
        classifier=runs/push_clf classifier2=runs/push_clf2 [--against sparse] [--markdown]

Each ``NAME=FOLDER`` is one reward setting's runs (one per seed, seeds matched across
settings). Per setting: the prior alone and HIL-SERL's final online policy on the test seeds
(Wilson 95 %, pooled), per seed, samples-to-threshold, and the difference against ``--against``
per seed (Newcombe 95 %, the same test seeds). The dense runs are evaluated on the dense env,
where success is judged at the time limit (the puck must be *on* the goal at step 100); sparse
and classifier runs on the sparse env, where reaching the goal once ends the episode as a
success. So every final policy is also re-graded here on the sparse env's criterion, the column
that compares all settings on one scale. The classifier's quality and its online false-positive
endings come from each run's metrics.json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from eval.ablation import load_variant
from eval.stats import excludes_zero, newcombe_diff_interval, wilson_interval


def regrade(run: dict, which: str = "hil_final", task: str = "pusher_push_sparse") -> int:
    """Successes of the run's ``<which>_actor.pt`` on its test seeds, judged by ``task``."""
    from hilserl import tasks
    from hilserl.core.evaluate import Evaluator
    from hilserl.core.io import read_json
    from hilserl.core.policies import TorchPolicy, load_actor

    spec = tasks.get(task)
    start = read_json(Path(run["run_dir"]) / "config.json")["test_seed_start"]
    seeds = range(start, start + run["n_pooled"])
    ev = Evaluator(spec, seeds, run["success_radius"])
    r = ev(TorchPolicy(load_actor(Path(run["run_dir"]) / f"{which}_actor.pt")))
    ev.close()
    return r.successes


def _ci(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} = {k / n:.2f} [{lo:.2f}, {hi:.2f}]"


def _f(v) -> str:
    return "n/a" if v is None else f"{v:.3f}"


def table(settings: dict[str, list[dict]], against: str) -> tuple[list[str], list[list[str]]]:
    header = ["reward", "evaluated on", "prior (pooled)", "HIL-SERL final (pooled)",
              "per seed", "sparse criterion: prior -> final (pooled)", "samples to threshold",
              f"final - {against}, sparse criterion, per seed (Newcombe)", "classifier P / R / FPR",
              "online endings: FP / all"]  # fmt: skip
    base = {r["seed"]: r for r in settings.get(against, [])}
    rows, graded = [], {}
    # the baseline first, so every other setting's difference can be taken against it
    order = sorted(settings, key=lambda k: k != against)
    for name in order:
        runs = settings[name]
        n = sum(r["n_pooled"] for r in runs)
        kp = sum(r["prior_successes"] for r in runs)
        kf = sum(r["hil_final_successes"] for r in runs)
        regraded = {r["seed"]: regrade(r) for r in runs}
        prior_regraded = sum(regrade(r, "prior") for r in runs)
        graded[name] = regraded
        diffs = []
        for r in runs:
            b = graded.get(against, {}).get(r["seed"])
            if b is None or name == against:
                continue
            lo, hi = newcombe_diff_interval(regraded[r["seed"]], r["n_pooled"], b,
                                            base[r["seed"]]["n_pooled"])  # fmt: skip
            diffs.append(
                f"s{r['seed']} [{lo:+.2f}, {hi:+.2f}]{'*' if excludes_zero(lo, hi) else ''}"
            )
        # the oracle's classifier is trained (the same pipeline) but never rewards: not shown
        clf = [r["classifier"] for r in runs if r.get("classifier") and r["reward"] != "oracle"]
        quality = " ; ".join(
            f"{_f(c['heldout']['precision'])}/{_f(c['heldout']['recall'])}/{_f(c['heldout']['fpr'])}"
            for c in clf
        )
        ends = [c["online"]["hil"]["total"] for c in clf if "hil" in c["online"]]
        fp = (
            f"{sum(t['fp_ends'] for t in ends)} / {sum(t['pred_ends'] for t in ends)}"
            if ends
            else "-"
        )
        learned = runs[0].get("reward") in ("classifier", "oracle")
        thr = [r["hil_steps_to_threshold"] for r in runs]
        rows.append([
            name, runs[0]["task"] + (" (true success)" if learned else ""),
            _ci(kp, n), _ci(kf, n), " / ".join(str(r["hil_final_successes"]) for r in runs),
            f"{_ci(prior_regraded, n)} -> {_ci(sum(regraded.values()), n)}",
            " / ".join("-" if t is None else f"{t:,}" for t in thr),
            ", ".join(diffs) or "-", quality or "-", fp,
        ])  # fmt: skip
    return header, rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", nargs="+", required=True, metavar="NAME=FOLDER")
    p.add_argument("--against", default="sparse", help="the setting the differences are against")
    p.add_argument("--markdown", action="store_true")
    args = p.parse_args(argv)
    settings = {}
    for item in args.run:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            p.error(f"--run takes NAME=FOLDER, got {item!r}")
        try:
            settings[name] = load_variant(Path(folder))
        except (FileNotFoundError, ValueError) as e:
            p.error(str(e))
    header, rows = table(settings, args.against)
    if args.markdown:
        for r in [header, ["---"] * len(header), *rows]:
            print("| " + " | ".join(r) + " |")
    else:
        for r in rows:
            print("\n".join(f"{h:>40}: {c}" for h, c in zip(header, r, strict=True)), end="\n\n")
    print("* the difference CI excludes zero; threshold = the task's samples-to-threshold line")
    return 0


if __name__ == "__main__":
    sys.exit(main())
