"""pusher_precise: push's env held to 0.02 m; its model (push's but for the integrator), its
contact, its expert, and its calibration. Push's own behaviour (layout, reward terms,
out-of-reach ending) is tested in tests/test_pusher_push.py.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hilserl.tasks import calibration
from hilserl.tasks import pusher_precise as pr
from hilserl.tasks.arm2link import asset_path
from hilserl.tasks.pusher_precise import SPEC, PusherPreciseEnv
from hilserl.tasks.pusher_push import MAX_EPISODE_STEPS, PusherPushEnv
from scripted_expert.pusher_precise import PreciseExpert
from tests import taskchecks as tc


def test_the_model_is_pushs_but_for_the_integrator():
    precise = PusherPreciseEnv().model
    push = PusherPushEnv().model
    assert precise.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert push.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    for name in ("body_mass", "body_inertia", "dof_armature", "dof_damping", "dof_frictionloss",
                 "geom_size", "geom_friction", "pair_solref", "pair_geom1", "pair_geom2",
                 "actuator_gear", "jnt_range"):  # fmt: skip
        if name == "geom_size":  # the success disc is drawn at each env's radius
            keep = np.arange(push.ngeom) != tc.geom(PusherPushEnv(), "success_zone")
            np.testing.assert_array_equal(precise.geom_size[keep], push.geom_size[keep])
            continue
        np.testing.assert_array_equal(getattr(precise, name), getattr(push, name), err_msg=name)
    assert precise.opt.timestep == push.opt.timestep == 0.005
    assert "common/arm2link.xml" in asset_path("pusher_precise.xml").read_text()


def test_success_needs_the_puck_within_two_centimetres():
    env = PusherPreciseEnv()
    assert env.success_radius == pr.SUCCESS_RADIUS == 0.02 == SPEC.threshold
    env.reset(seed=0)
    goal = env.goal()
    for offset, won in ((0.019, True), (0.021, False), (0.04, False)):
        qpos = env.data.qpos.copy()
        qpos[env._puck_qpos] = goal + (offset, 0.0)
        env.set_state(qpos, np.zeros(env.model.nv))
        _, _, _, _, info = env.step(np.zeros(2))
        assert info["is_success"] == won and info["distance"] == pytest.approx(offset, abs=1e-4)
    assert env.model.geom_size[tc.geom(env, "success_zone"), 0] == 0.02


def test_only_the_fingertip_puck_pair_can_touch():
    env = PusherPreciseEnv()
    m = env.model
    assert not (m.geom_contype.any() or m.geom_conaffinity.any()) and m.npair == 1
    assert (int(m.pair_geom1[0]), int(m.pair_geom2[0])) == (tc.geom(env, "fingertip"),
                                                            tc.geom(env, "puck"))  # fmt: skip


def test_under_the_expert_contact_is_shallow_and_the_puck_waits_for_it():
    pen, early, pairs = tc.expert_substeps(
        PusherPreciseEnv(),
        PreciseExpert(),
        range(100, 130),
        pr.MAX_EPISODE_STEPS,
        lambda e: e.puck(),
    )
    env = PusherPreciseEnv()
    assert pairs == {(tc.geom(env, "fingertip"), tc.geom(env, "puck"))}
    assert pen.max() <= 0.0015  # measured: 1.0 mm worst on 400 seeds (6,000,000+)
    assert (pen > 0).all() and early.max() == 0.0  # Euler: no force without a listed contact


def test_random_play_never_touches_anything_but_the_puck():
    env = PusherPreciseEnv()
    pair = {(tc.geom(env, "fingertip"), tc.geom(env, "puck"))}
    for seed in range(8):
        env.reset(seed=seed)
        for a in np.random.default_rng(seed).uniform(-1, 1, (MAX_EPISODE_STEPS, 2)):
            _, _, term, _, _ = env.step(a)
            d = env.data
            assert {(c.geom1, c.geom2) for c in d.contact[: d.ncon]} <= pair
            if term:
                break


def test_holding_still_or_stopping_short_never_succeeds():
    expert = PreciseExpert()

    def short(obs):  # the expert aiming 3 cm short of the goal, on the puck -> goal line
        aimed = np.array(obs, copy=True)
        line = aimed[:, 12:14] - aimed[:, 8:10]
        norm = np.maximum(np.linalg.norm(line, axis=1, keepdims=True), 1e-9)
        aimed[:, 12:14] -= 0.03 * line / norm
        return expert.act(aimed)

    for policy in (lambda obs: np.zeros((len(obs), 2)), short):
        res = calibration.rollout(SPEC, lambda obs, seeds, p=policy: p(obs), range(20))
        assert not res["success"].any()
        assert res["final"].min() > SPEC.success_radius


def test_expert_succeeds_and_random_does_not_on_fresh_seeds():
    tc.assert_pins(SPEC)


def test_spec_is_tagged_and_calibrated():
    tc.assert_tagged_and_calibrated(SPEC, ("hard", "dense", "contact"), "hilserl/PusherPrecise-v0")


@pytest.mark.slow
def test_calibration_meets_the_bounds_and_matches_the_spec():
    tc.assert_calibration_matches(SPEC)


@pytest.mark.parametrize("speed, glide", [(0.1, 0.0014), (0.5, 0.0157), (1.0, 0.0375)])
def test_a_released_puck_glides_as_the_model_comment_says(speed, glide):
    travel, left = tc.glide(PusherPreciseEnv(), speed)  # 0.5 s, arm parked far away
    assert travel == pytest.approx(glide, abs=0.0005) and left < 1e-6
