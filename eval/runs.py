"""Finding, loading and grouping saved runs: what every reader in ``eval/`` starts from.

A run directory, written by ``hilserl run --out DIR``, holds ``config.json`` and, once the run has
finished, ``metrics.json``. This module only reads.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable
from pathlib import Path

from hilserl.config import ARMS as ONLINE_ARMS
from hilserl.experiment.metrics import upgrade

# the policies a ledger shows: the prior alone, then the online arms (scratch first)
ARMS = ("prior", *reversed(ONLINE_ARMS))
ARM_NAMES = {"prior": "prior alone", "scratch": "scratch", "hil": "HIL-SERL"}
# the keys of metrics.json this module reads; extra keys (label, swept, ...) pass through
REQUIRED_KEYS = (
    "seed", "env_id", "threshold", "success_radius", "n_pooled", "random_eval_metric",
    "prior_eval_metric", "prior_successes", "curves", "hil_steps", "scratch_steps",
    *(f"{arm}_{key}" for arm in ONLINE_ARMS for key in ("steps_to_threshold", "best_metric",
      "best_step", "successes", "final_metric", "final_successes")),
)  # fmt: skip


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
    metrics = upgrade(metrics)  # an older schema's keys, renamed
    missing = [key for key in REQUIRED_KEYS if key not in metrics]
    if missing:
        raise ValueError(f"not a run directory: {path} (metrics.json lacks {', '.join(missing)})")
    bad = [k for k in REQUIRED_KEYS if k.endswith("metric") and not _finite_or_none(metrics[k])]
    if not isinstance(metrics["curves"], dict):
        bad.append("curves")
    if bad:
        raise ValueError(f"{metrics_path}: not a finite value or wrong type: {', '.join(bad)}")
    return {**metrics, "run_dir": str(path)}


def _finite_or_none(v) -> bool:
    return v is None or (isinstance(v, int | float) and math.isfinite(v))


# settings every run pooled into one table must share, or the pooled counts mean nothing
POOLED_ALIKE = ("env_id", "threshold", "success_radius", "n_pooled", "hil_steps", "scratch_steps",
                "corr_episodes")  # fmt: skip


def check_comparable(runs: list[dict]) -> None:
    """Refuse to pool runs that differ in task, budgets or episode counts, or repeat a seed."""
    seeds = [r["seed"] for r in runs]
    if len(set(seeds)) != len(seeds):
        dup = sorted({s for s in seeds if seeds.count(s) > 1})
        raise ValueError(f"seed {dup[0]} appears twice: {[r.get('run_dir') for r in runs]}")
    for key in POOLED_ALIKE:
        # the task by its suite name where a run recorded it: `--env pusher_push` and
        # `--env hilserl/PusherPush-v0` are one task
        values = {json.dumps(r.get("task", r.get(key)) if key == "env_id" else r.get(key))
                  for r in runs}  # fmt: skip
        if len(values) > 1:
            raise ValueError(
                f"runs differ in {key} ({', '.join(sorted(values))}); report them separately"
            )
    # the reward the learner got (older runs did not record it: theirs is their task's own)
    rewards = {r["reward"] for r in runs if r.get("reward") is not None}
    if len(rewards) > 1:
        raise ValueError(f"runs differ in reward ({', '.join(sorted(rewards))}); report them "
                         "separately")  # fmt: skip


def measured_on(runs: list[dict]) -> str | None:
    """The commits and machines the runs recorded (metrics.json's ``provenance``), one line each;
    None when none recorded one."""
    from hilserl.core.provenance import describe

    lines = [describe(r.get("provenance")) for r in runs]
    seen, unknown = sorted({d for d in lines if d}), lines.count(None)
    if seen and unknown:
        seen.append(f"{unknown} run{'s' * (unknown != 1)} that recorded none")
    return "; ".join(seen) or None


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


def load_runs(run_dirs) -> tuple[list[dict], list[str]]:
    """The finished runs under ``run_dirs``, and a line for each unfinished one."""
    runs, unfinished = [], []
    for path in find_runs(run_dirs, include_unfinished=True):
        try:
            runs.append(load_run(path))
        except FileNotFoundError as err:
            unfinished.append(str(err))
    return runs, unfinished
