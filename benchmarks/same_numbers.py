"""Are two finished runs the same run? ``metrics.json`` (minus wall-clock) and every actor,
tensor for tensor. For refactors that must not move a number: run one seed before and after.

    .venv/bin/python benchmarks/same_numbers.py runs/before runs/after

Prints each difference and exits 1 if there is any, else prints "identical" and exits 0.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import torch

from hilserl.experiment.metrics import upgrade

ADDED: list[str] = []  # keys only the second run has (a newer schema's additions)
SKIP = {"wall_clock", "out", "schema"}  # the wall-clock, where it was written, the file format


def _diff(a, b, path: str, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k in SKIP:
                continue
            if k not in b:
                out.append(f"{path}/{k}: only in the first")
            elif k not in a:  # a key the newer code adds: reported, not a moved number
                ADDED.append(f"{path}/{k}")
            else:
                _diff(a[k], b[k], f"{path}/{k}", out)
    elif a != b and not (a != a and b != b):  # NaN == NaN here
        out.append(f"{path}: {str(a)[:80]} != {str(b)[:80]}")


def compare(a: Path, b: Path) -> list[str]:
    out: list[str] = []

    def metrics(run: Path) -> dict:  # in today's schema, whichever one the run wrote
        return upgrade(json.loads((run / "metrics.json").read_text()))

    _diff(metrics(a), metrics(b), "metrics", out)
    actors = sorted(p.name for p in a.glob("*actor.pt")) + sorted(
        f"budget/{p.name}" for p in (a / "budget").glob("*.pt")
    )
    for name in actors:
        if not (b / name).is_file():
            out.append(f"{name}: missing in {b}")
            continue
        sa = torch.load(a / name, weights_only=True)["state_dict"]
        sb = torch.load(b / name, weights_only=True)["state_dict"]
        if sa.keys() != sb.keys() or any(not torch.equal(sa[k], sb[k]) for k in sa):
            out.append(f"{name}: tensors differ")
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    a, b = map(Path, argv)
    diffs = compare(a, b)
    for d in diffs:
        print(d)
    if ADDED:
        print("keys only the second run has (not compared):", ", ".join(ADDED))
    n = len(list(a.glob("*actor.pt")))
    print("identical" if not diffs else f"{len(diffs)} differences", f"({n} actors compared)")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
