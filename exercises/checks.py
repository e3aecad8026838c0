"""Predict, then run. Two exercises, graded across training seeds, never on one run.

Fill in each PREDICTION *before* running its check; the check launches the real runs (through
``hilserl sweep``, so finished runs are reused and an interrupted check resumes), prints what
happened, and passes only if your prediction matches on every seed it grades.

    .venv/bin/python -m pytest exercises/checks.py -k ex1 -s     # ~15 min on a 2-core laptop
    .venv/bin/python -m pytest exercises/checks.py -k ex2 -s     # ~15 min

Runs go to runs/exercises/ (delete it to start over).
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "runs" / "exercises"

# ---- Exercise 1 ------------------------------------------------------------------------------
# Does HIL-SERL (AWAC prior on 60 expert corrections, then online SAC with the corrections kept in
# the replay) clear the 0.10 m threshold in FEWER online samples than SAC from scratch, on EVERY
# one of training seeds 0, 1 and 2?   Answer True or False.
EX1_PREDICTION: bool | None = None

# ---- Exercise 2 ------------------------------------------------------------------------------
# Starve the corrections: 5 expert episodes instead of 60 (seeds 0 and 1). Predict, for the
# starved runs compared with the default ones:
#   "prior":      is the prior's eval distance "worse" or "same" (within 0.01 m) or "better"?
#   "head_start": does HIL-SERL still clear at 0 online samples on both seeds? "kept" or "lost"
EX2_PREDICTION: dict | None = None  # e.g. {"prior": "worse", "head_start": "lost"}


def sweep(out: Path, seeds, *flags) -> list[dict]:
    cmd = [sys.executable, "-m", "hilserl.cli", "sweep", "--seeds", *map(str, seeds), "--out",
           str(out), "--workers", "2", *flags]  # fmt: skip
    subprocess.run(cmd, check=True)
    runs = []
    for metrics in sorted(out.glob("**/metrics.json")):
        if "report" not in metrics.parts:
            runs.append(json.loads(metrics.read_text()))
    return runs


def _require(prediction, name):
    if prediction is None:
        pytest.fail(f"fill in {name} in exercises/checks.py before running the check")


def test_ex1_hil_clears_before_scratch_on_every_seed():
    _require(EX1_PREDICTION, "EX1_PREDICTION")
    runs = sweep(OUT / "ex1", [0, 1, 2])
    outcome = True
    print("\nseed  HIL-SERL samples-to-threshold  scratch samples-to-threshold")
    for m in sorted(runs, key=lambda m: m["seed"]):
        h, s = m["hil_steps_to_threshold"], m["scratch_steps_to_threshold"]
        fewer = h is not None and (s is None or h < s)
        outcome &= fewer
        print(f"{m['seed']:>4}  {h!s:>29}  {s!s:>28}   {'fewer' if fewer else 'NOT fewer'}")
    print(f"outcome: {outcome}; your prediction: {EX1_PREDICTION}")
    assert outcome == EX1_PREDICTION, "the runs disagree with your prediction: read the curves"


def test_ex2_starved_corrections():
    _require(EX2_PREDICTION, "EX2_PREDICTION")
    runs = sweep(OUT / "ex2", [0, 1], "--corr-episodes", "5", "60")
    by = {(m["corr_episodes"], m["seed"]): m for m in runs}
    print("\ncorr episodes  seed  prior eval dist  HIL-SERL samples-to-threshold")
    for (n, seed), m in sorted(by.items()):
        print(
            f"{n:>13}  {seed:>4}  {m['prior_eval_metric']:>15.4f}  "
            f"{m['hil_steps_to_threshold']!s:>29}"
        )
    deltas = [by[5, s]["prior_eval_metric"] - by[60, s]["prior_eval_metric"] for s in (0, 1)]
    if all(d > 0.01 for d in deltas):
        prior = "worse"
    elif all(d < -0.01 for d in deltas):
        prior = "better"
    elif all(abs(d) <= 0.01 for d in deltas):
        prior = "same"
    else:
        prior = "mixed"
    head = "kept" if all(by[5, s]["hil_steps_to_threshold"] == 0 for s in (0, 1)) else "lost"
    outcome = {"prior": prior, "head_start": head}
    print(f"outcome: {outcome}; your prediction: {EX2_PREDICTION}")
    assert outcome == EX2_PREDICTION, "the runs disagree with your prediction: read the curves"
