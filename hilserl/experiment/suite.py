"""``hilserl suite``: every task x seed x arm, one ``sweep`` per task, then the suite report.

Each task runs as ``hilserl sweep --env <task> --out DIR/<task>`` would, with its own default
budgets and preset (``--smoke``: RunConfig's tiny budgets), so ``DIR/<task>/seed<k>`` is an
ordinary run folder and ``DIR/<task>`` an ordinary sweep folder. Resumable as a sweep is (a
finished run is skipped, an interrupted one resumes: rerun the same command), and locked: one
``hilserl suite`` (or ``sweep``) at a time in ``DIR``.

Tasks are picked by name or by tag (``hilserl.tasks.spec``: one difficulty, one reward type,
``contact``); ``tasks_with_tags`` is the filter ``hilserl tasks --tag`` shows.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

from eval.suite import count_of
from hilserl.cli.suite_report import MARKER  # DIR/suite.json: `hilserl report` reads a suite
from hilserl.config import RunConfig
from hilserl.core.io import atomic_write_json, read_json
from hilserl.experiment.snapshot import locked
from hilserl.experiment.sweep import SweepFailed, plan, status, sweep
from hilserl.experiment.sweep import _prepare as prepare
from hilserl.tasks.spec import DIFFICULTIES, OTHER_TAGS, REWARD_TAGS, TaskSpec

KNOWN_TAGS = (*DIFFICULTIES, *REWARD_TAGS, *OTHER_TAGS)


def _suite() -> dict[str, TaskSpec]:
    from hilserl.tasks import SUITE

    return SUITE


def check_tags(tags: Iterable[str]) -> list[str]:
    """The tags, each one a known tag; a ValueError line naming the known ones otherwise."""
    tags = list(tags)
    unknown = [t for t in tags if t not in KNOWN_TAGS]
    if unknown:
        raise ValueError(f"unknown tag {unknown[0]!r}; known tags: {', '.join(KNOWN_TAGS)}")
    return tags


def tasks_with_tags(tags: Iterable[str] = (), specs: Iterable[TaskSpec] | None = None):
    """The suite's tasks (or ``specs``) that carry every tag in ``tags``, in suite order."""
    tags = check_tags(tags)
    specs = list(_suite().values() if specs is None else specs)
    return [s for s in specs if all(t in s.tags for t in tags)]


def select_tasks(items: Sequence[str] = ()) -> list[str]:
    """Task names from ``--tasks`` items, in suite order, each once: a task's name (or env id)
    is that task, a tag every task carrying it. No items: the whole suite."""
    suite = _suite()
    if not items:
        return list(suite)
    ids = {s.env_id: s.name for s in suite.values()}
    out: list[str] = []
    for item in items:
        if item in suite or item in ids:
            picked = [ids.get(item, item)]
        elif item in KNOWN_TAGS:
            picked = [s.name for s in tasks_with_tags([item])]
        else:
            raise ValueError(
                f"--tasks: {item!r} is neither a task nor a tag; tasks: {', '.join(suite)}; "
                f"tags: {', '.join(KNOWN_TAGS)}"
            )
        out += [p for p in picked if p not in out]
    if not out:
        raise ValueError(f"--tasks {' '.join(items)} selects no task")
    return [n for n in suite if n in out]


def suite_configs(names: Sequence[str], arms: str, smoke: bool, force: bool, quiet: bool):
    """Each task's base config: its own budgets and preset, the suite's arms and flags."""
    return {n: RunConfig(env_id=n, arms=arms, smoke=smoke, force=force, quiet=quiet) for n in names}


def suite(
    tasks: Sequence[str] = (),
    seeds: Sequence[int] = (0, 1, 2),
    out: str | Path = "runs/suite",
    arms: str = "hil,scratch",
    workers: int = 2,
    backend: str = "local",
    ray_address: str | None = None,
    smoke: bool = False,
    force: bool = False,
    quiet: bool = False,
) -> dict:
    """Run every selected task x seed x arm into ``out/<task>/seed<k>`` (one ``sweep`` per
    task) and write the suite report to ``out/report``. Every setting is checked before the
    first run starts. Returns ``{"tasks", "wall", "failed", "report"}``."""
    out = Path(out)
    names = select_tasks(tasks)
    bases = suite_configs(names, arms, smoke, force, quiet)
    jobs = {n: plan(b, list(seeds), out / n) for n, b in bases.items()}  # bad input: now
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    if backend not in ("local", "ray"):
        raise ValueError(f"--backend must be local or ray, got {backend!r}")
    t0, failed = time.perf_counter(), {}
    with locked(out, "suite"):
        for cfg in (c for cfgs in jobs.values() for c in cfgs):
            prepare(cfg, force)  # a folder holding other settings: refused before any run
        _mark(out, names, seeds)
        total = sum(len(j) for j in jobs.values())
        done = sum(status(c) == "finished" for j in jobs.values() for c in j)
        print(f"suite: {count_of(len(names), 'task')} x {count_of(len(seeds), 'seed')} ({arms}): "
              f"{count_of(total, 'run')}, {done if not force else 0} already finished",
              flush=True)  # fmt: skip
        for i, name in enumerate(names, 1):
            err = _task_sweep(i, len(names), bases[name], jobs[name], seeds, out / name,
                              workers, backend, ray_address, quiet)  # fmt: skip
            if err:
                failed[name] = err
        report = _report(out, bool(failed))
    wall = time.perf_counter() - t0
    print(f"suite wall-clock: {wall:.1f} s")
    if failed:
        first = next(iter(failed.items()))
        raise SweepFailed(f"{len(failed)} task(s) had failed runs, first {first[0]}: {first[1]}")
    return {"tasks": names, "wall": wall, "failed": failed, "report": report}


def _mark(out: Path, names, seeds) -> None:
    """DIR/suite.json: the tasks and seeds every ``hilserl suite`` into DIR has asked for."""
    old = read_json(out / MARKER) if (out / MARKER).is_file() else {}
    tasks = set(old.get("tasks", [])) | set(names)
    order = [n for n in _suite() if n in tasks] + sorted(tasks - set(_suite()))
    atomic_write_json(
        out / MARKER, {"tasks": order, "seeds": sorted(set(old.get("seeds", [])) | set(seeds))}
    )


def _task_sweep(i, n, base, jobs, seeds, out: Path, workers, backend, address, quiet) -> str:
    """One task's sweep; its printout goes to ``out/sweep.log`` under ``--quiet``. Returns the
    failure line ('' when every run finished)."""
    finished = 0 if base.force else sum(status(c) == "finished" for c in jobs)
    print(f"suite [{i}/{n}] {base.env_id}: {count_of(len(jobs), 'run')}, {finished} already "
          f"finished, {len(jobs) - finished} to run -> {out}", flush=True)  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    with contextlib.ExitStack() as stack:
        if quiet:
            log = stack.enter_context(open(out / "sweep.log", "a"))
            stack.enter_context(contextlib.redirect_stdout(log))
        try:
            sweep(base, list(seeds), out, workers, backend, address)
        except SweepFailed as e:
            return str(e)
    return ""


def _report(out: Path, failed: bool) -> dict:
    from hilserl.cli.suite_report import write_suite_report

    try:
        paths = write_suite_report([out], out / "report")
    except ValueError:
        if failed:  # nothing finished to report: the failure is the news
            return {}
        raise
    print()
    print(paths["txt"].read_text(), end="")
    print(f"\nwrote {', '.join(str(p) for p in paths.values())}")
    return paths
