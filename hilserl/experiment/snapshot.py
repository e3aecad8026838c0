"""The run directory: its layout, the lock that keeps one process in it, the preflight that
refuses to clobber or mix runs, and the config fingerprint every state file carries.

A run folder always holds one run. ``metrics.json`` is written last, so a folder without it is
unfinished, and every reader treats it so; ``--force`` first removes the old ``metrics.json``,
then every other artefact of the old run, before the new ``config.json`` is written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import hashlib
import json
import os
from collections.abc import Iterator
from pathlib import Path

from hilserl.config import RunConfig
from hilserl.core.io import RunFileError, read_json
from hilserl.core.system import resolve_precision

CONFIG, METRICS, STATE, LOCK = "config.json", "metrics.json", "state", ".lock"
BUDGET = "budget"  # --save-at: the actors at intermediate budgets
EXTENDING = "extending.json"  # an --extend under way: the budgets it extends to
# files a run writes besides config.json and metrics.json (a --force run removes them first)
ARTEFACTS = (
    "corrections.pt", "prior_actor.pt", "hil_actor.pt", "scratch_actor.pt",
    "hil_final_actor.pt", "scratch_final_actor.pt", "curve.png", "video.mp4", "serl.rrd",
    "diagnostics.png", "classifier.pt", "classifier_online.pt", "interventions.pt", "viewer.png",
)  # fmt: skip
# flags that may differ between a run and its --resume: they change nothing computed
RESUME_FREE = frozenset(
    {"resume", "force", "extend", "quiet", "video", "rerun", "out", "parallel_arms", "save_at"}
)


# fields added after runs were made, at the value those runs had: left out of the fingerprint
# there, so a run from before a field existed still resumes and still counts as finished
LATER_FIELDS = {"precision": "fp32", "select": "metric", "n_step": 1, "update": "eager",
                "intervene_mode": "stall", "intervene_after": 25, "intervene_prob": 1.0,
                "intervene_taper": 10_000, "residual": False, "ibrl": False,
                "chunk": 1, "actor_hidden": [], "actor_utd": 1}  # fmt: skip
# fields retired since, hashed at the value every run had (minari_root: MINARI_DATASETS_PATH)
RETIRED = {"minari_root": ""}
# fields renamed since: hashed under the name the runs before the change wrote
RENAMED = {"intervene_min_metric": "intervene_min_dist"}


def _numbers(config: dict) -> dict:
    """A config's entries that determine the numbers (a later field at its old value left out,
    test_episodes where it equals eval_episodes: the test set's size before it had its own)."""
    config = RETIRED | {RENAMED.get(k, k): v for k, v in config.items()}
    if config.get("precision") == "auto":  # 0.5.0 stored it unresolved: as it resolves here
        config["precision"] = resolve_precision("auto", config.get("device", "cpu"))
    out = {
        k: v
        for k, v in config.items()
        if k not in RESUME_FREE and LATER_FIELDS.get(k, object()) != v
    }
    if out.get("test_episodes", object()) == out.get("eval_episodes"):
        out.pop("test_episodes")
    return out


def config_from_json(d: dict) -> RunConfig:
    """A ``RunConfig`` from a run's config.json, written before or after a field was renamed or
    retired (the retired ones are dropped, the renamed ones take their new name)."""
    back = {old: new for new, old in RENAMED.items()}
    return RunConfig(**{back.get(k, k): v for k, v in d.items() if k not in RETIRED})


def computed(cfg: RunConfig) -> dict:
    """The part of a config that determines the numbers."""
    return _numbers(dataclasses.asdict(cfg))


def _hash(numbers: dict) -> str:
    blob = json.dumps(numbers, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def fingerprint(cfg: RunConfig) -> str:
    return _hash(computed(cfg))


def fingerprints(cfg: RunConfig) -> set[str]:
    """The stamps a state file of this run may carry: today's, and, where ``--precision auto``
    resolves to the run's precision here, 0.5.0's, which hashed ``auto`` unresolved."""
    if cfg.precision != resolve_precision("auto", cfg.device):
        return {fingerprint(cfg)}
    return {fingerprint(cfg), _hash(computed(cfg) | {"precision": "auto"})}


def check_fingerprint(snap: dict, cfg: RunConfig, path: Path) -> None:
    got = snap.get("fingerprint") if isinstance(snap, dict) else None
    if got not in fingerprints(cfg):
        raise RunFileError(
            f"{path} belongs to another run's settings (fingerprint {got} != "
            f"{fingerprint(cfg)}); rerun with --force instead of --resume"
        )


def config_diff(old: dict, cfg: RunConfig) -> list[str]:
    new, old = computed(cfg), _numbers(old)
    keys = set(old) | set(new)
    return sorted(k for k in keys if old.get(k, "<absent>") != new.get(k, "<absent>"))


@contextlib.contextmanager
def locked(folder: Path, what: str = "run") -> Iterator[None]:
    """An exclusive, non-blocking lock on ``folder`` (released when the process dies)."""
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunFileError(
                f"another hilserl {what} is using {folder}; wait for it or use another --out"
            ) from None
        yield
    finally:
        os.close(fd)


def preflight(cfg: RunConfig, out: Path) -> None:
    """Refuse to clobber a finished run, to start over an unfinished one, or to resume into a
    different one. Call with the folder locked, before writing anything."""
    finished = (out / METRICS).exists()
    started = (out / CONFIG).exists() or (out / STATE).exists()
    if finished and not cfg.force:
        raise FileExistsError(f"{out} holds a finished run; pass --force to overwrite it")
    if cfg.resume:
        if not (out / CONFIG).is_file():
            raise RunFileError(f"nothing to resume in {out} (no config.json)")
        pending = interrupted_extend(out)
        if pending and not cfg.extend:
            raise RunFileError(
                f"{out} is part way through an --extend to {as_flags(pending)}; give that "
                "command again, with --extend, to finish it"
            )
        diff = config_diff(read_json(out / CONFIG), cfg)
        if diff:
            raise ValueError(
                f"--resume with settings that differ from the run's: {', '.join(diff)}"
            )
    elif started and not cfg.force:
        raise FileExistsError(f"{out} holds an unfinished run; pass --resume or --force")


def interrupted_extend(out: Path) -> dict[str, int] | None:
    """The budgets of an --extend begun on ``out`` and stopped before its config.json was
    rewritten (the state files may be the longer run's already); None where there is none."""
    if not (out / EXTENDING).is_file():
        return None
    target, cfg = read_json(out / EXTENDING), read_json(out / CONFIG)
    return None if all(cfg.get(k) == v for k, v in target.items()) else target


def as_flags(budgets: dict[str, int]) -> str:
    """``{"hil_steps": 40000}`` as the flags that give it: ``--hil-steps 40000``."""
    return " ".join(f"--{k.replace('_', '-')} {v}" for k, v in budgets.items())


def clear_for_force(out: Path) -> None:
    """Make the folder empty of the old run: metrics.json first (the folder is then unfinished
    for every reader), then the other artefacts and the state."""
    (out / METRICS).unlink(missing_ok=True)
    for name in ARTEFACTS:
        (out / name).unlink(missing_ok=True)
    budget = (*(out / BUDGET).glob("*.pt"), *(out / BUDGET).glob("metrics_*.json"))
    for p in (*(out / STATE).glob("*.pt"), *budget):
        p.unlink()
    (out / EXTENDING).unlink(missing_ok=True)
    (out / CONFIG).unlink(missing_ok=True)


@contextlib.contextmanager
def damaged(path: Path) -> Iterator[None]:
    """Any failure while restoring from ``path`` is one line naming the file."""
    try:
        yield
    except RunFileError:
        raise
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError, IndexError) as e:
        first = str(e).strip().splitlines()[0][:160] if str(e).strip() else type(e).__name__
        raise RunFileError(
            f"{path} is damaged ({type(e).__name__}: {first}); rerun with --force"
        ) from None


def check_state_finite(sac, path: Path) -> None:
    import torch

    for name, module in (("actor", sac.actor), ("critic", sac.critic)):
        for key, t in module.state_dict().items():
            if t.is_floating_point() and not torch.isfinite(t).all():
                raise RunFileError(f"{path}: non-finite {name} weights ({key}); rerun with --force")
