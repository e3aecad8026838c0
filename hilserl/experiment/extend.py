"""``--extend``: carry the run in a folder on to larger online budgets.

Nothing in an arm's loop depends on its budget but the replay's size (the online region and,
with interventions, the spare rows for them), which is room and nothing else. So a run's end is
a point on the way of the longer run, if that end is on the evaluation grid. ``prepare`` makes
the folder into the longer run as it stood there, and ``--resume`` goes on from it:

1. the old end is kept: each growing arm's best and final actors as
   ``budget/<arm>_step<N>_best.pt`` and ``_final.pt`` (what ``--save-at N`` writes), and the
   old ``metrics.json`` as ``budget/metrics_<arm><N>...json``;
2. ``metrics.json`` goes: from here on every reader sees an unfinished run;
3. every state file takes the longer run's fingerprint; a growing arm's snapshot is marked
   unfinished, and its replay notes its corrections region, so that the larger replay loads it;
4. ``config.json`` becomes the longer run's.

Each step is atomic and a repeat does nothing, so an interrupted ``--extend`` is given again
(the same flags), or, after step 4, ``--resume`` with the new budgets. Until step 4,
``extending.json`` names the budgets under way: a ``--resume`` with the old flags, or an
``--extend`` to other budgets, is refused with the command that finishes it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hilserl.config import RunConfig
from hilserl.core.io import (
    RunFileError,
    atomic_torch_save,
    atomic_write_json,
    read_json,
    safe_torch_load,
)
from hilserl.experiment.kinds import KINDS, arm_config
from hilserl.experiment.snapshot import (
    BUDGET,
    CONFIG,
    EXTENDING,
    METRICS,
    STATE,
    as_flags,
    config_diff,
    fingerprint,
    fingerprints,
    interrupted_extend,
)

GROWABLE = ("hil_steps", "scratch_steps")


def growth(cfg: RunConfig, out: Path) -> dict[str, int]:
    """{arm: its budget in the run in ``out``} for each arm ``cfg`` runs longer; one ValueError
    line where ``cfg`` is not that run at larger budgets. Empty: the same budgets."""
    old = read_json(out / CONFIG)
    other = [k for k in config_diff(old, cfg) if k not in GROWABLE]
    if other:
        raise ValueError(
            f"--extend changes only --hil-steps and --scratch-steps; the run in {out} differs "
            f"in: {', '.join(other[:4])}"
        )
    grow = {}
    for arm in cfg.arm_list():
        field = KINDS[arm].budget_field
        before, after = int(old[field]), getattr(cfg, field)
        flag = "--" + field.replace("_", "-")
        if after < before:
            raise ValueError(f"--extend cannot shorten a run: {flag} {after} < its {before}")
        if after > before:
            if before % cfg.eval_interval:
                raise ValueError(
                    f"--extend needs the run's end on its evaluation grid: {flag} {before} is "
                    f"not a multiple of --eval-interval {cfg.eval_interval}"
                )
            grow[arm] = before
    return grow


def prepare(cfg: RunConfig, out: Path) -> RunConfig:
    """Make ``out`` the run ``cfg`` names at the old run's end (call with the folder locked);
    returns ``cfg`` to resume."""
    if cfg.force:
        raise ValueError("--extend keeps the run in --out: drop --force")
    if not (out / CONFIG).is_file():
        raise RunFileError(f"nothing to extend in {out} (no config.json)")
    finished = (out / METRICS).is_file()
    grow = growth(cfg, out)
    target = {KINDS[a].budget_field: getattr(cfg, KINDS[a].budget_field) for a in cfg.arm_list()}
    pending = interrupted_extend(out)
    if pending and pending != target:
        raise RunFileError(
            f"an --extend to {as_flags(pending)} was stopped part way in {out}; give it again "
            "to finish it"
        )
    if not grow and finished:
        raise ValueError(
            f"{out} already ran to these budgets; give --extend a larger --hil-steps or "
            "--scratch-steps"
        )
    if not grow:  # an --extend interrupted after its config.json was written: a resume
        (out / EXTENDING).unlink(missing_ok=True)
        return dataclasses.replace(cfg, resume=True)
    old = dataclasses.replace(cfg, **{KINDS[a].budget_field: n for a, n in grow.items()})
    states = _states(cfg, old, out)  # every file checked before any is changed
    atomic_write_json(out / EXTENDING, target)  # a --resume with the old flags is refused
    if finished:
        _keep_end(out, grow)
        (out / METRICS).unlink()
    for path, (arm, snap) in states.items():
        snap["fingerprint"] = fingerprint(arm_config(cfg, arm) if arm else cfg)
        if arm in grow:
            snap["done"] = False
            replay = snap["replay"]  # its online region is the arm's budget (make_replay)
            replay.setdefault("corr_capacity", replay["data"].shape[0] - grow[arm])
        atomic_torch_save(path, snap)
    cfg = dataclasses.replace(cfg, resume=True)
    atomic_write_json(out / CONFIG, dataclasses.asdict(cfg))  # last: the folder is the longer run
    (out / EXTENDING).unlink()
    return cfg


def _states(cfg: RunConfig, old: RunConfig, out: Path) -> dict[Path, tuple[str | None, dict]]:
    """{file: (its arm or None, its content)} for each state file in ``out``, each one the old
    run's (or, after an interrupted --extend, the longer run's)."""
    found = {}
    for path in (*sorted(out.glob("*.pt")), *sorted((out / STATE).glob("*.pt"))):
        snap = safe_torch_load(path)
        if not isinstance(snap, dict) or "fingerprint" not in snap:
            continue  # an actor file: no state
        arm = path.stem if path.parent.name == STATE and path.stem in KINDS else None
        now, then = (arm_config(c, arm) if arm else c for c in (cfg, old))  # an arm's own
        if snap["fingerprint"] not in fingerprints(then) | fingerprints(now):
            raise RunFileError(f"{path} belongs to another run's settings; --extend refused")
        found[path] = (arm, snap)
    return found


def _keep_end(out: Path, grow: dict[str, int]) -> None:
    """The finished run's actors and metrics, where budget curves and reports find them."""
    folder = out / BUDGET
    folder.mkdir(exist_ok=True)
    for arm, steps in grow.items():
        for which, name in (("best", f"{arm}_actor.pt"), ("final", f"{arm}_final_actor.pt")):
            dest = folder / f"{arm}_step{steps}_{which}.pt"
            if (out / name).is_file() and not dest.is_file():
                atomic_torch_save(dest, safe_torch_load(out / name) | {"budget": steps})
    tag = "_".join(f"{arm}{n}" for arm, n in grow.items())
    atomic_write_json(folder / f"metrics_{tag}.json", read_json(out / METRICS))
