"""The suite table, from saved runs only: each task's arms side by side, and one normalised score
over the whole suite.

Per task, each arm's final success on the task's test seeds is pooled over the training seeds
(every episode one Bernoulli draw) with a Wilson 95 % interval, beside its samples to threshold
(the median over seeds; a seed that never clears counts as beyond any budget).

The aggregate follows rliable (Agarwal et al. 2021): each run's final success rate ``s`` is
normalised per task as ``(s - s_random) / (s_expert - s_random)``, 0 = the uniform-random policy,
1 = the task's scripted expert; the random and expert success rates are the task's documented
``calibration`` figures (``random_success``, ``expert_success``) where its spec has them, else 0
and 1 (the suite's calibration bounds, random <= 0.05 and expert >= 0.98, keep that within 0.05 of
the measured; a run's metrics.json records only the two policies' mean final *metric*, which is in
each task's own units and so cannot be pooled across tasks). Over all task x seed scores, per arm:
the interquartile mean, the mean and the optimality gap (mean shortfall below 1), each with a
stratified-bootstrap 95 % interval that resamples the seeds within each task (2,000 resamples,
fixed seed: the same folder always gives the same numbers).
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Sequence
from pathlib import Path

from eval.runs import ARMS, check_comparable, measured_on
from eval.stats import aggregate, wilson_interval

REPS, BOOT_SEED = 2000, 0
SHORT = {"prior": "prior", "scratch": "scratch", "hil": "HIL-SERL"}
STATS = (("iqm", "IQM"), ("mean", "mean"), ("optimality_gap", "optimality gap"))


def task_of(run: dict) -> str:
    """The run's task by its suite name where it recorded one (else its env id)."""
    return run.get("task") or run["env_id"]


def _spec(task: str):
    from hilserl.tasks import SUITE

    return SUITE.get(task) or next((s for s in SUITE.values() if s.env_id == task), None)


def reference_success(task: str) -> dict:
    """The random and expert success rates a task's scores are normalised by, and their source."""
    spec = _spec(task)
    cal = dict(spec.calibration) if spec is not None else {}
    ref = {}
    for who, default in (("random", 0.0), ("expert", 1.0)):
        v = cal.get(f"{who}_success")
        ref[who], ref[f"{who}_from"] = (default, "default") if v is None else (
            float(v), "calibration")  # fmt: skip
    if ref["expert"] <= ref["random"]:
        raise ValueError(f"task {task!r}: expert success {ref['expert']} is not above random "
                         f"success {ref['random']}; its scores cannot be normalised")  # fmt: skip
    return ref


def normalise(s: float, s_random: float, s_expert: float) -> float:
    """A success rate on the 0 = random, 1 = expert scale (not clipped: > 1 beats the expert)."""
    if s_expert <= s_random:
        raise ValueError(f"expert success {s_expert} must exceed random success {s_random}")
    return (s - s_random) / (s_expert - s_random)


def _test_n(run: dict) -> int:
    """Episodes each success count is out of: the run's test set (config.json's test_episodes),
    else n_pooled (runs from before the test set had its own size)."""
    try:
        cfg = json.loads((Path(run["run_dir"]) / "config.json").read_text(encoding="utf-8"))
        n = cfg.get("test_episodes") if isinstance(cfg, dict) else None
    except (KeyError, TypeError, OSError, ValueError):
        n = None
    return int(n or run["n_pooled"])


def _arm_result(run: dict, arm: str) -> tuple[int, int | None] | None:
    """(final successes, samples to threshold) of one run's arm; None where it did not run."""
    if arm == "prior":
        return run["prior_successes"], 0 if run["prior_eval_metric"] < run["threshold"] else None
    if run.get(f"{arm}_final_successes") is None:
        return None
    return run[f"{arm}_final_successes"], run[f"{arm}_steps_to_threshold"]


def _arm_cell(runs: list[dict], arm: str, ref: dict) -> dict | None:
    got = [(r, res) for r in runs if (res := _arm_result(r, arm)) is not None]
    if not got:
        return None
    ns = [_test_n(r) for r, _ in got]
    k, n = sum(res[0] for _, res in got), sum(ns)
    lo, hi = wilson_interval(k, n)
    steps = [res[1] for _, res in got]
    median = statistics.median(float("inf") if s is None else s for s in steps)
    rates = [res[0] / m for (_, res), m in zip(got, ns, strict=True)]
    return {"successes": k, "n": n, "success_rate": k / n, "ci_lo": lo, "ci_hi": hi,
            "median_steps_to_threshold": None if median == float("inf") else median,
            "cleared": sum(s is not None for s in steps), "seeds": [r["seed"] for r, _ in got],
            "per_seed_success": rates, "per_seed_score": [
                normalise(s, ref["random"], ref["expert"]) for s in rates]}  # fmt: skip


def task_row(task: str, runs: list[dict]) -> dict:
    check_comparable(runs)  # one task's seeds pool only with alike budgets and episode counts
    spec, ref = _spec(task), reference_success(task)
    return {"task": task, "tags": list(spec.tags) if spec is not None else [],
            "seeds": sorted(r["seed"] for r in runs), "reference": ref,
            "arms": {a: _arm_cell(runs, a, ref) for a in ARMS},
            "measured_on": measured_on(runs)}  # fmt: skip


def _order(task: str) -> tuple:
    from hilserl.tasks import SUITE

    names = list(SUITE)
    return (names.index(task), "") if task in names else (len(names), task)


def build_suite(runs: list[dict], reps: int = REPS, seed: int = BOOT_SEED,
                saved: Sequence[dict] = ()) -> dict:  # fmt: skip
    """The suite table and, per arm, the aggregate normalised score over task x seed.

    ``saved``: task rows of earlier reports (``load_saved``), merged in beside the runs' own,
    each task from one source only; their scores are re-normalised by the task's reference."""
    if not runs and not saved:
        raise ValueError("no finished runs to report")
    by_task: dict[str, list[dict]] = {}
    for r in runs:
        by_task.setdefault(task_of(r), []).append(r)
    rows = [task_row(t, v) for t, v in by_task.items()] + [_renormalised(r) for r in saved]
    names = [r["task"] for r in rows]
    if dup := sorted({t for t in names if names.count(t) > 1}):
        raise ValueError(f"task {', '.join(dup)} is in more than one source: give each once")
    rows.sort(key=lambda r: _order(r["task"]))
    agg = {}
    for arm in ARMS:
        scores = {r["task"]: r["arms"][arm]["per_seed_score"] for r in rows if r["arms"][arm]}
        if scores:
            agg[arm] = {**aggregate(scores, reps=reps, seed=seed), "tasks": len(scores),
                        "single_seed_tasks": sum(len(v) == 1 for v in scores.values())}  # fmt: skip
    where = sorted({r["measured_on"] for r in rows if r.get("measured_on")})
    return {"tasks": rows, "aggregate": agg, "bootstrap": {"reps": reps, "seed": seed},
            "runs": len(runs) + sum(len(r["seeds"]) for r in saved),
            "provenance": "; ".join(where) or None}  # fmt: skip


ROW_KEYS, CELL_KEYS = {"task", "seeds", "arms"}, {"successes", "n", "per_seed_success", "seeds"}


def load_saved(path: str | Path) -> list[dict]:
    """The task rows of a saved suite report (the suite.json ``hilserl report`` writes), each
    marked with ``source``: the file and, where the file names one, where it was measured
    (its top-level ``provenance``). A file that is not such a report is a ValueError."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: not a readable suite report ({err})") from None
    rows = doc.get("tasks") if isinstance(doc, dict) else None
    ok = isinstance(rows, list) and bool(rows) and all(map(_valid_row, rows))
    if not ok:
        raise ValueError(f"{path}: not a suite report (a suite.json from `hilserl report`)")
    where = doc.get("provenance") if isinstance(doc.get("provenance"), str) else None
    out = []
    for r in rows:  # a row's own record first (reports since metrics.json had provenance)
        on = r.get("measured_on") if isinstance(r.get("measured_on"), str) else where
        out.append({**r, "measured_on": on or None,
                    "source": f"{path}" + (f" ({on})" if on else "")})  # fmt: skip
    return out


def _valid_row(r) -> bool:
    if not (isinstance(r, dict) and r.keys() >= ROW_KEYS and isinstance(r["task"], str)
            and isinstance(r["seeds"], list) and isinstance(r["arms"], dict)):  # fmt: skip
        return False
    return all(c is None or _valid_cell(c) for c in r["arms"].values())


def _valid_cell(c) -> bool:
    rates = c.get("per_seed_success") if isinstance(c, dict) else None
    return (c.keys() >= CELL_KEYS and isinstance(rates, list) and isinstance(c["seeds"], list)
            and len(rates) == len(c["seeds"])
            and all(isinstance(x, (int, float)) and 0 <= x <= 1 for x in rates))  # fmt: skip


def _renormalised(row: dict) -> dict:
    """A saved row's per-seed scores, against the task's reference as it stands now."""
    ref = reference_success(row["task"])
    arms = {a: None if c is None else {**c, "per_seed_score": [
                normalise(s, ref["random"], ref["expert"]) for s in c["per_seed_success"]]}
            for a, c in row["arms"].items() if a in ARMS}  # fmt: skip
    return {**row, "reference": ref, "arms": {a: arms.get(a) for a in ARMS}}


# ----------------------------------------------------------------------------- rendering


def _cell(c: dict | None) -> str:
    if c is None:
        return "-"
    return (f"{c['successes']}/{c['n']} = {c['success_rate']:.2f} "
            f"[{c['ci_lo']:.2f}, {c['ci_hi']:.2f}]")  # fmt: skip


def _steps(c: dict | None) -> str:
    if c is None:
        return "-"
    m = c["median_steps_to_threshold"]
    return "not reached" if m is None else f"{m:,.0f} ({c['cleared']}/{len(c['seeds'])})"


def _ref(ref: dict) -> str:
    mark = {"calibration": "", "default": "*"}
    return (f"{ref['random']:.2f}{mark[ref['random_from']]} / "
            f"{ref['expert']:.2f}{mark[ref['expert_from']]}")  # fmt: skip


def _columns():
    cols = [("task", lambda r: r["task"]), ("tags", lambda r: " ".join(r["tags"]) or "-"),
            ("seeds", lambda r: str(len(r["seeds"])))]  # fmt: skip
    cols += [(SHORT[a], lambda r, a=a: _cell(r["arms"][a])) for a in ARMS]
    cols += [(f"{SHORT[a]} samples", lambda r, a=a: _steps(r["arms"][a])) for a in ARMS]
    return [*cols, ("random / expert", lambda r: _ref(r["reference"]))]


def _num(x: float) -> str:
    """Two decimals, with no "-0.00" for a value that rounds to zero from below."""
    return f"{round(x, 2) + 0.0:.2f}"


def _interval(s: dict) -> str:
    return f"{_num(s['value'])} [{_num(s['ci'][0])}, {_num(s['ci'][1])}]"


def _single_seed_note(a: dict) -> str:
    """A task with one seed has nothing to resample within it, so it adds no spread."""
    one = a.get("single_seed_tasks", 0)
    if not one:
        return ""
    if one == a["tasks"]:
        return "one seed per task: nothing to resample, the interval is a point"
    return f"{one} task(s) with one seed add no spread to the interval"


def count_of(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def aggregate_lines(suite: dict) -> list[str]:
    """One line per arm: IQM, mean and optimality gap of the normalised scores, with intervals."""
    lines = []
    for arm, a in suite["aggregate"].items():
        figs = "  ".join(f"{label} {_interval(a[k])}" for k, label in STATS)
        size = f"{count_of(a['tasks'], 'task')}, {count_of(a['runs'], 'run')}"
        lines.append(f"{SHORT[arm]:<8}  {figs}  ({size})")
        if note := _single_seed_note(a):
            lines[-1] += f" -- {note}"
    return lines


def _head(suite: dict) -> tuple[str, str]:
    b = suite["bootstrap"]
    size = f"{count_of(len(suite['tasks']), 'task')}, {count_of(suite['runs'], 'run')}"
    return (
        f"suite: {size}. prior, scratch, HIL-SERL: "
        "final success k/N on each task's test seeds, pooled over training seeds [Wilson 95% "
        "CI]\nsamples: online samples to threshold, median over seeds (seeds that reached it); "
        "random / expert: the success rates a score is normalised by",
        "aggregate normalised score (0 = random, 1 = expert; each run's final success), over "
        f"task x seed, 95% CI by stratified bootstrap ({b['reps']:,} resamples of the seeds "
        f"within each task, seed {b['seed']}):",
    )


FOOT = ("* no calibration figure: the reference is 0 (random) or 1 (expert); "
        "see docs/suite.md")  # fmt: skip


def _foot(suite: dict) -> list[str]:
    """The footnote for a ``*`` reference, when a task in the table has one."""
    refs = [t["reference"] for t in suite["tasks"]]
    return [FOOT] if any("default" in (r["random_from"], r["expert_from"]) for r in refs) else []


def to_text(suite: dict) -> str:
    cols = _columns()
    table = [[h for h, _ in cols], *([f(r) for _, f in cols] for r in suite["tasks"])]
    widths = [max(len(row[i]) for row in table) for i in range(len(cols))]
    head, agg = _head(suite)
    lines = [head, *("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
                     for row in table), "", agg]  # fmt: skip
    lines += ["  " + line for line in aggregate_lines(suite)]
    return "\n".join([*lines, *_foot(suite), *_sources(suite), *_unfinished(suite)]) + "\n"


def to_markdown(suite: dict) -> str:
    cols = _columns()
    head, agg = _head(suite)
    lines = [f"## The suite\n\n{head}\n", "| " + " | ".join(h for h, _ in cols) + " |",
             "|" + "---|" * len(cols)]  # fmt: skip
    lines += ["| " + " | ".join(f(r) for _, f in cols) + " |" for r in suite["tasks"]]
    lines += ["", agg, "", "| arm | " + " | ".join(lbl for _, lbl in STATS) + " | tasks | runs |",
              "|" + "---|" * (len(STATS) + 3)]  # fmt: skip
    for arm, a in suite["aggregate"].items():
        figs = " | ".join(_interval(a[k]) for k, _ in STATS)
        lines.append(f"| {SHORT[arm]} | {figs} | {a['tasks']} | {a['runs']} |")
    notes = {_single_seed_note(a) for a in suite["aggregate"].values()} - {""}
    lines += [f"\n{n[0].upper()}{n[1:]}." for n in sorted(notes)]
    src = [
        f"- {x.strip()}" if x.startswith("  ") else f"\n{x.capitalize()}\n" for x in _sources(suite)
    ]
    return "\n".join([*lines, "", *_foot(suite), *src, *_unfinished(suite)]) + "\n"


def to_json(suite: dict) -> str:
    return json.dumps(suite, indent=2, sort_keys=True, allow_nan=False) + "\n"


def _sources(suite: dict) -> list[str]:
    """Where each task's row came from and was measured, when saved reports gave some or the
    runs recorded their commit and machine."""
    by: dict[str, list[str]] = {}
    here = "the run folders given"
    for r in suite["tasks"]:
        on = f" ({r['measured_on']})" if r.get("measured_on") else ""
        by.setdefault(r.get("source") or here + on, []).append(r["task"])
    if list(by) == [here]:
        return []
    return ["sources:", *(f"  {', '.join(t)}: {src}" for src, t in by.items())]


def _unfinished(suite: dict) -> list[str]:
    left = suite.get("unfinished") or []
    if not left:
        return []
    return [f"not counted (unfinished): {len(left)} run(s)", *(f"  {u}" for u in left)]
