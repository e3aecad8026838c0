"""Every registered task passes the same checks, as dm_control's suite tests do: a new task gets
them for free by defining a ``SPEC``."""

import importlib
import multiprocessing as mp
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hilserl
from hilserl import tasks
from hilserl.core.evaluate import Evaluator
from hilserl.core.policies import RandomPolicy

SPECS = list(tasks.SUITE.values())
IDS = [s.name for s in SPECS]
UNSEEN = 8_000_000  # seeds no other test uses


def test_the_suite_has_reach_and_push():
    assert {"pusher_reach", "pusher_push", "pusher_push_sparse"} <= set(tasks.SUITE)


@pytest.fixture(params=SPECS, ids=IDS)
def spec(request):
    return request.param


def test_registered_with_a_time_limit(spec):
    assert spec.env_id in gym.registry
    assert gym.registry[spec.env_id].max_episode_steps == spec.max_episode_steps
    env = spec.make_env()
    assert env.spec.max_episode_steps == spec.max_episode_steps
    env.close()


def test_get_by_name_id_and_import_path(spec):
    module = importlib.import_module(spec.entry_point.split(":")[0])
    attr = next(k for k, v in vars(module).items() if v is spec)
    assert tasks.get(spec.name) is spec
    assert tasks.get(spec.env_id) is spec
    assert tasks.get(f"{module.__name__}:{attr}") is spec
    with pytest.raises(ValueError, match="unknown task"):
        tasks.get("NoSuchTask-v9")


def test_check_env_including_render(spec):
    env = spec.make_env(render_mode="rgb_array", width=64, height=64)
    check_env(env.unwrapped)
    env.close()


def test_rendered_frame_is_not_blank(spec):
    env = spec.make_env(render_mode="rgb_array", width=96, height=96)
    env.reset(seed=UNSEEN)
    frame = env.render()
    assert frame.shape == (96, 96, 3) and frame.std() > 10
    env.close()


def rollout(spec, seed, actions):
    env = spec.make_env()
    obs, info = env.reset(seed=seed)
    out = [np.append(obs, spec.read_metric(info))]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(np.concatenate([obs, [r, spec.read_metric(info), term, trunc]]))
        if term or trunc:
            break
    env.close()
    return out


def test_deterministic_under_a_seed_and_varied_across_seeds(spec):
    acts = np.random.default_rng(0).uniform(-1, 1, (40, 2))
    a, b = rollout(spec, UNSEEN, acts), rollout(spec, UNSEEN, acts)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    starts = {tuple(rollout(spec, UNSEEN + s, [])[0].round(6)) for s in range(20)}
    assert len(starts) == 20


def test_obs_in_space_and_info_has_the_graded_keys(spec):
    env = spec.make_env()
    obs, info = env.reset(seed=UNSEEN)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert np.isfinite(spec.read_metric(info)) and not spec.read_success(info)
    assert len(spec.obs_scale) == obs.shape[0]
    env.close()


def test_truncation_at_the_horizon_not_termination(spec):
    env = spec.make_env()
    env.reset(seed=UNSEEN + 1)
    # zero actions leave the arm (nearly) still: nothing terminates, the TimeLimit truncates
    flags = [env.step(np.zeros(2))[2:4] for _ in range(spec.max_episode_steps)]
    assert not any(t for t, _ in flags)
    assert [tr for _, tr in flags] == [False] * (spec.max_episode_steps - 1) + [True]
    env.close()


def test_reward_terms_in_info_sum_to_the_reward(spec):
    env = spec.make_env()
    env.reset(seed=UNSEEN + 2)
    rng = np.random.default_rng(2)
    for _ in range(30):
        _, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2))
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert terms and r == pytest.approx(sum(terms))
        if term or trunc:
            break
    env.close()


def test_expert_clears_the_threshold_and_random_matches_its_calibration(spec):
    seeds = range(UNSEEN + 100, UNSEEN + 160)
    ev = Evaluator(spec, seeds)
    expert = ev(spec.make_expert())
    assert expert.mean_metric < spec.threshold and expert.success_rate >= 0.95
    rand = ev(RandomPolicy(2, seed=0))
    ev.close()
    assert rand.mean_metric > spec.threshold
    assert rand.mean_metric == pytest.approx(spec.calibration["random_final"], rel=0.15)


def _spec_in_child(ref: str, spec_bytes: bytes) -> tuple:
    import hilserl  # noqa: F401  (a fresh interpreter: the registry is rebuilt on import)
    from hilserl import tasks as t

    spec = pickle.loads(spec_bytes)
    return spec == t.get(ref), spec.make_env().observation_space.shape


def test_spec_round_trips_through_a_spawn_worker(spec):
    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:
        same, shape = pool.apply(_spec_in_child, (spec.env_id, pickle.dumps(spec)))
    assert same and shape == (len(spec.obs_scale),)


def test_smoke_run_of_the_pipeline(spec, tmp_path):
    from hilserl.config import RunConfig
    from hilserl.experiment import run

    cfg = RunConfig(env_id=spec.env_id, smoke=True, out=str(tmp_path / "r"), quiet=True,
                    parallel_arms=False)  # fmt: skip
    m = run(cfg)
    assert m["task"] == spec.name and m["env_id"] == spec.env_id
    assert m["threshold"] == spec.threshold and m["success_radius"] == spec.success_radius
    assert set(m["curves"]) == {"hil", "scratch"}
    assert (tmp_path / "r" / "hil_actor.pt").is_file()


def test_version_is_set():
    assert hilserl.__version__


def test_hilserl_tasks_lists_the_suite_and_measures_calibration():
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "hilserl.cli", "tasks", "--measure", "20"],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stderr
    for spec in SPECS:
        row = next(ln for ln in p.stdout.splitlines() if ln.startswith(spec.name + " "))
        assert spec.env_id in row and str(spec.max_episode_steps) in row
    assert "measured on 20 seeds" in p.stdout


def test_a_bare_gymnasium_make_of_a_suite_id_is_that_task():
    """Ids are registered with their spec's arguments: the sparse variant's id is the sparse,
    success-terminating env without any keyword (as spec.make_env builds it)."""
    import gymnasium as gym

    from hilserl import tasks

    for spec in tasks.SUITE.values():
        env = gym.make(spec.env_id)
        for k, v in spec.env_kwargs().items():
            assert getattr(env.unwrapped, k, v) == v, (spec.name, k)
        env.close()


@pytest.mark.parametrize("name", [n for n in tasks.SUITE if "contact" in tasks.SUITE[n].tags])
@pytest.mark.parametrize("wrapped", [False, True], ids=["unwrapped", "time_limited"])
def test_every_contact_task_passes_gymnasiums_checker(name, wrapped):
    from tests import taskchecks as tc

    spec = tasks.get(name)
    tc.check_env_clean(spec, wrapped, spec.max_episode_steps)
