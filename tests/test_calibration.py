"""``hilserl.tasks.calibration.measure``: generic over task specs, deterministic, and on
pusher_push it reproduces ``benchmarks/push_calibration.py``'s figures."""

from __future__ import annotations

import numpy as np
import pytest

from hilserl import tasks
from hilserl.tasks import calibration
from hilserl.tasks.calibration import BOUNDS, measure, random_policy, rollout, within_bounds

PUSH = tasks.get("pusher_push")


def _numbers(fig: dict) -> dict:
    return {k: v for k, v in fig.items() if k != "seconds"}


def test_measure_on_push_is_quick_deterministic_and_sane():
    a = measure("pusher_push", 12)
    b = measure(PUSH, 12)  # a name or a spec
    assert _numbers(a) == _numbers(b)
    assert a["task"] == "pusher_push" and a["episodes"] == 12
    assert a["expert_success"] == 1.0 and a["expert_final"] < PUSH.threshold
    assert a["random_final"] > PUSH.threshold and 0 <= a["random_success"] <= 1
    assert 0 < a["expert_steps_to_success"] < PUSH.max_episode_steps
    assert "bc60_success" not in a


def test_the_figures_do_not_depend_on_how_episodes_are_batched():
    seeds = range(calibration.RANDOM_SEEDS, calibration.RANDOM_SEEDS + 10)
    a = rollout(PUSH, random_policy(2), seeds, batch=3)
    b = rollout(PUSH, random_policy(2), seeds, batch=10)
    for key in ("final", "success", "first_success"):
        np.testing.assert_array_equal(a[key], b[key])


def test_a_tiny_clone_is_deterministic_under_its_seed():
    kw = {"bc_seeds": (0,), "bc_steps": 20, "demo_episodes": 3, "bc_eval_episodes": 4}
    a, b = measure(PUSH, 2, bc=True, **kw), measure(PUSH, 2, bc=True, **kw)
    assert _numbers(a) == _numbers(b)
    assert a["demo_transitions"] == 3 * PUSH.max_episode_steps
    assert a["bc60_success_per_seed"] == [a["bc60_success"]]
    other = measure(PUSH, 2, bc=True, **(kw | {"bc_seeds": (1,)}))
    assert other["bc60_final"] != a["bc60_final"]  # the training seed matters


def test_recorded_demos_are_the_live_steps_in_seed_order():
    seeds = range(calibration.DEMO_SEEDS, calibration.DEMO_SEEDS + 2)
    res = rollout(PUSH, calibration.expert_policy(PUSH), seeds, record=True)
    n = PUSH.max_episode_steps
    assert res["obs"].shape == (2 * n, 18) and res["action"].shape == (2 * n, 2)
    env = PUSH.make_env()
    first, _ = env.reset(seed=seeds[1])
    np.testing.assert_array_equal(res["obs"][1], first)  # step 0: seed 0's row, then seed 1's


def test_within_bounds_reads_the_suite_bounds():
    assert BOUNDS == {"expert_success": (0.98, 1.0), "random_success": (0.0, 0.05),
                      "bc60_success": (0.05, 0.40)}  # fmt: skip
    ok = {"expert_success": 0.99, "random_success": 0.05, "bc60_success": 0.2}
    assert all(within_bounds(ok).values())
    assert within_bounds(ok | {"bc60_success": 0.41}) == {
        "expert_success": True, "random_success": True, "bc60_success": False}  # fmt: skip
    assert within_bounds({"expert_final": 0.1}) == {}


def test_torch_threads_are_restored():
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    kw = {"bc_seeds": (0,), "bc_steps": 2, "demo_episodes": 1, "bc_eval_episodes": 1}
    measure(PUSH, 1, bc=True, threads=1, **kw)
    assert torch.get_num_threads() == before


@pytest.mark.slow
def test_push_clone_lands_near_its_documented_figure():
    # push's spec documents 0.31 (benchmarks/push_calibration.py, seeds 0-2: 0.34, 0.33, 0.25)
    fig = measure(PUSH, 400, bc=True)
    assert fig["bc60_success_per_seed"][0] == pytest.approx(0.34, abs=1e-9)  # the same clone
    assert fig["bc60_success"] == pytest.approx(PUSH.calibration["bc60_success"], abs=0.03)
    assert fig["random_final"] == pytest.approx(PUSH.calibration["random_final"], rel=0.05)
    assert fig["expert_final"] == pytest.approx(PUSH.calibration["expert_final"], rel=0.05)
