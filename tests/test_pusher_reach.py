"""The pusher_reach env: its geometry, layout, reward terms, bad actions (the suite-wide checks
are in test_tasks.py)."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hilserl  # noqa: F401  (registers the suite)
from hilserl.tasks import arm2link as A
from hilserl.tasks import pusher_reach as E


def make(**kw):
    return gym.make(E.ENV_ID, **kw)


def test_check_env_passes_including_render():
    env = make(render_mode="rgb_array", width=64, height=64)
    check_env(env.unwrapped)  # renders every listed mode too
    env.close()


def test_registered_and_rgb_render_is_not_blank():
    env = make(render_mode="rgb_array", width=96, height=96)
    env.reset(seed=1)
    frame = env.render()
    assert frame.shape == (96, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # arm, target and floor drawn, not an empty buffer
    env.close()


def test_model_geometry_matches_module_constants():
    m = mujoco.MjModel.from_xml_path(str(A.asset_path("pusher_reach.xml")))
    assert m.opt.timestep == pytest.approx(E.TIMESTEP)
    assert m.body("body1").pos[0] == pytest.approx(A.LINK1)
    assert m.body("fingertip").pos[0] == pytest.approx(A.LINK2)
    assert m.jnt_range[m.joint("joint1").id] == pytest.approx([-A.ELBOW_LIMIT, A.ELBOW_LIMIT])
    assert (m.actuator_ctrlrange == [[-1, 1], [-1, 1]]).all()
    assert m.nq == 2 and m.nu == 2
    env = make()
    assert env.unwrapped.dt == pytest.approx(E.CONTROL_DT) == pytest.approx(0.02)


def test_spaces():
    env = make()
    assert env.observation_space.shape == (10,)
    assert env.observation_space.dtype == np.float32
    assert env.action_space.shape == (A.ACT_DIM,)
    assert (env.action_space.low == -1).all() and (env.action_space.high == 1).all()
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert set(info) >= {"distance", "is_success"}


def rollout(seed, actions):
    env = make()
    obs, _ = env.reset(seed=seed)
    traj = [obs]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        traj.append(np.append(obs, r))
    return np.array(traj[0]), np.array(traj[1:])


def test_same_seed_same_actions_identical_trajectory():
    acts = np.random.default_rng(0).uniform(-1, 1, (50, 2))
    o1, t1 = rollout(7, acts)
    o2, t2 = rollout(7, acts)
    assert np.array_equal(o1, o2) and np.array_equal(t1, t2)


def test_different_seeds_different_targets():
    env = make()
    targets = {tuple(env.reset(seed=s)[0][4:6].round(6)) for s in range(20)}
    assert len(targets) == 20


def test_targets_inside_the_reachable_annulus():
    env = make()
    r = np.array([np.linalg.norm(env.reset(seed=s)[0][4:6]) for s in range(500)])
    assert r.min() >= E.TARGET_MIN_RADIUS and r.max() <= E.TARGET_MAX_RADIUS
    # uniform over the area: the median radius is sqrt of the mean of the squared bounds
    expected = np.sqrt((E.TARGET_MIN_RADIUS**2 + E.TARGET_MAX_RADIUS**2) / 2)
    assert np.median(r) == pytest.approx(expected, rel=0.08)


def test_reward_terms_sum_and_distance_matches_obs():
    env = make(ctrl_cost_weight=0.1)
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = rng.uniform(-1.5, 1.5, 2)  # out-of-box actions are clipped before the cost
        obs, r, term, trunc, info = env.step(a)
        assert r == pytest.approx(info["reward_dist"] + info["reward_ctrl"])
        assert info["reward_dist"] == pytest.approx(-info["distance"])
        assert info["reward_ctrl"] == pytest.approx(-0.1 * np.sum(np.clip(a, -1, 1) ** 2))
        assert info["distance"] == pytest.approx(np.linalg.norm(obs[8:10]), abs=1e-6)
        assert info["is_success"] == (info["distance"] < 0.05)


def test_fingertip_matches_forward_kinematics_of_obs():
    env = make()
    env.reset(seed=5)
    for _ in range(10):
        obs, *_ = env.step(env.action_space.sample())
        q = np.arctan2(obs[2:4], obs[0:2])
        tip = A.LINK1 * np.array([np.cos(q[0]), np.sin(q[0])]) + A.LINK2 * np.array(
            [np.cos(q.sum()), np.sin(q.sum())]
        )
        assert tip - obs[4:6] == pytest.approx(obs[8:10], abs=1e-5)


def test_fixed_length_episode_is_truncation_not_termination():
    env = make()
    env.reset(seed=0)
    assert env.spec.max_episode_steps == E.MAX_EPISODE_STEPS == 50
    flags = [env.step(np.zeros(2))[2:4] for _ in range(50)]
    assert not any(t for t, _ in flags)
    assert [tr for _, tr in flags] == [False] * 49 + [True]


def test_success_radius_is_a_constructor_argument():
    env = make(success_radius=0.5)
    _, info = env.reset(seed=0)
    assert info["is_success"] == (info["distance"] < 0.5)
    with pytest.raises(ValueError):
        make(success_radius=0.0)


@pytest.mark.parametrize(
    "bad", [np.zeros(3), np.zeros((1, 2)), np.array([np.nan, 0.0]), np.array([0.0, np.inf]), 0.5]
)
def test_bad_actions_raise_value_error(bad):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.unwrapped.step(bad)


def test_missing_or_malformed_model_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        make(model_path=tmp_path / "nope.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body>")
    with pytest.raises(ValueError):
        make(model_path=bad)
