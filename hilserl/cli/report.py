"""Writing reports: ``eval/`` builds the tables and figures from saved runs, this writes them
(through the project's one atomic writer), so ``eval/`` only ever reads."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from eval.ledger import build_ledger, to_csv, to_json, to_markdown, to_terminal
from eval.runs import load_runs
from hilserl.core.io import atomic_write_bytes, atomic_write_text


def save_figure(fig, path: str | os.PathLike) -> Path:
    from eval.plots import png_bytes  # matplotlib only when a figure is drawn

    return atomic_write_bytes(path, png_bytes(fig))


def write_run_curve(metrics: dict, path: str | os.PathLike) -> Path:
    """curve.png, and diagnostics.png beside it when the run recorded the learner's figures."""
    from eval.plots import diagnostics, run_curve

    path = Path(path)
    if any(len(d.get("steps", ())) for d in (metrics.get("diagnostics") or {}).values()):
        save_figure(diagnostics(metrics), path.with_name("diagnostics.png"))
    return save_figure(run_curve(metrics), path)


def _intervened(metrics: dict) -> bool:
    iv = (metrics["curves"].get("hil") or {}).get("interventions") or [0]
    return iv[-1] > 0


def write_report(
    run_dirs: Iterable[str | os.PathLike], out_dir: str | os.PathLike
) -> dict[str, Path]:
    """Ledger as ledger.{txt,md,csv,json} plus curves.png in ``out_dir`` (and interventions.png,
    classifier.png where the runs have them). Runs without a
    metrics.json yet are listed as not counted; a malformed metrics.json is an error."""
    from eval.plots import multi_seed_curves

    runs, unfinished = load_runs(run_dirs)
    if not runs:
        raise ValueError("no finished runs found" + "".join(f"\n  {u}" for u in unfinished))
    ledger = {**build_ledger(runs), "unfinished": unfinished}
    out_dir = Path(out_dir)
    renderers = {"txt": to_terminal, "md": to_markdown, "csv": to_csv, "json": to_json}
    paths = {
        ext: atomic_write_text(out_dir / f"ledger.{ext}", r(ledger)) for ext, r in renderers.items()
    }
    paths["png"] = save_figure(multi_seed_curves(runs), out_dir / "curves.png")
    if any(_intervened(r) for r in runs):
        from eval.plots import intervention_rates

        paths["interventions"] = save_figure(
            intervention_rates(runs), out_dir / "interventions.png"
        )
    if any(r.get("classifier") for r in runs):
        from eval.plots import classifier_exploitation

        paths["classifier"] = save_figure(classifier_exploitation(runs), out_dir / "classifier.png")
    return paths
