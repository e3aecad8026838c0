"""Files: the project's one atomic writer (a temp file in the same folder, fsynced, given the
usual permissions, then ``os.replace``d over the target, so a reader never sees half a file), and
checkpoints that are loaded with ``torch.load(weights_only=True)`` and validated before use.
Nothing here unpickles arbitrary objects. torch is imported only by the checkpoint functions, so
``eval/`` and the report can write through this module without it."""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ACTOR_FORMAT = "hilserl-actor-v1"
_UMASK = os.umask(0)
os.umask(_UMASK)


class RunFileError(ValueError):
    """A run directory or a file in it is missing, foreign or corrupted."""


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """A hidden temp path beside ``path`` for a writer that wants a file name (``savefig``); on
    success it is fsynced and renamed over ``path``, on any error removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        _publish(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_child_path(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """``atomic_path`` for a writer in a child process (ffmpeg), which an interrupt can leave
    running, or starting, after the parent has given up: the temp file lies in a hidden folder
    of its own beside ``path``, and on any error the folder goes, so a child that opens its
    output late finds no folder to create it in, and nothing is left behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    tmp = folder / f"{path.stem}{suffix}"
    try:
        yield tmp
        _publish(tmp, path)
    finally:
        for _ in range(500):  # a file created while the folder is being removed: remove again
            shutil.rmtree(folder, ignore_errors=True)
            if not folder.exists():
                break
            time.sleep(0.01)


def _publish(tmp: Path, path: Path) -> None:
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
    os.replace(tmp, path)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    return atomic_write_text(
        path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n"
    )


def atomic_torch_save(path: str | os.PathLike, obj: Any) -> Path:
    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    return atomic_write_bytes(path, buf.getvalue())


def safe_torch_load(path: str | os.PathLike) -> Any:
    """``torch.load`` restricted to tensors and plain containers; clear error on any bad file."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise RunFileError(f"file not found: {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncated zip, foreign pickle, wrong format: one message for all
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RunFileError(
            f"cannot load {path}: not a valid hilserl checkpoint ({first[:160]})"
        ) from None


def read_json(path: str | os.PathLike) -> dict:
    path = Path(path)
    if not path.is_file():
        raise RunFileError(f"file not found: {path}")
    try:
        obj = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise RunFileError(f"{path} is not valid JSON ({e})") from None
    if not isinstance(obj, dict):
        raise RunFileError(f"{path} does not hold a JSON object")
    return obj


def load_module(path, fmt: str, what: str, build, check=None):
    """One checkpoint loader for every saved network (actors, success classifiers): the file's
    ``format`` must be ``fmt``; ``check(ck)`` refuses a mismatch with the caller's task; the
    module ``build(ck)`` makes must take the saved weights, and they must be finite. Each failure
    is one ``RunFileError`` line naming the file. Returns ``(module in eval mode, checkpoint)``."""
    import torch

    ck = safe_torch_load(path)
    if not isinstance(ck, dict) or ck.get("format") != fmt:
        raise RunFileError(f"{path} is not a hilserl {what}")
    if check is not None:
        check(ck)
    try:
        module = build(ck)
        module.load_state_dict(ck["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        msg = str(e).splitlines()[0][:160] if str(e) else type(e).__name__
        raise RunFileError(
            f"{path}: weights do not match the recorded architecture ({msg})"
        ) from None
    for name, t in module.state_dict().items():
        if not torch.isfinite(t).all():
            raise RunFileError(f"{path}: non-finite values in {name}")
    return module.eval(), ck


def check_finite(ck: dict, path, keys) -> dict:
    """A loaded checkpoint whose state dicts under ``keys`` hold only finite tensors; else one
    ``RunFileError`` naming the file and the tensor."""
    import torch

    for key in keys:
        part = ck.get(key) if isinstance(ck, dict) else None
        for name, t in part.items() if isinstance(part, dict) else ():
            if torch.is_tensor(t) and t.is_floating_point() and not torch.isfinite(t).all():
                raise RunFileError(f"{path}: non-finite values in {key} {name}; rerun with --force")
    return ck
