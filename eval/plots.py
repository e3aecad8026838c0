"""Curve figures from saved metrics: eval mean final metric vs online samples, both arms.

Each function returns a matplotlib ``Figure``; writing it is the caller's
(``hilserl.cli.report``)."""

from __future__ import annotations

import io
import os
from pathlib import Path

from hilserl.config import ARMS as ONLINE_ARMS


def _mplconfigdir() -> Path:
    # matplotlib caches fonts under $HOME by default; keep that inside the (git-ignored) project
    repo = Path(__file__).resolve().parents[1]
    return (repo if (repo / "pyproject.toml").is_file() else Path.cwd()) / ".cache" / "matplotlib"


if "MPLCONFIGDIR" not in os.environ:
    _mplconfigdir().mkdir(parents=True, exist_ok=True)
    os.environ["MPLCONFIGDIR"] = str(_mplconfigdir())

import matplotlib  # noqa: E402

matplotlib.use("Agg")  # headless: no display, no GUI toolkit

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from eval.runs import ARM_NAMES, group_runs  # noqa: E402

COLORS = {"hil": "tab:blue", "scratch": "tab:orange", "prior": "tab:green"}


def _reference_lines(ax, threshold: float, random_metric: float) -> None:
    ax.axhline(threshold, ls="--", color="black", lw=1, label=f"threshold {threshold:.2f} m")
    ax.axhline(
        random_metric, ls=":", color="gray", lw=1.5, label=f"random policy {random_metric:.3f} m"
    )
    ax.set_xlabel("online environment samples")
    ax.set_ylabel("eval mean final distance (m)")
    ax.grid(alpha=0.3)


def png_bytes(fig) -> bytes:
    """The figure as PNG bytes; the figure is closed."""
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=120)
    finally:
        plt.close(fig)
    return buf.getvalue()


def run_curve(metrics: dict):
    """One run: each arm's eval curve, the prior as a dot at step 0, threshold and random lines."""
    curves = {arm: metrics["curves"][arm] for arm in ONLINE_ARMS if arm in metrics["curves"]}
    iv = curves.get("hil", {}).get("interventions")
    with_iv = bool(iv) and iv[-1] > 0
    if with_iv:  # a second panel: the stand-in human's intervention rate over online steps
        fig, (ax, ax_iv) = plt.subplots(
            2, 1, figsize=(7, 6), layout="constrained", sharex=True, height_ratios=[3, 1]
        )
    else:
        fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    for arm, curve in curves.items():
        ax.plot(
            curve["steps"],
            curve["metric"],
            marker="o",
            ms=3,
            color=COLORS[arm],
            label=ARM_NAMES[arm],
        )
    ax.plot(
        [0],
        [metrics["prior_eval_metric"]],
        "o",
        ms=8,
        color=COLORS["prior"],
        label="prior (0 samples)",
    )
    _reference_lines(ax, metrics["threshold"], metrics["random_eval_metric"])
    ax.set_title(f"{metrics['env_id']}, seed {metrics['seed']}")
    ax.legend(fontsize="small")
    if with_iv:
        steps = np.asarray(curves["hil"]["steps"])
        rate = np.diff(np.asarray(iv)) / np.maximum(np.diff(steps), 1)
        ax_iv.step(steps[1:], rate, where="pre", color=COLORS["hil"])
        ax_iv.set_ylabel("intervention rate")
        ax_iv.set_xlabel("online environment samples")
        ax_iv.set_ylim(0, max(0.05, float(rate.max()) * 1.2))
        ax_iv.grid(alpha=0.3)
    return fig


def _mean_curve(curves: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """Mean over seeds; where eval steps differ, on the union of steps inside their common span."""
    curves = [(np.asarray(c["steps"], float), np.asarray(c["metric"], float)) for c in curves]
    curves = [(s, d) for s, d in curves if len(s)]
    if not curves:
        return np.empty(0), np.empty(0)
    if all(np.array_equal(s, curves[0][0]) for s, _ in curves):
        return curves[0][0], np.mean([d for _, d in curves], axis=0)
    grid = np.unique(np.concatenate([s for s, _ in curves]))
    grid = grid[(grid >= max(s[0] for s, _ in curves)) & (grid <= min(s[-1] for s, _ in curves))]
    return grid, np.mean([np.interp(grid, s, d) for s, d in curves], axis=0)


def multi_seed_curves(runs: list[dict]):
    """Per-seed curves (thin) and their mean (thick) for each arm; one panel per swept value."""
    groups = group_runs(runs)
    fig, axes = plt.subplots(
        1,
        len(groups),
        figsize=(7 * len(groups), 4.5),
        squeeze=False,
        sharey=True,
        layout="constrained",
    )
    for ax, (swept, group) in zip(axes[0], groups, strict=True):
        for arm in ONLINE_ARMS:
            curves = [r["curves"][arm] for r in group if arm in r["curves"]]
            if not curves:
                continue
            for curve in curves:
                ax.plot(curve["steps"], curve["metric"], lw=0.8, alpha=0.35, color=COLORS[arm])
            steps, mean = _mean_curve(curves)
            ax.plot(
                steps,
                mean,
                lw=2.5,
                color=COLORS[arm],
                label=f"{ARM_NAMES[arm]} (mean of {len(group)})",
            )
        priors = [r["prior_eval_metric"] for r in group]
        ax.plot([0] * len(priors), priors, "o", ms=4, alpha=0.5, color=COLORS["prior"])
        ax.plot([0], [np.mean(priors)], "o", ms=8, color=COLORS["prior"], label="prior (0 samples)")
        _reference_lines(
            ax, group[0]["threshold"], float(np.mean([r["random_eval_metric"] for r in group]))
        )
        where = f"--{swept['flag']} {swept['value']}, " if swept else ""
        ax.set_title(f"{group[0]['env_id']}, {where}seeds {[r['seed'] for r in group]}")
        ax.legend(fontsize="small")
    return fig


DIAG_PANELS = (
    ("critic_loss", "critic loss"),
    ("q_mean", "Q mean"),
    ("actor_loss", "actor loss"),
    ("entropy", "policy entropy"),
    ("alpha", "temperature α"),
    ("bc_weight", "BC weight"),
)


def diagnostics(metrics: dict):
    """The online learner's diagnostics (means between evaluations) for each arm, one panel per
    quantity, so an offline-to-online dip can be read off rather than guessed at."""
    diag = metrics.get("diagnostics") or {}
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), layout="constrained", sharex=True)
    for ax, (key, title) in zip(axes.flat, DIAG_PANELS, strict=True):
        seen = []
        for arm, d in diag.items():
            if d.get(key):
                ax.plot(
                    d["steps"], d[key], marker="o", ms=2, color=COLORS[arm], label=ARM_NAMES[arm]
                )
                seen += d[key]
        if seen and max(seen) - min(seen) <= 1e-4 * max(abs(max(seen)), 1e-12):
            mid = float(np.mean(seen))  # a constant (a fixed alpha): its value, not its rounding
            ax.set_ylim(mid - 0.5 * abs(mid) - 1e-9, mid + 0.5 * abs(mid) + 1e-9)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.set_title(title, fontsize="medium")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("online environment samples")
    axes.flat[0].legend(fontsize="small")
    fig.suptitle(f"{metrics['env_id']}, seed {metrics['seed']}: online learner diagnostics")
    return fig


def intervention_rates(runs: list[dict]):
    """The stand-in human's intervention rate (expert steps per online step, between evals)
    against online samples, one line per run, beside the HIL-SERL eval success rate: does the
    rate fall as the policy improves, as in HIL-SERL's real-world runs?"""
    fig, (ax_iv, ax_sr) = plt.subplots(1, 2, figsize=(12, 4.2), layout="constrained", sharex=True)
    for r in runs:
        c = r["curves"].get("hil")
        if not c or not c.get("interventions") or c["interventions"][-1] == 0:
            continue
        steps, iv = np.asarray(c["steps"], float), np.asarray(c["interventions"], float)
        rate = np.diff(iv) / np.maximum(np.diff(steps), 1)
        sw = r.get("swept")
        label = f"seed {r['seed']}" + (f", --{sw['flag']} {sw['value']}" if sw else "")
        (line,) = ax_iv.step(steps[1:], rate, where="pre", label=label)
        ax_sr.plot(c["steps"], c["success_rate"], marker="o", ms=3, color=line.get_color())
    _rate_axes(ax_iv, "intervention rate (expert steps / online step)", ax_sr,
               "HIL-SERL eval success rate")  # fmt: skip
    return fig


def _rate_axes(left, left_label: str, right, right_label: str) -> None:
    """Two panels of rates in [0, 1] against online samples; the legend on the left one."""
    for ax, label in ((left, left_label), (right, right_label)):
        ax.set_ylabel(label)
        ax.set_xlabel("online environment samples")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    left.legend(fontsize="small")


def classifier_exploitation(runs: list[dict]):
    """--reward classifier: per eval interval, the share of the episodes the classifier ended
    that were false positives (predicted success, true failure), and the share of all online
    episodes that ended so: is the learner finding and exploiting the classifier's mistakes?"""
    fig, (ax_share, ax_ep) = plt.subplots(1, 2, figsize=(12, 4.2), layout="constrained",
                                          sharex=True)  # fmt: skip
    for r in runs:
        for arm, o in ((r.get("classifier") or {}).get("online") or {}).items():
            c = o.get("curve") or {}
            if len(c.get("steps", ())) < 2:
                continue
            steps = np.asarray(c["steps"][1:], float)
            fp = np.asarray(c["fp_ends"][1:], float)
            ends = np.asarray(c["pred_ends"][1:], float)
            eps = np.asarray(c["episodes"][1:], float)
            share = np.divide(fp, ends, out=np.full_like(fp, np.nan), where=ends > 0)
            label = f"seed {r['seed']}" + ("" if arm == "hil" else f" ({arm})")
            (line,) = ax_share.step(steps, share, where="pre", label=label)
            per_ep = np.divide(fp, eps, out=np.full_like(fp, np.nan), where=eps > 0)
            ax_ep.step(steps, per_ep, where="pre", color=line.get_color())
    _rate_axes(ax_share, "false positives / episodes the classifier ended", ax_ep,
               "false-positive endings / online episodes")  # fmt: skip
    fig.suptitle("learned reward: episodes ended on a false positive, per eval interval")
    return fig


def suite_figure(suite: dict):
    """The suite (``eval.suite.build_suite``): per task, each arm's final test success pooled
    over seeds with its Wilson 95 % interval; beside it, each arm's aggregate normalised score
    (IQM over task x seed, 0 = random, 1 = expert) with its stratified-bootstrap 95 % interval."""
    rows, arms = suite["tasks"], ("prior", "scratch", "hil")
    fig, (ax, ax_agg) = plt.subplots(
        1, 2, figsize=(max(8.5, 1.4 * len(rows) + 4.5), 4.8), layout="constrained",
        gridspec_kw={"width_ratios": [max(len(rows), 2), 1.3]},
    )  # fmt: skip
    width = 0.8 / len(arms)
    for i, arm in enumerate(arms):
        cells = [(x, r["arms"][arm]) for x, r in enumerate(rows) if r["arms"][arm]]
        if not cells:
            continue
        x = np.array([c[0] for c in cells]) + (i - (len(arms) - 1) / 2) * width
        rate = np.array([c["success_rate"] for _, c in cells])
        lo = np.array([c["ci_lo"] for _, c in cells])
        hi = np.array([c["ci_hi"] for _, c in cells])
        err = np.maximum([rate - lo, hi - rate], 0)
        ax.bar(x, rate, width, yerr=err, capsize=3, color=COLORS[arm], label=ARM_NAMES[arm])
    ax.set_xticks(range(len(rows)), [r["task"] for r in rows], rotation=20, ha="right")
    ax.set_ylabel("final test success (pooled over seeds, 95% CI)")
    ax.set_ylim(0, 1.05)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize="small")
    agg = suite["aggregate"]
    for y, arm in enumerate(a for a in arms if a in agg):
        v, (lo, hi) = agg[arm]["iqm"]["value"], agg[arm]["iqm"]["ci"]
        ax_agg.barh(y, v, color=COLORS[arm], alpha=0.8)
        err = [[max(v - lo, 0.0)], [max(hi - v, 0.0)]]
        ax_agg.errorbar(v, y, xerr=err, fmt="o", color="black", capsize=4)
    shown = [a for a in arms if a in agg]
    ax_agg.set_yticks(range(len(shown)), [ARM_NAMES[a] for a in shown])
    ax_agg.axvline(0, color="gray", lw=1, ls=":")
    ax_agg.axvline(1, color="gray", lw=1, ls="--")
    lows = [agg[a]["iqm"]["ci"][0] for a in shown] + [0.0]
    highs = [agg[a]["iqm"]["ci"][1] for a in shown] + [1.0]
    ax_agg.set_xlim(min(lows) - 0.05, max(highs) + 0.05)
    ax_agg.set_xlabel("normalised score, IQM\n(0 = random, 1 = expert)")
    ax_agg.grid(axis="x", alpha=0.3)
    runs = max((a["runs"] for a in agg.values()), default=0)
    ax_agg.set_title(f"aggregate over {runs} runs, 95% CI", fontsize="medium")
    fig.suptitle(f"the suite: {len(rows)} tasks")
    return fig
