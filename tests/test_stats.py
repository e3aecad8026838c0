"""eval.stats against hand-worked values from the literature and a by-hand Wilson quadratic."""

import math

import pytest

from eval.stats import (
    excludes_zero,
    newcombe_diff_interval,
    steps_to_threshold,
    wilson_interval,
)

Z95 = 1.959963984540054  # Phi^-1(0.975)


def wilson_by_hand(k, n, z=Z95):
    """Roots of (p_hat - p)^2 = z^2 p (1 - p) / n, i.e. a p^2 + b p + c = 0 below."""
    p_hat = k / n
    a, b, c = 1 + z * z / n, -(2 * p_hat + z * z / n), p_hat * p_hat
    root = math.sqrt(b * b - 4 * a * c)
    return (-b - root) / (2 * a), (-b + root) / (2 * a)


def newcombe_by_hand(k1, n1, k2, n2):
    (l1, u1), (l2, u2) = wilson_by_hand(k1, n1), wilson_by_hand(k2, n2)
    p1, p2 = k1 / n1, k2 / n2
    return (
        p1 - p2 - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2),
        p1 - p2 + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2),
    )


# Newcombe 1998a (Stat Med 17:857-872), Table I, method 3 (score, no continuity correction).
# By hand for 0/20: p_hat = 0 so c = 0 and the roots are 0 and z^2/(n + z^2) = 3.8415/23.8415.
WILSON_CASES = [
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718),
    (20, 20, 0.8389, 1.0),
]


@pytest.mark.parametrize(("k", "n", "lo", "hi"), WILSON_CASES)
def test_wilson_literature_values(k, n, lo, hi):
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=5e-5)
    assert got == pytest.approx(wilson_by_hand(k, n), abs=1e-12)


def test_wilson_zero_of_twenty_closed_form():
    assert wilson_interval(0, 20)[1] == pytest.approx(Z95**2 / (20 + Z95**2), abs=1e-12)


@pytest.mark.parametrize("n", [1, 7, 30, 1000])
def test_wilson_edges_are_exact(n):
    assert wilson_interval(0, n)[0] == 0.0
    assert wilson_interval(n, n)[1] == 1.0
    lo, hi = wilson_interval(1, n)
    assert 0.0 < lo < 1 / n <= hi <= 1.0


def test_wilson_widens_with_confidence():
    lo95, hi95 = wilson_interval(11, 30)
    lo99, hi99 = wilson_interval(11, 30, confidence=0.99)
    assert lo99 < lo95 and hi99 > hi95


# Newcombe 1998b (Stat Med 17:873-890), Table II, method 10. Each row is also recomputed from the
# by-hand Wilson quadratic above, e.g. (g) 10/10 - 0/20: l1 = 10/(10 + z^2) = 0.7225, u2 = 0.1611,
# so lo = 1 - sqrt(0.2775^2 + 0.1611^2) = 0.6791 and hi = 1 - sqrt(0 + 0) = 1.
NEWCOMBE_CASES = [
    (56, 70, 48, 80, 0.0524, 0.3339),  # (a)
    (9, 10, 3, 10, 0.1705, 0.8090),  # (b)
    (6, 7, 2, 7, 0.0582, 0.8062),  # (c)
    (5, 56, 0, 29, -0.0381, 0.1926),  # (d)
    (0, 10, 0, 20, -0.1611, 0.2775),  # (e)
    (0, 10, 0, 10, -0.2775, 0.2775),  # (f)
    (10, 10, 0, 20, 0.6791, 1.0),  # (g)
    (10, 10, 0, 10, 0.6075, 1.0),  # (h)
]


@pytest.mark.parametrize(("k1", "n1", "k2", "n2", "lo", "hi"), NEWCOMBE_CASES)
def test_newcombe_literature_values(k1, n1, k2, n2, lo, hi):
    got = newcombe_diff_interval(k1, n1, k2, n2)
    assert got == pytest.approx((lo, hi), abs=5e-5)
    assert got == pytest.approx(newcombe_by_hand(k1, n1, k2, n2), abs=1e-12)


def test_newcombe_reference_chapter_seed0():
    # pooled N=30, prior/HIL 0.37 (11/30) vs scratch 0.10 (3/30): the chapter prints +0.05 .. +0.46
    lo, hi = newcombe_diff_interval(11, 30, 3, 30)
    assert (round(lo, 2), round(hi, 2)) == (0.05, 0.46)
    assert excludes_zero(lo, hi)


def test_newcombe_is_antisymmetric():
    lo, hi = newcombe_diff_interval(56, 70, 48, 80)
    assert newcombe_diff_interval(48, 80, 56, 70) == pytest.approx((-hi, -lo), abs=1e-12)


@pytest.mark.parametrize(
    "args", [(-1, 10), (11, 10), (0, 0), (3, -2), (2.5, 10), (1, 10.0), ("1", 10)]
)
def test_bad_counts_raise(args):
    with pytest.raises(ValueError):
        wilson_interval(*args)
    with pytest.raises(ValueError):
        newcombe_diff_interval(*args, 1, 2)
    with pytest.raises(ValueError):
        newcombe_diff_interval(1, 2, *args)


@pytest.mark.parametrize("confidence", [0.0, 1.0, 1.5, -0.1])
def test_bad_confidence_raises(confidence):
    with pytest.raises(ValueError):
        wilson_interval(3, 10, confidence)


def test_steps_to_threshold():
    steps = [0, 1000, 2000, 3000]
    assert steps_to_threshold(steps, [0.2, 0.12, 0.09, 0.05], 0.10) == 2000
    assert steps_to_threshold(steps, [0.06, 0.2, 0.2, 0.2], 0.10) == 0
    assert steps_to_threshold(steps, [0.2, 0.10, 0.11, 0.10], 0.10) is None  # strictly below
    assert steps_to_threshold([], [], 0.10) is None
    with pytest.raises(ValueError):
        steps_to_threshold(steps, [0.1], 0.10)


def test_excludes_zero():
    assert excludes_zero(0.05, 0.46)
    assert excludes_zero(-0.3, -0.01)
    assert not excludes_zero(-0.16, 0.28)
    assert not excludes_zero(0.0, 0.3)  # touching zero does not exclude it
    with pytest.raises(ValueError):
        excludes_zero(0.3, 0.1)
