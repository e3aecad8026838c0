"""Interval estimates and samples-to-threshold: pure functions on counts and curves.

No training here; every function takes numbers a run already saved.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping, Sequence

import numpy as np


def _counts(k: int, n: int) -> tuple[int, int]:
    try:
        k, n = operator.index(k), operator.index(n)
    except TypeError:
        raise ValueError(f"counts must be integers, got k={k!r}, n={n!r}") from None
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    return k, n


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson (1927) score interval for a binomial proportion k/n.

    The bounds are the two roots p of (k/n - p)^2 = z^2 p (1 - p) / n, z = Phi^-1((1 + c) / 2):

        (k + z^2/2 +- z sqrt(k (n - k) / n + z^2/4)) / (n + z^2)

    without continuity correction (Newcombe 1998a, Stat Med 17:857-872, method 3), computed by
    ``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``. Unlike the Wald interval it
    stays inside [0, 1] and is not degenerate at k = 0 or k = n: 0/20 -> (0, 0.1611).
    """
    k, n = _counts(k, n)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    from scipy.stats import binomtest  # here, not at the top: scipy.stats takes ~1.5 s to import

    ci = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def newcombe_diff_interval(
    k1: int, n1: int, k2: int, n2: int, confidence: float = 0.95
) -> tuple[float, float]:
    """Newcombe (1998b, Stat Med 17:873-890) hybrid score interval, "method 10", for p1 - p2.

    With d = p1 - p2 and (l_i, u_i) the Wilson interval of sample i:

        lo = d - sqrt((p1 - l1)^2 + (u2 - p2)^2)
        hi = d + sqrt((u1 - p1)^2 + (p2 - l2)^2)

    The two samples must be independent (separate eval rollouts per arm). Paper's examples:
    56/70 - 48/80 -> (0.0524, 0.3339); 9/10 - 3/10 -> (0.1705, 0.8090).
    """
    k1, n1 = _counts(k1, n1)
    k2, n2 = _counts(k2, n2)
    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson_interval(k1, n1, confidence)
    l2, u2 = wilson_interval(k2, n2, confidence)
    d = p1 - p2
    return d - math.hypot(p1 - l1, u2 - p2), d + math.hypot(u1 - p1, p2 - l2)


def steps_to_threshold(
    steps: Sequence[int], dists: Sequence[float], threshold: float
) -> int | None:
    """First online step whose eval mean final distance is strictly below ``threshold``.

    ``steps`` and ``dists`` are one arm's eval curve, in step order; None if it never clears.
    """
    if len(steps) != len(dists):
        raise ValueError(f"steps and dists differ in length: {len(steps)} vs {len(dists)}")
    for step, dist in zip(steps, dists, strict=True):
        if dist < threshold:
            return int(step)
    return None


def excludes_zero(lo: float, hi: float) -> bool:
    """True where the interval [lo, hi] lies wholly above or wholly below zero."""
    if lo > hi:
        raise ValueError(f"interval bounds out of order: lo={lo} > hi={hi}")
    return lo > 0.0 or hi < 0.0


def iqm(scores) -> float:
    """Interquartile mean: the mean of the middle half of the scores (25 % trimmed off each end,
    ``scipy.stats.trim_mean``), the aggregate rliable recommends (Agarwal et al. 2021)."""
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(scores, dtype=float).ravel(), 0.25))


def optimality_gap(scores, target: float = 1.0) -> float:
    """How far the scores fall short of ``target`` on average (a score above it counts as 0)."""
    return float(np.mean(np.maximum(target - np.asarray(scores, dtype=float), 0.0)))


def stratified_bootstrap(
    scores: Mapping[str, Sequence[float]], stat=iqm, reps: int = 2000, confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:  # fmt: skip
    """``(point, lo, hi)``: ``stat`` of all scores pooled, and its percentile interval over
    bootstrap samples that resample each stratum's (task's) seeds with replacement, as rliable
    does. Deterministic under ``seed``."""
    strata = [np.asarray(v, dtype=float) for v in scores.values()]
    if not strata or any(s.size == 0 for s in strata):
        raise ValueError("every stratum needs at least one score")
    rng = np.random.default_rng(seed)
    boot = np.empty(reps)
    for i in range(reps):
        boot[i] = stat(np.concatenate([s[rng.integers(0, s.size, s.size)] for s in strata]))
    a = (1 - confidence) / 2
    point = stat(np.concatenate(strata))
    return point, float(np.quantile(boot, a)), float(np.quantile(boot, 1 - a))


def aggregate(scores: Mapping[str, Sequence[float]], reps: int = 2000, seed: int = 0) -> dict:
    """IQM, mean and optimality gap of per-run scores (task -> per-seed scores), each with its
    stratified-bootstrap 95 % interval."""
    out = {}
    for name, stat in (("iqm", iqm), ("mean", lambda x: float(np.mean(x))),
                       ("optimality_gap", optimality_gap)):  # fmt: skip
        point, lo, hi = stratified_bootstrap(scores, stat, reps, seed=seed)
        out[name] = {"value": point, "ci": [lo, hi]}
    out["runs"] = int(sum(len(v) for v in scores.values()))
    return out
