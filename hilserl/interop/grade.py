"""Grading any policy on a task's held-out test seeds, with the intervals the ledgers use.

``hilserl grade --env ID --policy SPEC`` rolls a policy out on the task's test seeds (the same
ones every hilserl run reports its success on; never a training, corrections or validation seed)
at the task's success radius and episode count, so two people grading on one task get numbers
that compare. SPEC is one of:

- a hilserl run directory (its HIL-SERL best checkpoint, ``hil_actor.pt``) or an actor
  checkpoint ``*.pt`` (loaded with ``weights_only`` and validated);
- ``module:attr``, a callable ``act(obs) -> action`` on one observation (or an object with an
  ``act`` method);
- an ONNX file ``*.onnx`` (``hilserl export``; needs ``pip install 'hilserl[onnx]'``);
- a Stable-Baselines3 model ``*.zip`` (``pip install 'hilserl[bench]'``);
- ``expert`` or ``random``, the task's own calibration policies.

A policy that raises, returns a wrong shape or a non-finite action is reported in one line that
names the episode (its seed) and the step.
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import numpy as np

from eval.stats import newcombe_diff_interval, wilson_interval
from hilserl.core.envguard import first_line
from hilserl.core.evaluate import EpisodeError, Evaluator
from hilserl.core.io import RunFileError
from hilserl.core.seeding import TEST_SEED_START
from hilserl.interop.leaderboard import (  # noqa: F401  (the leaderboard, re-exported)
    GRADE_FORMAT,
    append_leaderboard,
    leaderboard_table,
    read_leaderboard,
)


class CallablePolicy:
    """``act(obs) -> action`` on one observation, as a batched policy; an exception is tagged
    with the row (episode) it came from."""

    def __init__(self, fn, name: str):
        self.fn = fn.act if hasattr(fn, "act") and callable(fn.act) else fn
        self.name = name

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        out = []
        for i, o in enumerate(obs):
            try:
                a = np.asarray(self.fn(o))
            except (Exception, SystemExit) as e:  # a user's code: anything may come out of it
                raise EpisodeError(i, f"{self.name} raised {first_line(e)}") from None
            if a.dtype.kind == "c":  # float32 would keep the real part without a word
                raise EpisodeError(i, f"{self.name} returned a complex-valued action")
            try:
                with np.errstate(over="ignore", invalid="ignore"):  # beyond float32: inf, refused
                    out.append(a.astype(np.float32))
            except (TypeError, ValueError):
                raise EpisodeError(i, f"{self.name} returned a non-numeric action") from None
            if out[-1].shape != out[0].shape:
                raise EpisodeError(i, f"{self.name} returned shape {out[-1].shape}")
        return np.stack(out)


class OnnxPolicy:
    """An exported actor (``hilserl export``): observations in, deterministic actions out."""

    def __init__(self, path: Path, dims: tuple[int, int] | None = None):
        try:
            import onnxruntime as ort
        except ImportError:
            raise RunFileError(
                "grading an ONNX file needs onnxruntime: pip install 'hilserl[onnx]'"
            ) from None
        try:
            self.session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime's own error types
            raise RunFileError(f"{path}: not a loadable ONNX model ({str(e)[:120]})") from None
        ins, outs = self.session.get_inputs(), self.session.get_outputs()
        self.input = ins[0].name
        # the sizes first, in our words: onnxruntime's own message is cut before them
        got = (_width(ins), _width(outs))
        if dims is not None and any(g not in (None, d) for g, d in zip(got, dims, strict=True)):
            raise RunFileError(
                f"{path} maps {got[0]}-d observations to {got[1]}-d actions; the task's are "
                f"{dims[0]}-d and {dims[1]}-d"
            )

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        return self.session.run(None, {self.input: np.asarray(obs, dtype=np.float32)})[0]


def _width(args) -> int | None:
    """The last dimension of an ONNX graph's first input or output, where it is fixed."""
    shape = args[0].shape if args else None
    return shape[-1] if shape and isinstance(shape[-1], int) else None


class SB3Policy:
    """A Stable-Baselines3 model file, its algorithm read from the file itself."""

    def __init__(self, path: Path):
        algo = sb3_algorithm(path)
        try:
            import stable_baselines3 as sb3
        except ImportError:
            raise RunFileError(
                "grading an SB3 model needs stable-baselines3: pip install 'hilserl[bench]'"
            ) from None
        if not hasattr(sb3, algo):
            raise RunFileError(f"{path}: stable-baselines3 has no algorithm {algo}")
        try:
            self.model = getattr(sb3, algo).load(str(path), device="cpu")
        except Exception as e:  # SB3's loader: anything from a zip that only looks right
            raise RunFileError(f"{path}: not a loadable SB3 model ({first_line(e)})") from None

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        return self.model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)[0]


def sb3_algorithm(path: Path) -> str:
    """The SB3 algorithm a model zip names (``policy_class.__module__``: ``...sac.policies``)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
        module = data["policy_class"]["__module__"]
        parts = module.split(".")
        if parts[0] != "stable_baselines3" or len(parts) < 3:
            raise ValueError(module)
    except (zipfile.BadZipFile, KeyError, ValueError, TypeError, AttributeError, IndexError,
            UnicodeDecodeError, OSError):  # fmt: skip
        raise RunFileError(f"{path}: not a Stable-Baselines3 model (its data names no SB3 "
                           "policy class)") from None  # fmt: skip
    return parts[1].upper()


def load_graded_policy(ref: str, spec):
    """The policy behind a SPEC string (see the module docstring)."""
    from hilserl import tasks
    from hilserl.core.policies import TorchPolicy, load_actor, load_policy
    from hilserl.experiment.build import Dims

    if ref in ("expert", "random"):
        return load_policy(ref, task=spec)
    if not ref.strip():
        raise ValueError("--policy is empty: give a run directory, a .pt/.onnx/.zip file, "
                         "module:attr, expert or random")  # fmt: skip
    path = Path(ref)
    if path.is_dir():
        path = path / "hil_actor.pt"
        if not path.is_file():
            raise RunFileError(f"{ref}: not a finished hilserl run (no hil_actor.pt)")
    if path.suffix == ".pt":
        if not path.is_file():
            raise RunFileError(f"policy file not found: {path}")
        dims = Dims.of(spec)
        actor = load_actor(path, expect_dims=(dims.obs_dim, dims.act_dim))
        from hilserl.core.io import safe_torch_load

        trained_on = safe_torch_load(path).get("env_id")
        if not tasks.same_task(trained_on, spec):
            raise RunFileError(f"{path} was trained on {trained_on!r}, not {spec.env_id!r}")
        return TorchPolicy(actor)
    if path.suffix in (".onnx", ".zip"):
        if not path.is_file():
            raise RunFileError(f"policy file not found: {path}")
        dims = Dims.of(spec)
        if path.suffix == ".onnx":
            return OnnxPolicy(path, (dims.obs_dim, dims.act_dim))
        return SB3Policy(path)
    module, sep, attr = ref.partition(":")
    if not sep or not module or not attr:
        raise ValueError(
            f"--policy {ref!r}: give a run directory, a .pt/.onnx/.zip file, module:attr, "
            "expert or random"
        )
    try:
        fn = getattr(importlib.import_module(module), attr)
    except (Exception, SystemExit) as e:  # a user's module: a SyntaxError, a raise on import
        raise ValueError(f"--policy {ref!r}: cannot import it ({first_line(e)})") from None
    if not callable(fn) and not callable(getattr(fn, "act", None)):
        raise ValueError(f"--policy {ref!r} is neither callable nor has an act method")
    return CallablePolicy(fn, ref)


def check_outputs(*paths) -> None:
    """Output files (``--json``, ``--leaderboard``, ``--out``): each a file in an existing folder,
    checked before anything is graded or written."""
    for f in paths:
        if f and Path(f).is_dir():
            raise ValueError(f"{f} is a folder; give a file name")
        if f and not Path(f).parent.is_dir():
            raise ValueError(f"no such folder for {f}")


def grading_seeds(spec, episodes: int | None = None) -> range:
    """The task's test seeds: the ones every hilserl run reports its success on."""
    n = spec.budgets.eval_episodes if episodes is None else int(episodes)
    if not 1 <= n <= 100_000:
        raise ValueError(f"--episodes must be in [1, 100000], got {n}")
    return range(TEST_SEED_START, TEST_SEED_START + n)


def grade(spec, policy, episodes: int | None = None, name: str = "") -> dict:
    """Roll ``policy`` out on the task's test seeds; the result as a JSON-ready dict."""
    import hilserl

    seeds = grading_seeds(spec, episodes)
    ev = Evaluator(spec, seeds)
    try:
        r = ev(policy)
    finally:
        ev.close()
    lo, hi = wilson_interval(r.successes, r.n)
    return {
        "format": GRADE_FORMAT,
        "hilserl_version": hilserl.__version__,
        "task": spec.name,
        "env_id": spec.env_id,
        "policy": name,
        "seeds": [seeds.start, seeds.stop - 1],
        "episodes": r.n,
        "success_radius": r.success_radius,
        "mean_final_distance": r.mean_metric,
        "successes": r.successes,
        "success_rate": r.success_rate,
        "success_ci": [lo, hi],
        "outcomes": [
            {"seed": s, "final_distance": float(d), "success": bool(ok), "return": float(ret)}
            for s, d, ok, ret in zip(seeds, r.final_metric, r.success, r.returns, strict=True)
        ],
    }


def compare(a: dict, b: dict) -> dict:
    """Newcombe's interval on the success difference a - b (same task, seeds and radius)."""
    for key in ("task", "seeds", "episodes", "success_radius"):
        if a[key] != b[key]:
            raise ValueError(f"cannot compare grades that differ in {key}")
    lo, hi = newcombe_diff_interval(a["successes"], a["episodes"], b["successes"], b["episodes"])
    diff = a["success_rate"] - b["success_rate"]
    return {"against": b["policy"], "diff": diff, "diff_ci": [lo, hi],
            "excludes_zero": bool(lo > 0 or hi < 0)}  # fmt: skip


def summary(g: dict) -> str:
    lo, hi = g["success_ci"]
    s = (f"{g['policy']} on {g['task']} ({g['episodes']} test seeds {g['seeds'][0]}-"
         f"{g['seeds'][1]}): success {g['successes']}/{g['episodes']} = {g['success_rate']:.2f} "
         f"[{lo:.2f}, {hi:.2f}], mean final distance {g['mean_final_distance']:.4f}")  # fmt: skip
    if "comparison" in g:
        c = g["comparison"]
        lo, hi = c["diff_ci"]
        mark = ", excludes 0" if c["excludes_zero"] else ""
        s += f"\n  minus {c['against']}: {c['diff']:+.2f} [{lo:+.2f}, {hi:+.2f}] (Newcombe{mark})"
    return s
