"""The suite: every ``TaskSpec`` a task module in this package defines (``SPEC``, and variants
such as ``SPARSE_SPEC``) is a task, found by introspection as dm_control's suite finds its tasks,
and registered with gymnasium (``max_episode_steps`` included) on import.

``get(ref)`` resolves what a user types after ``--env``: a suite task's name
(``pusher_push``), its gymnasium id (``hilserl/PusherPush-v0``), or the import path of a spec
defined anywhere (``mypkg.tasks:SPEC``, or a function returning one), so a task or env from
outside the package goes through the same pipeline without editing it.
"""

from __future__ import annotations

import importlib
import pkgutil

from hilserl.tasks.spec import Budgets, TaskSpec, resolve

__all__ = ["SUITE", "Budgets", "TaskSpec", "get", "names", "same_task"]


def _collect() -> dict[str, TaskSpec]:
    suite: dict[str, TaskSpec] = {}
    for mod in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{mod.name}")
        for spec in vars(module).values():  # SPEC, and variants such as SPARSE_SPEC
            if isinstance(spec, TaskSpec):
                suite[spec.name] = spec
    return suite


SUITE: dict[str, TaskSpec] = _collect()
for _spec in SUITE.values():
    _spec.register()


def names() -> list[str]:
    return list(SUITE)


def same_task(ref, spec: TaskSpec) -> bool:
    """Whether ``ref`` (a name, an env id or an import path, as a run recorded it) is ``spec``'s
    task, however it was spelled; False when it does not resolve (a spec that no longer imports)."""
    if ref in (spec.env_id, spec.name):
        return True
    try:
        return get(ref).name == spec.name
    except (Exception, SystemExit):  # a third-party spec's import may fail in any way
        return False


def get(ref: str | TaskSpec) -> TaskSpec:
    """The spec for a task name, a suite env id, or a ``module:attr`` import path."""
    if isinstance(ref, TaskSpec):
        return ref
    for spec in SUITE.values():
        if ref in (spec.name, spec.env_id):
            return spec
    if ":" in ref:
        obj = resolve(ref)
        spec = obj() if callable(obj) and not isinstance(obj, TaskSpec) else obj
        if not isinstance(spec, TaskSpec):
            raise ValueError(f"{ref!r} is not a TaskSpec (got {type(spec).__name__})")
        return spec
    raise ValueError(
        f"unknown task {ref!r}; suite tasks: "
        + ", ".join(f"{s.name} ({s.env_id})" for s in SUITE.values())
        + "; for another gymnasium env pass the import path of a TaskSpec, 'module:SPEC'"
    )
