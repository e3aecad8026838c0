"""``hilserl tasks``: the suite as a table, each task's tags and calibration figures (documented,
or measured anew with ``--measure N``)."""

from __future__ import annotations

from hilserl.config import BaselineConfig


def tasks_table(specs, measure: int = 0, bc: bool = False) -> str:
    """The suite as a table; with ``measure`` > 0 the calibration figures are measured anew
    (with ``bc``, the clone of 60 expert episodes too: ``hilserl.tasks.calibration``)."""
    from hilserl.experiment.baseline import baseline

    head = ["task", "tags", "env id", "threshold", "success radius", "horizon",
            "budgets hil/scratch", "random final", "expert final", "BC60 success"]  # fmt: skip
    rows = []
    for spec in specs:
        cal = dict(spec.calibration)
        if measure > 0:
            for pol in ("random", "expert"):
                r = baseline(BaselineConfig(policy=pol, env_id=spec.env_id, episodes=measure))
                cal[f"{pol}_final"] = r["mean_final_distance"]
                cal[f"{pol}_success"] = r["success_rate"]
            if bc:
                from hilserl.tasks.calibration import measure as calibrate

                cal["bc60_success"] = calibrate(spec, 1, bc=True)["bc60_success"]

        def fig(k, cal=cal):
            v, win = cal.get(f"{k}_final"), cal.get(f"{k}_success")
            return "-" if v is None else f"{v:.4g}" + ("" if win is None else f" ({win:.2f})")

        b = spec.budgets
        rows.append([spec.name, " ".join(spec.tags) or "-", spec.env_id, f"{spec.threshold:g}",
                     f"{spec.success_radius:g}", str(spec.max_episode_steps),
                     f"{b.hil_steps:,}/{b.scratch_steps:,}", fig("random"), fig("expert"),
                     _bc(cal)])  # fmt: skip
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in [head, *rows]]
    src = f"measured on {measure} seeds" if measure else "documented (`--measure N` re-measures)"
    if measure and not bc:
        src += "; BC60 documented (`--measure N --bc` re-trains the clones)"
    return "\n".join(lines) + f"\n\nfinal = mean final metric (success rate); {src}"


def _bc(cal: dict) -> str:
    v = cal.get("bc60_success")
    return "-" if v is None else f"{v:.3f}"
