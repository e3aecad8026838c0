"""Ledgers over training seeds, computed from saved run directories only (never training).

A run directory, written by ``hilserl run --out DIR``, holds ``config.json`` and, once the run has
finished, ``metrics.json``. Every interval here is recomputed from the saved success counts with
``eval.stats``; the intervals a run wrote itself are never read back.
"""

from __future__ import annotations

import csv
import io
import json
import os
import statistics
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from eval.stats import excludes_zero, newcombe_diff_interval, wilson_interval

ARMS = ("prior", "scratch", "hil")
ARM_NAMES = {"prior": "prior alone", "scratch": "scratch", "hil": "HIL-SERL"}
# the keys of metrics.json this module reads; extra keys (label, swept, ...) pass through
REQUIRED_KEYS = (
    "seed", "env_id", "threshold", "success_radius", "n_pooled", "random_eval_dist",
    "prior_eval_dist", "prior_successes", "curves", "hil_steps", "scratch_steps",
    *(f"{arm}_{key}" for arm in ("hil", "scratch") for key in ("steps_to_threshold", "best_dist",
      "best_step", "successes", "final_dist", "final_successes")),
)  # fmt: skip


# ----------------------------------------------------------------------------- loading


def load_run(path: str | os.PathLike) -> dict:
    """The metrics of one finished run, plus ``run_dir``; raises if the run is not finished."""
    path = Path(path)
    metrics_path = path / "metrics.json"
    if not metrics_path.is_file():
        raise FileNotFoundError(f"not a run directory: {path} (no metrics.json; unfinished?)")
    try:
        metrics = json.loads(metrics_path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(
            f"not a run directory: {path} (metrics.json is malformed: {err})"
        ) from None
    if not isinstance(metrics, dict):
        raise ValueError(f"not a run directory: {path} (metrics.json is not a JSON object)")
    missing = [key for key in REQUIRED_KEYS if key not in metrics]
    if missing:
        raise ValueError(f"not a run directory: {path} (metrics.json lacks {', '.join(missing)})")
    return {**metrics, "run_dir": str(path)}


def _is_run_dir(path: Path) -> bool:
    return (path / "metrics.json").is_file() or (path / "config.json").is_file()


def find_runs(paths: Iterable[str | os.PathLike], include_unfinished: bool = False) -> list[Path]:
    """Run directories among ``paths``: each is a run dir or a folder holding run dirs up to two
    levels down (e.g. ``runs/sweep/seed0``). Only those with a metrics.json unless
    ``include_unfinished`` (then also those with just config.json: still running, or crashed)."""
    found: set[Path] = set()
    for root in map(Path, [paths] if isinstance(paths, str | os.PathLike) else paths):
        if not root.is_dir():
            raise FileNotFoundError(f"no such directory: {root}")
        level = [root]
        for _ in range(3):  # the path itself, its children, its grandchildren
            found.update(d for d in level if _is_run_dir(d))
            level = sorted(
                c for d in level if not _is_run_dir(d) for c in d.iterdir() if c.is_dir()
            )
    return sorted(d for d in found if include_unfinished or (d / "metrics.json").is_file())


def group_runs(runs: list[dict]) -> list[tuple[dict | None, list[dict]]]:
    """Runs grouped by their ``swept`` entry (None when not a sweep), each group sorted by seed."""
    groups: dict[str, tuple[dict | None, list[dict]]] = {}
    for run in runs:
        swept = run.get("swept")
        groups.setdefault(json.dumps(swept, sort_keys=True), (swept, []))[1].append(run)

    def order(item):
        swept = item[0] or {}
        value = swept.get("value")
        numeric = isinstance(value, int | float) and not isinstance(value, bool)
        return str(swept.get("flag", "")), (0, value) if numeric else (1, str(value))

    return [
        (swept, sorted(rs, key=lambda r: r["seed"]))
        for swept, rs in sorted(groups.values(), key=order)
    ]


# ----------------------------------------------------------------------------- the ledger


def _success(k: int, n: int, prefix: str = "") -> dict:
    lo, hi = wilson_interval(k, n)  # recomputed from counts, never read from the run's file
    return {f"{prefix}successes": k, f"{prefix}success_rate": k / n,
            f"{prefix}ci_lo": lo, f"{prefix}ci_hi": hi}  # fmt: skip


def _censored_median(values: list[int | None]) -> float | None:
    # a seed that never clears counts as "beyond any budget", not as missing
    median = statistics.median(float("inf") if v is None else v for v in values)
    return None if median == float("inf") else median


def _arm_row(run: dict, arm: str) -> dict:
    n, prior = run["n_pooled"], run["prior_eval_dist"]
    if arm == "prior":  # zero online samples: start, best and final are the same policy
        steps = 0 if prior < run["threshold"] else None
        budget = best_step = 0
        best = prior
        # hilserl runs pick "best" on validation seeds and measure "final" on test seeds
        final = run.get("prior_test_dist", prior)
        k = k_final = run["prior_successes"]
    else:
        keys = ("steps_to_threshold", "steps", "best_dist", "best_step", "final_dist")
        steps, budget, best, best_step, final = (run[f"{arm}_{key}"] for key in keys)
        k, k_final = run[f"{arm}_successes"], run[f"{arm}_final_successes"]
    return {"seed": run["seed"], "arm": arm, "steps_to_threshold": steps, "budget": budget,
            "n": n, **_success(k, n), "best_dist": best, "best_step": best_step,
            "final_dist": final, **_success(k_final, n, "final_"),
            "run_dir": run.get("run_dir")}  # fmt: skip


def _diff_row(run: dict) -> dict:
    n, k_hil, k_scratch = run["n_pooled"], run["hil_successes"], run["scratch_successes"]
    lo, hi = newcombe_diff_interval(k_hil, n, k_scratch, n)
    return {"seed": run["seed"], "hil_successes": k_hil, "scratch_successes": k_scratch, "n": n,
            "diff": (k_hil - k_scratch) / n, "ci_lo": lo, "ci_hi": hi,
            "excludes_zero": excludes_zero(lo, hi)}  # fmt: skip


def _ablation_row(rows: list[dict], arm: str) -> dict:
    # pooling counts every eval episode of every seed as one Bernoulli draw; the spread between
    # seeds is in the per-seed rows, not in this interval
    rows = [r for r in rows if r["arm"] == arm]
    k, k_final, n = (sum(r[key] for r in rows) for key in ("successes", "final_successes", "n"))
    steps = [r["steps_to_threshold"] for r in rows]
    return {"arm": arm, "seeds": len(rows), "n": n, **_success(k, n),
            "mean_best_dist": statistics.fmean(r["best_dist"] for r in rows),
            **_success(k_final, n, "final_"),
            "mean_final_dist": statistics.fmean(r["final_dist"] for r in rows),
            "median_steps_to_threshold": _censored_median(steps),
            "cleared": sum(s is not None for s in steps)}  # fmt: skip


def _summary(ablation: dict, rows: list[dict], diffs: list[dict]) -> str:
    parts = []
    for arm in ("hil", "scratch"):
        ab, name = ablation[arm], ARM_NAMES[arm]
        of = f"{ab['cleared']}/{ab['seeds']}"
        at = {r["steps_to_threshold"] for r in rows if r["arm"] == arm}
        if len(at) == 1 and None not in at:
            parts.append(f"{name} clears at {at.pop():,} on {of} seeds")
        else:
            parts.append(f"{name} median {_steps(ab['median_steps_to_threshold'])} ({of} cleared)")
    hits = [d for d in diffs if d["excludes_zero"]]
    against = sum(d["diff"] < 0 for d in hits)
    gap = f"success gap (HIL - scratch) excludes zero on {len(hits)}/{len(diffs)} seeds"
    return "; ".join([*parts, gap + (f" ({against} in scratch's favour)" if against else "")])


def build_ledger(runs: list[dict]) -> dict:
    """Per seed x arm rows, per-seed HIL - scratch difference CIs, the ablation and a summary line,
    one group per swept value (a single group when the runs are not a sweep)."""
    if not runs:
        raise ValueError("no finished runs to build a ledger from")
    groups = []
    for swept, group in group_runs(runs):
        seeds = [r["seed"] for r in group]
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"a seed appears twice: {[r.get('run_dir') for r in group]}")
        settings = {(r["env_id"], r["threshold"], r["success_radius"]) for r in group}
        if len(settings) != 1:
            raise ValueError(f"runs disagree on env_id/threshold/success_radius: {settings}")
        env_id, threshold, radius = settings.pop()
        labels = {r.get("label") for r in group}
        rows = [_arm_row(r, arm) for r in group for arm in ARMS]
        diffs = [_diff_row(r) for r in group]
        ablation = {arm: _ablation_row(rows, arm) for arm in ARMS}
        groups.append({"swept": swept, "label": labels.pop() if len(labels) == 1 else None,
                       "env_id": env_id, "threshold": threshold, "success_radius": radius,
                       "seeds": seeds, "rows": rows, "diffs": diffs,
                       "ablation": list(ablation.values()),
                       "summary": _summary(ablation, rows, diffs)})  # fmt: skip
    return {"groups": groups, "unfinished": []}


# ----------------------------------------------------------------------------- renderers


def _steps(value: float | None) -> str:
    return "not reached" if value is None else f"{value:,.0f}"


def _ci(r: dict, prefix: str = "") -> str:
    k, lo, hi = (r[f"{prefix}{key}"] for key in ("successes", "ci_lo", "ci_hi"))
    return f"{k}/{r['n']} {k / r['n']:.2f} [{lo:.2f}, {hi:.2f}]"


# (title, [(column header, cell formatter)]) for each view of a group
VIEWS = {
    "rows": ("per seed (best checkpoint; final = the online policy at the end of the run)", [
        ("seed", lambda r: str(r["seed"])),
        ("arm", lambda r: ARM_NAMES[r["arm"]]),
        ("samples to threshold", lambda r: _steps(r["steps_to_threshold"])),
        ("success k/N [95% CI]", _ci),
        ("best dist (m) @ step", lambda r: f"{r['best_dist']:.4f} @ {r['best_step']:,}"),
        ("final success k/N [95% CI]", lambda r: _ci(r, "final_")),
        ("final dist (m)", lambda r: f"{r['final_dist']:.4f}"),
    ]),
    "diffs": ("success difference HIL - scratch, best checkpoints (Newcombe hybrid score)", [
        ("seed", lambda d: str(d["seed"])),
        ("HIL", lambda d: f"{d['hil_successes']}/{d['n']}"),
        ("scratch", lambda d: f"{d['scratch_successes']}/{d['n']}"),
        ("diff", lambda d: f"{d['diff']:+.2f}"),
        ("95% CI", lambda d: f"[{d['ci_lo']:+.2f}, {d['ci_hi']:+.2f}]"),
        ("excludes 0", lambda d: "yes" if d["excludes_zero"] else "no"),
    ]),
    "ablation": ("ablation, pooled over seeds", [
        ("arm", lambda a: ARM_NAMES[a["arm"]]),
        ("success k/N [95% CI]", _ci),
        ("mean best dist (m)", lambda a: f"{a['mean_best_dist']:.4f}"),
        ("final success k/N [95% CI]", lambda a: _ci(a, "final_")),
        ("mean final dist (m)", lambda a: f"{a['mean_final_dist']:.4f}"),
        ("median samples to threshold", lambda a: _steps(a["median_steps_to_threshold"])),
        ("cleared", lambda a: f"{a['cleared']}/{a['seeds']}"),
    ]),
}  # fmt: skip


def _tables(group: dict):
    for key, (title, columns) in VIEWS.items():
        yield title, [h for h, _ in columns], [[f(r) for _, f in columns] for r in group[key]]


def _title(group: dict) -> str:
    swept, label = group["swept"], group["label"]
    head = "".join(f"{x}: " for x in (swept and f"--{swept['flag']} {swept['value']}", label) if x)
    return (f"{head}{group['env_id']}, threshold {group['threshold']} m, "
            f"success radius {group['success_radius']} m, seeds {group['seeds']}")  # fmt: skip


def to_terminal(ledger: dict) -> str:
    """Aligned plain-text tables, one block per group, its summary line last."""
    lines = []
    for group in ledger["groups"]:
        lines += [_title(group), ""]
        for title, header, body in _tables(group):
            widths = [max(map(len, col)) for col in zip(header, *body, strict=True)]
            fmt = "  ".join(f"{{:<{w}}}" for w in widths)
            lines += [title, fmt.format(*header), fmt.format(*("-" * w for w in widths))]
            lines += [fmt.format(*row).rstrip() for row in body] + [""]
        lines += [group["summary"], ""]
    lines += [f"not counted: {reason}" for reason in ledger["unfinished"]]
    return "\n".join(lines).rstrip() + "\n"


def to_markdown(ledger: dict) -> str:
    """GitHub Markdown: a heading per group, a table per view, the summary line in bold."""
    lines = []
    for group in ledger["groups"]:
        lines += [f"## {_title(group)}", ""]
        for title, header, body in _tables(group):
            table = [header, ["---"] * len(header), *body]
            lines += [f"**{title}**", ""] + ["| " + " | ".join(r) + " |" for r in table] + [""]
        lines += [f"**{group['summary']}**", ""]
    lines += [f"- not counted: {reason}" for reason in ledger["unfinished"]]
    return "\n".join(lines).rstrip() + "\n"


def to_csv(ledger: dict) -> str:
    """One line per group x seed x arm; each carries its seed's HIL - scratch difference CI."""
    out, fields = io.StringIO(), None
    for group in ledger["groups"]:
        swept, diffs = group["swept"] or {}, {d["seed"]: d for d in group["diffs"]}
        for row in group["rows"]:
            d = diffs[row["seed"]]
            record = {"swept_flag": swept.get("flag"), "swept_value": swept.get("value"),
                      "label": group["label"], "threshold": group["threshold"], **row,
                      "diff": d["diff"], "diff_ci_lo": d["ci_lo"], "diff_ci_hi": d["ci_hi"],
                      "diff_excludes_zero": d["excludes_zero"]}  # fmt: skip
            if fields is None:
                fields = csv.DictWriter(out, fieldnames=list(record), lineterminator="\n")
                fields.writeheader()
            fields.writerow(record)
    return out.getvalue()


def to_json(ledger: dict) -> str:
    return json.dumps(ledger, indent=2) + "\n"


# ----------------------------------------------------------------------------- files


def atomic_write(path: str | os.PathLike, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` on a temp file beside ``path``, then rename it over ``path``, so a
    reader never sees half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would make the report private
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_report(
    run_dirs: Iterable[str | os.PathLike], out_dir: str | os.PathLike
) -> dict[str, Path]:
    """Ledger as ledger.{txt,md,csv,json} plus curves.png in ``out_dir``. Runs without a
    metrics.json yet are listed as not counted; a malformed metrics.json is an error."""
    from eval.plots import plot_multi_seed  # matplotlib only when a figure is drawn

    runs, unfinished = [], []
    for path in find_runs(run_dirs, include_unfinished=True):
        try:
            runs.append(load_run(path))
        except FileNotFoundError as err:
            unfinished.append(str(err))
    if not runs:
        raise ValueError("no finished runs found" + "".join(f"\n  {u}" for u in unfinished))
    ledger = {**build_ledger(runs), "unfinished": unfinished}
    out_dir = Path(out_dir)
    renderers = {"txt": to_terminal, "md": to_markdown, "csv": to_csv, "json": to_json}
    paths = {ext: _write_text(out_dir / f"ledger.{ext}", r(ledger)) for ext, r in renderers.items()}
    paths["png"] = plot_multi_seed(runs, out_dir / "curves.png")
    return paths
