"""pusher_dial: the env's contract, its physics (the one contact, honest and shallow), its expert,
and its calibration.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hilserl.tasks import calibration
from hilserl.tasks import pusher_dial as pd
from hilserl.tasks.arm2link import REACH
from hilserl.tasks.pusher_dial import SPEC, PusherDialEnv
from scripted_expert.pusher_dial import CONTACT, DialExpert
from tests import taskchecks as tc


def random_actions(seed: int, n: int = pd.MAX_EPISODE_STEPS) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 2))


def contacts(env) -> set[tuple[int, int]]:
    d = env.data
    return {(c.geom1, c.geom2) for c in d.contact[: d.ncon]}


# ---- the gymnasium contract ------------------------------------------------------------------
def test_observation_layout_matches_the_physics():
    env = PusherDialEnv()
    obs = tc.after_random_play(env)
    q, tip, th, t = env.arm_q(), env.fingertip(), env.angle(), env.target_angle
    err = pd.wrap(t - th)
    expected = np.concatenate(
        [np.cos(q), np.sin(q), env.arm_qvel(), tip, env.pivot()]
        + [[np.cos(th), np.sin(th), env.angular_velocity(), np.cos(t), np.sin(t)]]
        + [[np.sin(err), np.cos(err)], env.handle() - tip, env.target_end() - env.bar_end()]
    )
    assert obs.shape == (pd.OBS_DIM,) and obs.dtype == np.float32
    np.testing.assert_allclose(obs, expected, atol=1e-6)
    assert env.observation_space.contains(obs) and len(pd.OBS_SCALE) == pd.OBS_DIM
    # the handle and the bar's end are where the bar's angle puts them
    e = np.array([np.cos(th), np.sin(th)])
    np.testing.assert_allclose(env.handle(), env.pivot() + pd.HANDLE * e, atol=1e-9)
    np.testing.assert_allclose(env.bar_end(), env.pivot() + pd.BAR_LENGTH * e, atol=1e-9)


def test_layout_follows_the_spec_and_no_episode_starts_solved():
    env = PusherDialEnv()
    radii, turns = [], []
    for s in range(300):
        _, info = env.reset(seed=s)
        radii.append(np.linalg.norm(env.pivot()))
        turns.append(abs(info["angle_error"]))
        assert not info["is_success"]
        assert info["distance"] == pytest.approx(pd.BAR_LENGTH * abs(info["angle_error"]))
    radii, turns = np.array(radii), np.array(turns)
    assert radii.min() >= pd.PIVOT_MIN_RADIUS and radii.max() <= pd.PIVOT_MAX_RADIUS
    assert turns.min() >= pd.TURN_MIN and turns.max() <= pd.TURN_MAX
    # the whole bar stays in the reach, off the shoulder's centre, at every angle
    assert radii.max() + pd.BAR_LENGTH < REACH and radii.min() - pd.BAR_LENGTH >= 0.03


def test_same_seed_same_trajectory():
    a, b = PusherDialEnv(), PusherDialEnv()
    acts = random_actions(0, 40)
    for env in (a, b):
        env.reset(seed=11)
    for act in acts:
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb


def test_bad_settings_and_actions_are_rejected():
    with pytest.raises(ValueError, match="reward_type"):
        PusherDialEnv(reward_type="shaped")
    with pytest.raises(ValueError, match="success_radius"):
        PusherDialEnv(success_radius=0.05)  # bars would start inside the success arc
    tc.assert_bad_actions_refused(PusherDialEnv())


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_reward_terms_sum_to_the_reward(reward_type):
    env = PusherDialEnv(reward_type=reward_type)
    for a, r, _, info in tc.reward_steps(env, range(4), 50, random_actions):
        terms = {k for k in info if k.startswith("reward_")}
        rd, rn = -info["distance"], -0.5 * info["tip_to_handle"]
        assert info["dense_reward"] == pytest.approx(rd + rn - 0.1 * float(a @ a))
        assert info["progress_cost"] == pytest.approx(-(rd + rn))
        if reward_type == "sparse":
            assert terms == {"reward_success"} and r == float(info["is_success"])
        else:
            assert terms == {"reward_dist", "reward_near", "reward_ctrl"}


def test_sparse_and_terminate_on_success_ends_on_the_first_success():
    env, expert = PusherDialEnv(reward_type="sparse", terminate_on_success=True), DialExpert()
    obs, _ = env.reset(seed=21)
    for _ in range(pd.MAX_EPISODE_STEPS):
        obs, r, term, _, info = env.step(expert.act(obs))
        assert term == info["is_success"] and r == float(term)
        if term:
            break
    assert term and info["distance"] < env.success_radius


# ---- physics ---------------------------------------------------------------------------------
def test_model_constants_and_a_sane_dial():
    env = PusherDialEnv()
    m = env.model
    tc.assert_euler_control_period(env, pd)
    bar = tc.geom(env, "bar")
    assert m.geom_size[bar, 0] == pd.BAR_RADIUS
    assert m.geom_size[bar, 1] == pytest.approx(pd.BAR_LENGTH / 2)  # capsule half-length
    assert m.geom_size[tc.geom(env, "fingertip"), 0] == pd.FINGERTIP_RADIUS
    assert m.body_mass[env._dial] == pytest.approx(0.03)
    dof = env._dial_dof
    assert (m.dof_armature[dof], m.dof_damping[dof], m.dof_frictionloss[dof]) == (0, 0.001, 0.0023)
    env.reset(seed=0)
    unit, column = np.zeros(m.nv), np.zeros(m.nv)
    unit[dof] = 1.0
    mujoco.mj_mulM(m, env.data, column, unit)
    # the dial's own inertia about its pivot (4.0e-5 kg m^2), not the arm's armature of 1
    np.testing.assert_allclose(column, 4.0e-5 * unit, rtol=0.01)
    np.testing.assert_array_equal(m.pair_solref, [[0.01, 1.0]])


def test_only_the_fingertip_bar_pair_can_touch_and_links_pass_over():
    env = PusherDialEnv()
    m = env.model
    assert not (m.geom_contype.any() or m.geom_conaffinity.any())  # no automatic contacts
    assert m.npair == 1
    pair = (int(m.pair_geom1[0]), int(m.pair_geom2[0]))
    assert pair == (tc.geom(env, "fingertip"), tc.geom(env, "bar"))
    env.reset(seed=0)
    bar_top = env.data.geom_xpos[tc.geom(env, "bar"), 2] + pd.BAR_RADIUS
    for link in ("link0", "link1"):
        g = tc.geom(env, link)
        assert env.data.geom_xpos[g, 2] - m.geom_size[g, 0] > bar_top  # one layer above
    assert env.fingertip_height() == pytest.approx(env.data.xpos[env._dial, 2])
    for seed in range(8):  # random play touches nothing but the bar
        env.reset(seed=seed)
        for a in random_actions(seed):
            env.step(a)
            assert contacts(env) <= {pair}


@pytest.mark.parametrize("speed, coast", [(0.1, 0.0011), (0.5, 0.0124), (1.0, 0.0298)])
def test_a_released_dial_coasts_as_the_model_comment_says(speed, coast):
    env = PusherDialEnv()
    env.reset(seed=0)
    qpos, qvel = env.data.qpos.copy(), np.zeros(env.model.nv)
    qpos[env._arm_qpos] = (np.pi, 0.0)  # the arm straight out away from the dial
    qpos[env._arm_qpos[0]] += np.arctan2(*env.pivot()[::-1])
    qvel[env._dial_dof] = speed / pd.HANDLE
    start = qpos[env._dial_qpos]
    env.set_state(qpos, qvel)
    for _ in range(25):  # 0.5 s
        env.step(np.zeros(2))
        assert not contacts(env)
    assert (env.angle() - start) * pd.HANDLE == pytest.approx(coast, abs=0.0005)
    assert abs(env.angular_velocity()) < 1e-6


def test_under_the_expert_contact_is_shallow_and_the_dial_waits_for_it():
    pen, early, pairs = tc.expert_substeps(
        PusherDialEnv(), DialExpert(), range(100, 130), pd.MAX_EPISODE_STEPS, lambda e: [e.angle()]
    )
    env = PusherDialEnv()
    assert pairs == {(tc.geom(env, "fingertip"), tc.geom(env, "bar"))}
    assert pen.max() <= 0.0015  # measured: 1.1 mm worst on 400 seeds (6,000,000+)
    assert (pen > 0).all()  # every episode turned the dial by pushing it
    assert early.max() == 0.0  # Euler: no force without a listed contact


def test_progress_cost_falls_through_the_approach_while_distance_is_flat():
    tc.assert_progress_falls_while_distance_is_flat(PusherDialEnv(), DialExpert(), range(40, 46))


# ---- the expert, and failures that must not count ------------------------------------------
def test_expert_is_stateless_batched_and_in_the_box():
    tc.assert_expert_stateless(PusherDialEnv(), DialExpert())


def test_holding_still_or_turning_the_wrong_way_never_succeeds():
    expert = DialExpert()

    def wrong_way(obs):  # the expert told the error has the other sign: it turns away
        flipped = np.array(obs, copy=True)
        flipped[..., 15] *= -1
        return expert.act(flipped)

    for policy in (lambda obs: np.zeros((len(obs), 2)), wrong_way):
        res = calibration.rollout(SPEC, lambda obs, seeds, p=policy: p(obs), range(20))
        assert not res["success"].any() and (res["first_success"] < 0).all()
        assert res["final"].min() > 2 * SPEC.success_radius


def test_expert_succeeds_and_random_does_not_on_fresh_seeds():
    tc.assert_pins(SPEC)


def test_spec_is_tagged_and_calibrated():
    tc.assert_tagged_and_calibrated(SPEC, ("medium", "dense", "contact"), "hilserl/PusherDial-v0")
    assert CONTACT == pd.BAR_RADIUS + pd.FINGERTIP_RADIUS


@pytest.mark.slow
def test_calibration_meets_the_bounds_and_matches_the_spec():
    tc.assert_calibration_matches(SPEC)
