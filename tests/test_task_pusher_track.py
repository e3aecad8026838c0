"""pusher_track: push's env with a goal circling the shoulder; its model (push's but for the
integrator), the goal's motion, the contact, the expert, and the calibration. Push's own
behaviour (layout, reward terms, out-of-reach ending) is tested in tests/test_pusher_push.py.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hilserl.tasks import calibration
from hilserl.tasks import pusher_track as pt
from hilserl.tasks.pusher_push import PusherPushEnv
from hilserl.tasks.pusher_track import SPEC, PusherTrackEnv
from scripted_expert.push import PushExpert
from scripted_expert.pusher_track import TrackExpert
from tests import taskchecks as tc


def test_the_model_is_pushs_but_for_the_integrator():
    track, push = PusherTrackEnv().model, PusherPushEnv().model
    assert track.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    for name in ("body_mass", "body_inertia", "dof_armature", "dof_damping", "dof_frictionloss",
                 "geom_size", "geom_friction", "geom_contype", "pair_solref", "pair_geom1",
                 "pair_geom2", "actuator_gear", "jnt_range"):  # fmt: skip
        np.testing.assert_array_equal(getattr(track, name), getattr(push, name), err_msg=name)
    assert track.opt.timestep == push.opt.timestep == 0.005 and track.npair == 1


def test_the_goal_circles_away_from_the_puck_at_its_drawn_speed():
    env = PusherTrackEnv()
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        assert pt.OMEGA_MIN <= abs(env.omega) <= pt.OMEGA_MAX
        goal, puck = env.goal(), env.puck()
        np.testing.assert_allclose(obs[18:20], env.goal_velocity(), atol=1e-6)
        np.testing.assert_allclose(obs[:18], PusherPushEnv._get_obs(env), atol=1e-6)
        assert env.observation_space.contains(obs) and len(pt.OBS_SCALE) == pt.OBS_DIM
        bearing = lambda p: np.arctan2(p[1], p[0])  # noqa: E731
        sep = abs((bearing(goal) - bearing(puck) + np.pi) % (2 * np.pi) - np.pi)
        _, _, _, _, info = env.step(np.zeros(2))
        new_sep = abs((bearing(env.goal()) - bearing(puck) + np.pi) % (2 * np.pi) - np.pi)
        assert np.linalg.norm(env.goal()) == pytest.approx(np.linalg.norm(goal), abs=1e-12)
        turned = (bearing(env.goal()) - bearing(goal) + np.pi) % (2 * np.pi) - np.pi
        assert turned == pytest.approx(env.omega * env.dt, abs=1e-9)
        assert new_sep > sep or sep > np.pi - abs(turned)  # away from the puck
        assert info["distance"] == pytest.approx(np.linalg.norm(env.puck() - env.goal()))


def test_reward_terms_sum_and_success_is_judged_where_the_goal_now_is():
    env = PusherTrackEnv()
    env.reset(seed=3)
    for a in np.random.default_rng(3).uniform(-1, 1, (40, 2)):
        _, r, term, _, info = env.step(a)
        assert r == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))
        if term:
            break
    env.reset(seed=4)
    qpos = env.data.qpos.copy()
    ahead = env.goal() + env.goal_velocity() * env.dt  # where the goal will be after one step
    qpos[env._puck_qpos] = ahead + (0.04, 0.0)
    env.set_state(qpos, np.zeros(env.model.nv))
    _, _, _, _, info = env.step(np.zeros(2))
    assert info["distance"] == pytest.approx(0.04, abs=1e-3) and info["is_success"]


def test_under_the_expert_contact_is_shallow_and_the_puck_waits_for_it():
    pen, early, pairs = tc.expert_substeps(
        PusherTrackEnv(),
        TrackExpert(),
        range(100, 125),
        pt.MAX_EPISODE_STEPS,
        lambda e: e.puck(),
        before_physics=lambda e: e.move_goal(),
    )
    env = PusherTrackEnv()
    assert pairs == {(tc.geom(env, "fingertip"), tc.geom(env, "puck"))}
    assert pen.max() <= 0.0015  # measured: 1.0 mm worst on 400 seeds (6,000,000+)
    assert (pen > 0).all() and early.max() == 0.0  # Euler: no force without a listed contact


def test_holding_still_never_succeeds_and_ignoring_the_motion_costs():
    res = calibration.rollout(SPEC, lambda obs, seeds: np.zeros((len(obs), 2)), range(20))
    assert not res["success"].any()  # the goal circles away from a puck left where it is
    # the push expert aiming at the goal's present position falls behind on some layouts that
    # the leading expert wins (400 tuning layouts: 0.9075 against 0.9975)
    blind, lead = PushExpert(), TrackExpert()
    seeds = range(9_000_000, 9_000_060)
    a = calibration.rollout(SPEC, lambda obs, s: blind.act(obs[:, :18]), seeds)["success"]
    b = calibration.rollout(SPEC, lambda obs, s: lead.act(obs), seeds)["success"]
    assert b.mean() > a.mean() and b.mean() >= 0.98


def test_expert_succeeds_and_random_does_not_on_fresh_seeds():
    tc.assert_pins(SPEC)


def test_spec_is_tagged_and_calibrated():
    tc.assert_tagged_and_calibrated(SPEC, ("hard", "dense", "contact"), "hilserl/PusherTrack-v0")


@pytest.mark.slow
def test_calibration_meets_the_bounds_and_matches_the_spec():
    tc.assert_calibration_matches(SPEC)
