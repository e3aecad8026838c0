"""Writing the suite report (``hilserl report DIR`` on a suite folder, and the end of
``hilserl suite``): ``eval.suite`` builds the table and the aggregate from saved runs, this
writes suite.{txt,md,json} and suite.png through the project's one atomic writer."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from eval import suite as suite_table
from eval.runs import load_runs
from hilserl.cli.report import save_figure
from hilserl.core.io import atomic_write_text

MARKER = "suite.json"  # written by hilserl.experiment.suite into the suite folder


def is_suite(run_dirs: Iterable[str | os.PathLike]) -> bool:
    """A suite folder: written by ``hilserl suite``, or holding finished runs of several tasks."""
    run_dirs = [Path(d) for d in run_dirs]
    if any((d / MARKER).is_file() for d in run_dirs):
        return True
    runs, _ = load_runs(run_dirs)
    return len({suite_table.task_of(r) for r in runs}) > 1


def write_suite_report(
    run_dirs: Iterable[str | os.PathLike],
    out_dir: str | os.PathLike,
    saved: Iterable[str | os.PathLike] = (),
) -> dict[str, Path]:
    """suite.{txt,md,json} and suite.png in ``out_dir``; unfinished runs are listed, not
    counted; no finished run at all is an error. ``saved``: suite.json files of earlier
    reports (of other tasks, say, measured elsewhere), merged into the table and the score."""
    from eval.plots import suite_figure

    rows = [row for path in saved for row in suite_table.load_saved(path)]
    runs, unfinished = load_runs(run_dirs)
    if not runs and not rows:
        raise ValueError("no finished runs found" + "".join(f"\n  {u}" for u in unfinished))
    table = {**suite_table.build_suite(runs, saved=rows), "unfinished": unfinished}
    out_dir = Path(out_dir)
    renderers = {
        "txt": suite_table.to_text,
        "md": suite_table.to_markdown,
        "json": suite_table.to_json,
    }
    paths = {
        ext: atomic_write_text(out_dir / f"suite.{ext}", r(table)) for ext, r in renderers.items()
    }
    paths["png"] = save_figure(suite_figure(table), out_dir / "suite.png")
    return paths
