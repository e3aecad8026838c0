"""Where a run was measured: the code's commit and the machine, recorded in every metrics.json.

Runs on one machine are bit-reproducible, but not across CPUs: torch picks its kernels by the
instruction set (an AVX2 core and an AVX-512 core part after a few thousand updates). A figure is
only comparable with another measured on the same kernels, so each run says which it had, and
``hilserl report`` quotes it in the suite's saved report.
"""

from __future__ import annotations

import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the checkout (or site-packages) holding hilserl/


def _git(*args: str, root: Path) -> str | None:
    if not (root / ".git").exists():  # a file in a worktree, a folder in a clone
        return None
    try:
        done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              timeout=10, check=True)  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip()


def cpu_name() -> str:
    """The CPU's model name, with its family and model numbers where the name alone is generic
    (a VM often shows only "AMD EPYC")."""
    fields: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            key, _, value = line.partition(":")
            fields.setdefault(key.strip(), value.strip())
            if not line.strip():
                break  # the first processor says it for all
    except OSError:
        return platform.processor() or platform.machine() or "unknown"
    name = fields.get("model name") or platform.processor() or platform.machine() or "unknown"
    if "cpu family" in fields and "model" in fields:
        name += f" (family {fields['cpu family']}, model {fields['model']})"
    return name


def provenance(root: Path = ROOT) -> dict:
    """The commit (None outside a git checkout; ``dirty`` when tracked files differ from it),
    the CPU, the kernel set torch dispatches to, and the versions that decide the numbers."""
    import mujoco
    import numpy
    import torch

    import hilserl

    commit = _git("rev-parse", "HEAD", root=root)
    status = _git("status", "--porcelain", "--untracked-files=no", root=root) if commit else None
    return {
        "commit": commit or None,
        "dirty": bool(status) if commit else None,
        "hilserl": hilserl.__version__,
        "cpu": cpu_name(),
        "isa": torch.backends.cpu.get_cpu_capability(),
        "threads": torch.get_num_threads(),
        "torch": torch.__version__,
        "mujoco": mujoco.__version__,
        "numpy": numpy.__version__,
        "python": platform.python_version(),
        "platform": sys.platform,
    }


def describe(p: dict | None) -> str | None:
    """One line for a report, such as "commit 7dd2f40, AMD EPYC (family 25, model 1), AVX2,
    torch 2.13.0"."""
    if not isinstance(p, dict):
        return None
    commit = p.get("commit")
    head = (f"commit {commit[:7]}" + ("+dirty" if p.get("dirty") else "")) if commit else (
        f"hilserl {p.get('hilserl', '?')} (no commit)")  # fmt: skip
    return f"{head}, {p.get('cpu', '?')}, {p.get('isa', '?')}, torch {p.get('torch', '?')}"
