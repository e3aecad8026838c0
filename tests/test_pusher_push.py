"""pusher_push: the env's contract, its physics, and its expert.

Seed ranges: 7,000,000+ are the expert regression's alone; the others are arbitrary and small.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import TimeLimit

from hilserl.tasks import pusher_push as pp
from hilserl.tasks.arm2link import REACH
from hilserl.tasks.pusher_push import ENV_ID, MAX_EPISODE_STEPS, OBS_DIM, PusherPushEnv
from scripted_expert import PushExpert
from scripted_expert.kinematics import fk, ik
from scripted_expert.push import CONTACT
from tests import taskchecks as tc

EXPERT_SEEDS = range(7_000_000, 7_000_200)
# Measured on EXPERT_SEEDS (mujoco 4.0.1). A change to the MJCF, the env or the expert moves it;
# if intended, re-measure (benchmarks/push_calibration.py reports the held-out figures).
EXPERT_SUCCESS_AT_005 = 1.0
EXPERT_MEAN_FINAL = 0.00213


def make(**kw) -> gym.Env:
    if ENV_ID not in gym.registry:  # the suite registers it; standalone, register it here
        gym.register(ENV_ID, f"{pp.__name__}:PusherPushEnv", max_episode_steps=MAX_EPISODE_STEPS)
    return gym.make(ENV_ID, **kw)


def rollout(policy, seeds, **kw) -> dict:
    """One episode per seed, stepped in lockstep: final distance, out_of_reach, terminated."""
    envs = gym.vector.SyncVectorEnv([lambda: make(**kw)] * len(seeds))
    obs, _ = envs.reset(seed=list(seeds))
    res = {k: np.zeros(len(seeds)) for k in ("distance", "out_of_reach", "terminated")}
    done = np.zeros(len(seeds), bool)
    while not done.all():  # an env that ends early is reset by the vector env; ignore it after
        obs, _, term, trunc, info = envs.step(policy(obs))
        end = (term | trunc) & ~done
        res["distance"][end], res["out_of_reach"][end] = (
            info["distance"][end],
            info["out_of_reach"][end],
        )
        res["terminated"][end] = term[end]
        done |= end
    return res


def random_actions(seed: int, n: int = MAX_EPISODE_STEPS) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 2)).astype(np.float32)


def episode(env, seed: int, actions):
    """Obs, rewards, infos and flags of one episode under a fixed action sequence."""
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info, False, False)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, info, term, trunc))
        if term or trunc:
            break
    return out


def contacts(env) -> list[tuple[int, int, float]]:
    d = env.unwrapped.data
    return [(c.geom1, c.geom2, c.dist) for c in d.contact[: d.ncon]]


def geom(env, name: str) -> int:
    return mujoco.mj_name2id(env.unwrapped.model, mujoco.mjtObj.mjOBJ_GEOM, name)


# ---- the gymnasium contract ------------------------------------------------------------------
# benign: the velocities' unbounded observation bounds; the wrapped env being a wrapper
BENIGN = ("Box observation space m", "different from the unwrapped version")


@pytest.mark.parametrize("wrapped", [False, True], ids=["unwrapped", "time_limited"])
def test_check_env_is_clean(wrapped):
    # made through the registry (so it has a spec and every render mode is tried), small frames
    env = make(render_mode="rgb_array", width=64, height=64)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env if wrapped else env.unwrapped)
    assert isinstance(env, TimeLimit)
    unexpected = [str(w.message) for w in caught if not any(b in str(w.message) for b in BENIGN)]
    assert not unexpected


def test_registered_with_a_100_step_time_limit_not_termination():
    env = make()
    assert gym.spec(ENV_ID).max_episode_steps == MAX_EPISODE_STEPS == 100
    steps = episode(env, 0, np.zeros((200, 2), np.float32))
    assert len(steps) - 1 == MAX_EPISODE_STEPS
    assert steps[-1][4] and not steps[-1][3]  # truncated by TimeLimit, not terminated


def test_observation_layout_matches_the_physics():
    env = PusherPushEnv()
    obs = tc.after_random_play(env)
    expected = tc.push_observation(env)
    assert obs.shape == (OBS_DIM,) and obs.dtype == np.float32
    np.testing.assert_allclose(obs, expected, atol=1e-6)
    assert env.observation_space.contains(obs)
    assert len(pp.OBS_SCALE) == OBS_DIM and min(pp.OBS_SCALE) > 0
    assert np.isfinite(env.observation_space.high[6:8]).all()  # the fingertip is in the reach


def test_same_seed_same_trajectory_and_seeds_vary_the_layout():
    env_a, env_b = PusherPushEnv(), PusherPushEnv()
    actions = random_actions(0)
    a, b = episode(env_a, 11, actions), episode(env_b, 11, actions)
    np.testing.assert_array_equal(np.stack([s[0] for s in a]), np.stack([s[0] for s in b]))
    assert [s[1] for s in a] == [s[1] for s in b]
    layouts = {tuple(np.round(env_a.reset(seed=s)[0][8:14], 6)) for s in range(20)}
    assert len(layouts) == 20


def test_layout_follows_the_spec_and_no_episode_starts_solved():
    env = PusherPushEnv()
    rows = []
    for s in range(500):
        _, info = env.reset(seed=s)
        puck, goal = env.puck(), env.goal()
        t = np.clip(-puck @ (goal - puck) / np.sum((goal - puck) ** 2), 0, 1)
        rows.append((*np.linalg.norm([puck, goal], axis=1), info["distance"]))
        assert np.linalg.norm(puck + t * (goal - puck)) >= pp.LINE_CLEARANCE
        assert not info["is_success"] and env.t == 0
    r_puck, r_goal, dist = np.array(rows).T
    assert r_puck.min() >= pp.PUCK_MIN_RADIUS and r_puck.max() <= pp.PUCK_MAX_RADIUS
    assert r_goal.min() >= pp.GOAL_MIN_RADIUS and r_goal.max() <= pp.GOAL_MAX_RADIUS
    assert dist.min() >= pp.PUSH_MIN_DISTANCE and dist.max() <= pp.PUSH_MAX_DISTANCE
    assert dist.mean() == pytest.approx(0.106, abs=0.005)  # the prototype's mean


def test_bad_settings_and_actions_are_rejected():
    with pytest.raises(ValueError, match="reward_type"):
        PusherPushEnv(reward_type="shaped")
    with pytest.raises(ValueError, match="success_radius"):
        PusherPushEnv(success_radius=0.07)  # pucks would start inside the disc
    env = PusherPushEnv()
    env.reset(seed=0)
    for bad in (np.zeros(3), np.zeros((1, 2)), np.array([np.nan, 0.0])):
        with pytest.raises(ValueError):
            env.step(bad)


# ---- reward and termination ------------------------------------------------------------------
def _terms(info) -> float:
    return sum(v for k, v in info.items() if k.startswith("reward_"))


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_reward_terms_sum_to_the_reward(reward_type):
    env = PusherPushEnv(reward_type=reward_type)
    seen_out = False
    for seed in range(12):  # random play knocks some pucks out of reach
        actions = random_actions(seed)
        for a, (_, r, info, _, _) in zip(actions, episode(env, seed, actions)[1:], strict=False):
            assert r == pytest.approx(_terms(info), abs=1e-12)
            rd, rn = -info["distance"], -0.5 * info["tip_to_puck"]
            rc = -0.1 * float(np.sum(a.astype(np.float64) ** 2))
            assert info["dense_reward"] == pytest.approx(rd + rn + rc)
            assert info["progress_cost"] == pytest.approx(-(rd + rn))
            if reward_type == "sparse":
                assert r == float(info["is_success"])
                assert set(k for k in info if k.startswith("reward_")) == {
                    "reward_success",
                    "reward_out_of_reach",
                }
            else:
                assert (info["reward_dist"], info["reward_near"]) == pytest.approx((rd, rn))
                assert info["reward_ctrl"] == pytest.approx(rc)
            seen_out |= info["out_of_reach"]
    assert seen_out


def test_reset_info_has_the_step_metrics():
    env = PusherPushEnv()
    _, info = env.reset(seed=5)
    assert set(info) == {"distance", "is_success", "tip_to_puck", "progress_cost"}
    assert info["distance"] == pytest.approx(np.linalg.norm(env.puck() - env.goal()))
    assert info["progress_cost"] == pytest.approx(info["distance"] + 0.5 * info["tip_to_puck"])


def test_sparse_and_terminate_on_success_ends_on_the_first_success():
    env = PusherPushEnv(reward_type="sparse", terminate_on_success=True)
    expert = PushExpert()
    obs, _ = env.reset(seed=21)
    for _ in range(MAX_EPISODE_STEPS):
        obs, r, term, _, info = env.step(expert.act(obs))
        assert term == info["is_success"] and r == float(term)
        if term:
            break
    assert term and info["distance"] < env.success_radius and not info["out_of_reach"]


def _knock_away(env, seed: int, steps_first: int = 10):
    """Advance ``steps_first`` steps, then fling the puck outward from near the rim."""
    env.reset(seed=seed)
    for _ in range(steps_first):
        env.step(np.zeros(2))
    out = env.puck() / np.linalg.norm(env.puck())
    qpos, qvel = env.data.qpos.copy(), env.data.qvel.copy()
    qpos[env._puck_qpos], qvel[env._puck_dof] = 0.19 * out, 1.0 * out  # glides ~3.8 cm
    env.set_state(qpos, qvel)
    for _ in range(MAX_EPISODE_STEPS - steps_first):
        _, r, term, _, info = env.step(np.zeros(2))
        if term:
            return r, info
    raise AssertionError("the puck never left the reach")


def test_out_of_reach_terminates_with_the_return_of_staying_stuck():
    env = PusherPushEnv()
    r, info = _knock_away(env, seed=2)
    assert info["out_of_reach"] and np.linalg.norm(env.puck()) > pp.OUT_OF_REACH_RADIUS
    stuck = info["reward_dist"] + info["reward_near"]
    remaining = MAX_EPISODE_STEPS - env.t
    assert 0 < remaining < MAX_EPISODE_STEPS - 10
    assert info["reward_out_of_reach"] == pytest.approx(remaining * stuck)
    # the terminating step costs what the rest of the episode would have, stuck there
    assert r == pytest.approx((remaining + 1) * stuck + info["reward_ctrl"])
    sparse = PusherPushEnv(reward_type="sparse")
    r, info = _knock_away(sparse, seed=2)
    assert info["out_of_reach"] and r == 0.0 and info["reward_out_of_reach"] == 0.0
    env.reset(seed=3)
    assert env.t == 0


def test_a_puck_resting_in_the_success_disc_is_never_out_of_reach():
    env = PusherPushEnv()
    env.reset(seed=0)
    env.data.mocap_pos[env._mocap, :2] = (pp.GOAL_MAX_RADIUS, 0.0)
    qpos = env.data.qpos.copy()
    qpos[env._puck_qpos] = (pp.OUT_OF_REACH_RADIUS + 0.01, 0.0)
    env.set_state(qpos, np.zeros_like(qpos))
    _, _, term, _, info = env.step(np.zeros(2))
    assert info["is_success"] and not info["out_of_reach"] and not term


# ---- physics ---------------------------------------------------------------------------------
def test_model_constants_and_a_sane_puck():
    env = PusherPushEnv()
    m = env.model
    assert m.opt.timestep == pp.TIMESTEP and env.frame_skip == pp.FRAME_SKIP
    assert env.dt == pytest.approx(pp.CONTROL_DT) and env.dt == pytest.approx(0.02)
    puck = geom(env, "puck")
    assert m.geom_size[puck, 0] == pp.PUCK_RADIUS and 2 * m.geom_size[puck, 1] == 0.02
    assert m.geom_size[geom(env, "fingertip"), 0] == pp.FINGERTIP_RADIUS
    assert m.body_mass[env._puck] == pytest.approx(0.025)
    np.testing.assert_array_equal(m.dof_armature[env._puck_dof], [0.0, 0.0])
    np.testing.assert_array_equal(m.dof_damping[env._puck_dof], [0.5, 0.5])
    np.testing.assert_array_equal(m.dof_frictionloss[env._puck_dof], [0.05, 0.05])
    # the puck's own inertia is its 25 g, not the arm's file-wide armature of 1
    env.reset(seed=0)
    for dof in env._puck_dof:  # column ``dof`` of the joint-space inertia matrix
        unit, column = np.zeros(m.nv), np.zeros(m.nv)
        unit[dof] = 1.0
        mujoco.mj_mulM(m, env.data, column, unit)
        np.testing.assert_allclose(column, 0.025 * unit)
    np.testing.assert_array_equal(m.pair_solref, [[0.01, 1.0]])


def test_only_the_fingertip_puck_pair_can_touch_and_links_pass_over():
    env = PusherPushEnv()
    m = env.model
    assert not (m.geom_contype.any() or m.geom_conaffinity.any())  # no automatic contacts
    assert m.npair == 1
    assert {int(m.pair_geom1[0]), int(m.pair_geom2[0])} == {
        geom(env, "fingertip"),
        geom(env, "puck"),
    }
    env.reset(seed=0)
    puck_top = env.data.geom_xpos[geom(env, "puck"), 2] + m.geom_size[geom(env, "puck"), 1]
    for link in ("link0", "link1"):
        g = geom(env, link)
        assert env.data.geom_xpos[g, 2] - m.geom_size[g, 0] > puck_top  # one layer above
    tip_z = env.data.site_xpos[env._tip, 2]
    assert tip_z == pytest.approx(env.data.xpos[env._puck, 2])  # at the puck's mid-height


def test_the_puck_collides_and_really_moves():
    # Gymnasium #950: an object so light that the arm passed through it. Under the expert the
    # puck is pushed a long way and the fingertip never gets far inside it ...
    env = PusherPushEnv()
    expert = PushExpert()
    obs, _ = env.reset(seed=4)
    start, closest = env.puck(), np.inf
    for _ in range(MAX_EPISODE_STEPS):
        obs, *_ = env.step(expert.act(obs))
        closest = min(closest, env.tip_to_puck())
    assert np.linalg.norm(env.puck() - start) > 0.05
    assert closest > CONTACT - 0.003
    # ... and a full-torque swing (the fingertip at 2-6 m/s) strikes it away, never through it
    for bearing in (0.3, 2.5):
        env.reset(seed=0)
        qpos = np.zeros(env.model.nq)
        qpos[env._puck_qpos] = 0.19 * np.cos(bearing), 0.19 * np.sin(bearing)
        env.set_state(qpos, np.zeros(env.model.nv))
        closest = np.inf
        for _ in range(40):
            env.step(np.array([1.0, 0.0]))
            closest = min(closest, env.tip_to_puck())
        assert np.linalg.norm(env.puck()) > 0.3 and closest > CONTACT / 2


def test_progress_cost_falls_through_the_approach_while_distance_is_flat():
    # why the intervener gets progress_cost: before the first touch the graded distance does
    # not move at all, even under the expert (for 20-40 steps)
    tc.assert_progress_falls_while_distance_is_flat(PusherPushEnv(), PushExpert(), range(40, 50))


def _expert_substeps(seeds):
    """Per episode: max penetration, puck travel before the first contact, and contact pairs."""
    env = PusherPushEnv()
    m, d, expert = env.model, env.data, PushExpert()
    pen, early, pairs = [], [], set()
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        start, touched, deepest, moved = env.puck(), False, 0.0, 0.0
        for _ in range(MAX_EPISODE_STEPS):
            d.ctrl[:] = expert.act(obs)
            for _ in range(env.frame_skip):  # the env's step, one physics step at a time
                mujoco.mj_step(m, d)
                for g1, g2, dist in contacts(env):
                    pairs.add((g1, g2))
                    deepest, touched = max(deepest, -dist), True
                if not touched:
                    moved = max(moved, float(np.linalg.norm(d.qpos[env._puck_qpos] - start)))
            mujoco.mj_kinematics(m, d)
            obs = env._get_obs()
        pen.append(deepest)
        early.append(moved)
    return np.array(pen), np.array(early), pairs


def test_under_the_expert_contact_is_shallow_and_the_puck_waits_for_it():
    pen, early, pairs = _expert_substeps(range(100, 130))
    env = PusherPushEnv()
    assert pairs == {(geom(env, "fingertip"), geom(env, "puck"))}
    assert pen.max() <= 0.002  # measured: 1.0 mm worst on 400 seeds
    assert (pen > 0).all()  # every episode pushed
    assert early.max() == 0.0


def test_random_play_never_touches_anything_but_the_puck():
    env = PusherPushEnv()
    tip, puck = geom(env, "fingertip"), geom(env, "puck")
    for seed in range(10):
        env.reset(seed=seed)
        for a in random_actions(seed):
            _, _, term, _, _ = env.step(a)
            assert all({g1, g2} == {tip, puck} for g1, g2, _ in contacts(env))
            if term:
                break


@pytest.mark.parametrize("speed, glide", [(0.1, 0.002), (0.5, 0.016), (1.0, 0.038)])
def test_a_released_puck_glides_as_the_spec_measured(speed, glide):
    travel, left = tc.glide(PusherPushEnv(), speed)  # 0.5 s, arm parked far away
    assert travel == pytest.approx(glide, abs=0.001) and left < 1e-6


# ---- the expert ------------------------------------------------------------------------------
def test_ik_inverts_forward_kinematics():
    rng = np.random.default_rng(0)
    r = np.sqrt(rng.uniform(0.02**2, REACH**2 - 1e-6, 500))
    phi = rng.uniform(-np.pi, np.pi, 500)
    targets = np.stack([r * np.cos(phi), r * np.sin(phi)], -1)
    np.testing.assert_allclose(fk(ik(targets)), targets, atol=1e-9)


def test_expert_is_stateless_batched_and_in_the_box():
    env, expert = PusherPushEnv(), PushExpert()
    obs = np.stack([env.reset(seed=s)[0] for s in range(16)])
    a = expert.act(obs)
    assert a.shape == (16, 2) and a.dtype == np.float32 and (np.abs(a) <= 1).all()
    np.testing.assert_array_equal(a[5], expert.act(obs[5]))
    np.testing.assert_array_equal(a, PushExpert().act(obs))


def test_expert_regression_on_its_own_200_seeds():
    res = rollout(PushExpert().act, EXPERT_SEEDS)
    success = (res["distance"] < pp.SUCCESS_RADIUS).mean()
    assert success >= 0.98
    assert success == pytest.approx(EXPERT_SUCCESS_AT_005, abs=0.011)
    assert res["distance"].mean() == pytest.approx(EXPERT_MEAN_FINAL, rel=0.1)
    assert not res["out_of_reach"].any()


def test_uniform_random_rarely_succeeds():
    rng = np.random.default_rng(0)
    res = rollout(lambda obs: rng.uniform(-1, 1, (len(obs), 2)), range(8_000_000, 8_000_200))
    assert (res["distance"] < pp.SUCCESS_RADIUS).mean() <= 0.06
    assert 0.05 < res["out_of_reach"].mean() < 0.25  # the prototype: 11-14 %
    assert res["terminated"][res["out_of_reach"] > 0].all()  # ended as failures, not time-outs
