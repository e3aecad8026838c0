"""pusher_slot: the env's contract, its physics (five explicit contacts, none through the wall),
its expert, and its calibration.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hilserl.tasks import calibration
from hilserl.tasks import pusher_slot as ps
from hilserl.tasks.pusher_slot import SPEC, PusherSlotEnv
from scripted_expert.push import PushExpert
from scripted_expert.pusher_slot import SlotExpert
from tests import taskchecks as tc

PAIRS = [("fingertip", "puck"), ("puck", "wall_in"), ("puck", "wall_out"),
         ("fingertip", "wall_in"), ("fingertip", "wall_out")]  # fmt: skip


def random_actions(seed: int, n: int = ps.MAX_EPISODE_STEPS) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 2))


def pair_ids(env) -> set[tuple[int, int]]:
    return {(tc.geom(env, a), tc.geom(env, b)) for a, b in PAIRS}


def contacts(env) -> set[tuple[int, int]]:
    d = env.data
    return {(c.geom1, c.geom2) for c in d.contact[: d.ncon]}


def wall_frame(env, p) -> tuple[float, float]:
    """(s, l) of point ``p``: across the wall (negative on the puck's side), along it from the
    slot's centre (positive away from the shoulder)."""
    along = env.slot_centre / np.linalg.norm(env.slot_centre)
    rel = np.asarray(p) - env.slot_centre
    return float(rel @ env.normal), float(rel @ along)


# ---- the gymnasium contract ------------------------------------------------------------------
def test_observation_layout_matches_the_physics():
    env = PusherSlotEnv()
    obs = tc.after_random_play(env)
    expected = np.concatenate([tc.push_observation(env), env.slot_centre, env.normal])
    assert obs.shape == (ps.OBS_DIM,) and obs.dtype == np.float32
    np.testing.assert_allclose(obs, expected, atol=1e-6)
    assert env.observation_space.contains(obs) and len(ps.OBS_SCALE) == ps.OBS_DIM


def test_layout_blocks_the_straight_push_and_no_episode_starts_solved():
    env = PusherSlotEnv()
    for s in range(300):
        _, info = env.reset(seed=s)
        (s_p, l_p), (s_g, l_g) = wall_frame(env, env.puck()), wall_frame(env, env.goal())
        s_tip = wall_frame(env, env.fingertip())[0]
        assert ps.PUCK_S[0] <= s_p <= ps.PUCK_S[1] and abs(l_p) <= ps.PUCK_CONE * -s_p + 1e-9
        assert ps.GOAL_S[0] <= s_g <= ps.GOAL_S[1] and abs(l_g) <= ps.GOAL_L
        assert s_tip <= -ps.TIP_CLEARANCE  # the arm starts on the puck's side
        radii = np.linalg.norm([env.puck(), env.goal()], axis=1)
        assert radii.min() >= ps.OBJECT_MIN_RADIUS and radii.max() <= ps.OBJECT_MAX_RADIUS
        # the straight push's line meets the wall's face, past the slot's edge
        l_cross = l_p + (l_g - l_p) * -s_p / (s_g - s_p)
        assert abs(l_cross) >= ps.SLOT_WIDTH / 2 + ps.BLOCK_MARGIN
        assert not info["is_success"] and info["path_distance"] >= info["distance"]
        assert env.t == 0


def test_the_wall_leaves_exactly_the_slot():
    env = PusherSlotEnv()
    m = env.model
    env.reset(seed=5)
    ends = []
    for name in ("wall_in", "wall_out"):
        g = tc.geom(env, name)
        np.testing.assert_allclose(m.geom_size[g], (ps.WALL_HALF_LENGTH, 0.012, 0.01))
        centre = wall_frame(env, env.data.geom_xpos[g, :2])
        assert centre[0] == pytest.approx(0.0, abs=1e-9)  # on the wall's line
        ends += [centre[1] - ps.WALL_HALF_LENGTH, centre[1] + ps.WALL_HALF_LENGTH]
    assert ends[1] == pytest.approx(-ps.SLOT_WIDTH / 2) and ends[2] == pytest.approx(
        ps.SLOT_WIDTH / 2
    )
    # the outer segment runs past the reach; the inner one through the shoulder's riser
    slot_r = np.linalg.norm(env.slot_centre)
    assert slot_r + ends[3] > 0.21 and slot_r + ends[0] < -0.1
    assert m.geom_size[tc.geom(env, "riser"), 0] < ps.WALL_HALF_THICKNESS


def test_bad_settings_and_actions_are_rejected():
    with pytest.raises(ValueError, match="reward_type"):
        PusherSlotEnv(reward_type="shaped")
    with pytest.raises(ValueError, match="success_radius"):
        PusherSlotEnv(success_radius=0.06)  # a puck still in the slot could count
    tc.assert_bad_actions_refused(PusherSlotEnv())


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_reward_terms_sum_to_the_reward(reward_type):
    env = PusherSlotEnv(reward_type=reward_type)
    for a, r, _, info in tc.reward_steps(env, range(6), 60, random_actions):
        rd, rn = -info["distance"], -0.5 * info["tip_to_puck"]
        assert info["dense_reward"] == pytest.approx(rd + rn - 0.1 * float(a @ a))
        assert info["progress_cost"] == pytest.approx(info["path_distance"] - rn)
        if reward_type == "sparse":
            assert r == float(info["is_success"])


def test_out_of_reach_terminates_with_the_return_of_staying_stuck():
    env = PusherSlotEnv()
    env.reset(seed=2)
    out = env.puck() / np.linalg.norm(env.puck())
    qpos, qvel = env.data.qpos.copy(), env.data.qvel.copy()
    qpos[env._puck_qpos], qvel[env._puck_dof] = 0.199 * out, 0.5 * out
    env.set_state(qpos, qvel)
    _, r, term, _, info = env.step(np.zeros(2))
    assert term and info["out_of_reach"]
    stuck = info["reward_dist"] + info["reward_near"]
    assert info["reward_out_of_reach"] == pytest.approx((ps.MAX_EPISODE_STEPS - 1) * stuck)


# ---- physics ---------------------------------------------------------------------------------
def test_model_constants_and_a_sane_puck():
    env = PusherSlotEnv()
    m = env.model
    tc.assert_euler_control_period(env, ps)
    puck = tc.geom(env, "puck")
    assert m.geom_size[puck, 0] == ps.PUCK_RADIUS and m.body_mass[env._puck] == 0.025
    np.testing.assert_array_equal(m.dof_armature[env._puck_dof], [0.0, 0.0])
    np.testing.assert_array_equal(m.dof_damping[env._puck_dof], [0.5, 0.5])
    np.testing.assert_array_equal(m.dof_frictionloss[env._puck_dof], [0.05, 0.05])
    np.testing.assert_array_equal(m.pair_solref, [[0.01, 1.0]] * 5)


def test_only_the_five_pairs_can_touch_and_links_pass_over():
    env = PusherSlotEnv()
    m = env.model
    assert not (m.geom_contype.any() or m.geom_conaffinity.any())  # no automatic contacts
    assert set(zip(m.pair_geom1.tolist(), m.pair_geom2.tolist(), strict=True)) == pair_ids(env)
    env.reset(seed=0)
    top = env.data.geom_xpos[tc.geom(env, "wall_in"), 2] + 0.01
    for link in ("link0", "link1"):
        g = tc.geom(env, link)
        assert env.data.geom_xpos[g, 2] - m.geom_size[g, 0] > top  # one layer above the wall


def test_random_play_never_crosses_the_wall_outside_the_slot():
    # nothing tunnels: the puck and the fingertip reach the far side only through the slot (or
    # round the far end of the wall's inner segment, beyond the shoulder)
    env = PusherSlotEnv()
    inner_end = -(ps.SLOT_WIDTH / 2 + 2 * ps.WALL_HALF_LENGTH)
    crossed = 0
    for seed in range(12):
        env.reset(seed=seed)
        prev = [wall_frame(env, env.puck()), wall_frame(env, env.fingertip())]
        for a in random_actions(seed):
            _, _, term, _, _ = env.step(a)
            assert contacts(env) <= pair_ids(env)
            now = [wall_frame(env, env.puck()), wall_frame(env, env.fingertip())]
            for (s0, l0), (s1, l1) in zip(prev, now, strict=True):
                if np.sign(s0) != np.sign(s1):
                    crossed += 1
                    l_x = l0 + (l1 - l0) * s0 / (s0 - s1)
                    assert abs(l_x) < ps.SLOT_WIDTH / 2 or l_x < inner_end
            prev = now
            if term:
                break
    assert crossed > 0


@pytest.mark.parametrize("torque", [1.0, -1.0])
def test_a_full_torque_swing_meets_the_wall_and_never_tunnels(torque):
    # the shoulder at full torque swings the straight arm's fingertip into the wall's outer
    # segment; it stops there, slides in along the wall as the elbow gives, crosses only through
    # the slot (or round the inner segment's far end, beyond the shoulder), and by then spins
    # fast enough (metres per second) that the soft contact lets it 15 mm in: never as far as
    # the wall's mid-plane, so never through
    env = PusherSlotEnv()
    env.reset(seed=0)
    m, d = env.model, env.data
    qpos = d.qpos.copy()
    qpos[env._arm_qpos] = (np.arctan2(*env.slot_centre[::-1]) - torque * 0.6, 0.0)
    env.set_state(qpos, np.zeros(m.nv))  # the arm straight, 0.6 rad from the wall
    inner_end = -(ps.SLOT_WIDTH / 2 + 2 * ps.WALL_HALF_LENGTH)
    prev, hits, deepest = wall_frame(env, env.fingertip()), 0, 0.0
    for _ in range(30):
        d.ctrl[:] = (torque, 0.0)
        for _ in range(env.frame_skip):
            mujoco.mj_step(m, d)
            mujoco.mj_kinematics(m, d)
            for c in d.contact[: d.ncon]:
                if c.geom1 == tc.geom(env, "fingertip") and c.geom2 != tc.geom(env, "puck"):
                    hits, deepest = hits + 1, max(deepest, -c.dist)
            now = wall_frame(env, env.fingertip())
            if np.sign(now[0]) != np.sign(prev[0]):
                l_x = prev[1] + (now[1] - prev[1]) * prev[0] / (prev[0] - now[0])
                assert abs(l_x) < ps.SLOT_WIDTH / 2 or l_x < inner_end
            prev = now
    assert hits and deepest < ps.WALL_HALF_THICKNESS + ps.FINGERTIP_RADIUS


def test_under_the_expert_contact_is_shallow_and_the_puck_waits_for_it():
    pen, early, pairs = tc.expert_substeps(
        PusherSlotEnv(), SlotExpert(), range(100, 125), ps.MAX_EPISODE_STEPS, lambda e: e.puck()
    )
    env = PusherSlotEnv()
    assert (tc.geom(env, "fingertip"), tc.geom(env, "puck")) in pairs and pairs <= pair_ids(env)
    assert pen.max() <= 0.002  # measured: 1.4 mm worst on 400 seeds (6,000,000+)
    assert early.max() == 0.0  # Euler: no force without a listed contact


# ---- the expert, and failures that must not count ------------------------------------------
def test_expert_is_stateless_batched_and_in_the_box():
    tc.assert_expert_stateless(PusherSlotEnv(), SlotExpert())


def test_holding_still_or_pushing_straight_at_the_goal_never_succeeds():
    # the push expert, blind to the wall (it reads push's 18 observation components), drives the
    # puck straight at the goal: the wall stops it, as the layout guarantees
    greedy = PushExpert()
    for policy in (lambda obs: np.zeros((len(obs), 2)), lambda obs: greedy.act(obs[:, :18])):
        res = calibration.rollout(SPEC, lambda obs, seeds, p=policy: p(obs), range(20))
        assert not res["success"].any() and (res["first_success"] < 0).all()


def test_expert_succeeds_and_random_does_not_on_fresh_seeds():
    tc.assert_pins(SPEC)


def test_spec_is_tagged_and_calibrated():
    tc.assert_tagged_and_calibrated(SPEC, ("hard", "dense", "contact"), "hilserl/PusherSlot-v0")


@pytest.mark.slow
def test_calibration_meets_the_bounds_and_matches_the_spec():
    tc.assert_calibration_matches(SPEC)
