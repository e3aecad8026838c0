"""Process-level settings that make small-matrix training fast on a CPU, in one visible place."""

from __future__ import annotations

import ctypes
import sys

_DONE = False


def tune_malloc() -> bool:
    """Stop glibc from serving each ~0.5 MB activation with a fresh ``mmap``.

    A [256, 256] MLP at batch 256 allocates and frees activations of 256 KB-512 KB every op; above
    glibc's (dynamic) mmap threshold each one is a new mapping whose pages fault on first touch,
    which made elementwise ops ~10x slower than in isolation. Raising the mmap and trim
    thresholds keeps those blocks on the heap for reuse. Numerics are unchanged; measured in
    ``benchmarks/speed.py``. No-op off glibc. Returns whether it was applied.
    """
    global _DONE
    if _DONE:
        return True
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # from <malloc.h>
    ok = (
        libc.mallopt(m_mmap_threshold, 256 << 20) == 1
        and libc.mallopt(m_trim_threshold, 1 << 30) == 1
    )
    _DONE = ok
    return ok


def die_with_parent(parent: int, grace_s: float = 10.0) -> None:
    """Make a pool worker exit when its parent dies (a SIGKILLed ``run`` or ``sweep``).

    A watchdog thread polls the parent's pid; once orphaned it sends this process SIGTERM, whose
    handler stops the job at its next safe point (its last eval state kept), then exits after
    ``grace_s``: the pool's worker loop would otherwise wait forever for a next job on a pipe it
    holds both ends of. ``parent`` is the pid that made the pool: a worker can outlive it before
    its initializer even runs (spawning takes seconds)."""
    import os
    import signal
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(grace_s)
        os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def worker_init(parent: int) -> None:
    """Initializer of every pool worker: exit with the parent (``die_with_parent``), and ignore
    SIGINT outside a job. A Ctrl-C to the process group then never lands as KeyboardInterrupt in
    a worker holding the result queue's lock (which deadlocks the pool's shutdown); the parent
    stops its workers with SIGTERM, whose handler a run installs while it works. Give it the
    creating process's pid: ``initializer=worker_init, initargs=(os.getpid(),)``."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


def stop_pool(pool, grace_s: float = 30.0) -> None:
    """SIGTERM each worker of a ``ProcessPoolExecutor`` (a run stops at its next step, its last
    eval state kept), wait up to ``grace_s``, SIGKILL whatever is left, then shut down."""
    import contextlib
    import os
    import signal
    import time

    procs = list((getattr(pool, "_processes", None) or {}).values())
    # shutdown(wait=False) forgets the pool's manager thread; it is joined here instead. Left
    # running, it closes its wakeup pipe while the interpreter's exit hook writes to it (a
    # race in Python <= 3.11: "Exception ignored ... OSError: [Errno 9] Bad file descriptor")
    manager = getattr(pool, "_executor_manager_thread", None)
    for proc in procs:
        with contextlib.suppress(ProcessLookupError):
            os.kill(proc.pid, signal.SIGTERM)
    # a worker that stops its job then waits for the next one: tell it there is none
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + grace_s
    for proc in procs:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
            proc.join(5)
    pool.shutdown(wait=True, cancel_futures=True)
    if manager is not None:
        manager.join(max(5.0, deadline - time.monotonic()))


PRECISIONS = ("fp32", "bf16", "auto")


def bf16_native(device: str = "cpu") -> bool:
    """Whether bfloat16 matmuls run natively: AMX tiles or AVX-512 BF16 on a CPU (without them
    oneDNN emulates bf16, measured ~5x slower than float32 on an AVX-512 CPU), bf16 on a GPU."""
    import torch

    if str(device).startswith("cuda"):
        return bool(torch.cuda.is_available() and torch.cuda.is_bf16_supported())
    checks = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")  # torch.cpu's, not torch._C
    return any(bool(getattr(torch.cpu, c, lambda: False)()) for c in checks)


def resolve_precision(precision: str, device: str = "cpu") -> str:
    """``auto`` -> ``bf16`` where it is native, else ``fp32``; the others as given."""
    if precision == "auto":
        return "bf16" if bf16_native(device) else "fp32"
    return precision


def autocast(precision: str, device: str | object = "cpu"):
    """The learners' forward passes: bfloat16 matmuls under ``torch.autocast`` for ``bf16``
    (weights, gradients and Adam stay float32; losses are taken in float32), nothing for
    ``fp32``. A fresh context per use (they are cheap; ``nullcontext`` costs nothing)."""
    import contextlib

    import torch

    if precision != "bf16":
        return contextlib.nullcontext()
    kind = device.type if isinstance(device, torch.device) else str(device).split(":")[0]
    return torch.autocast(kind, dtype=torch.bfloat16)


def picklable(obj) -> bool:
    """Whether ``obj`` can go to a spawned process (a lambda or a local function in a task made
    at run time cannot)."""
    import pickle

    try:
        pickle.dumps(obj)
    except Exception:
        return False
    return True


def unguarded_main_call() -> bool:
    """Whether this call comes from a script's top level outside ``if __name__ == "__main__":``:
    a spawned process imports that script again, and would make the call again."""
    import ast
    from pathlib import Path

    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    name = getattr(getattr(main, "__spec__", None), "name", None) or ""
    if name.endswith("__main__"):  # `python -m pkg`: spawn does not run pkg/__main__.py again
        return False
    frame, top = sys._getframe(1), None
    while frame is not None and main is not None:  # the outermost frame of the script's top
        if frame.f_globals is vars(main) and frame.f_code.co_name == "<module>":
            top = frame
        frame = frame.f_back
    if top is None or not path:
        return False
    try:
        tree = ast.parse(Path(path).read_text())
    except (OSError, SyntaxError, ValueError, UnicodeDecodeError):
        return False
    tests = ('__name__ == "__main__"', '"__main__" == __name__')
    for node in ast.walk(tree):
        guard = isinstance(node, ast.If) and ast.unparse(node.test).replace("'", '"') in tests
        if guard and node.lineno <= top.f_lineno <= (node.end_lineno or node.lineno):
            return False
    return True
