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
