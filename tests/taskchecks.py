"""Checks every contact task's tests share, written once; each task's test file calls them with
its own spec, env, expert, seeds and bounds (so each file still holds its task's tests)."""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import TimeLimit

from hilserl.tasks import calibration

# benign: the velocities' unbounded observation bounds; the wrapped env being a wrapper
BENIGN = ("Box observation space m", "different from the unwrapped version")
PIN_SEEDS = range(7_000_000, 7_000_050)  # the fast expert/random pins' own seeds
RANDOM_SEEDS = range(7_100_000, 7_100_100)
CALIBRATED = ("expert_success", "random_success", "bc60_success", "random_final", "expert_final")


def geom(env, name: str) -> int:
    return mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_GEOM, name)


def success_rate(spec, policy, seeds) -> float:
    return float(calibration.rollout(spec, policy, seeds)["success"].mean())


def check_env_clean(spec, wrapped: bool, horizon: int) -> None:
    """gymnasium's env checker passes without warnings beyond the benign ones, and the env
    carries its time limit."""
    env = spec.make_env(render_mode="rgb_array", width=64, height=64)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env if wrapped else env.unwrapped)
    assert isinstance(env, TimeLimit) and env.spec.max_episode_steps == horizon
    unexpected = [str(w.message) for w in caught if not any(b in str(w.message) for b in BENIGN)]
    assert not unexpected


def expert_substeps(env, expert, seeds, horizon: int, where, before_physics=None):
    """Per episode under the expert, one physics step at a time: the deepest penetration, how far
    the object (``where(env)``: its coordinates) moved before its first contact, and every
    contact pair seen. ``before_physics(env)`` runs first in each step, as the env's own does."""
    m, d = env.model, env.data
    pen, early, pairs = [], [], set()
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        start, touched, deepest, moved = np.array(where(env)), False, 0.0, 0.0
        for _ in range(horizon):
            d.ctrl[:] = expert.act(obs)
            if before_physics is not None:
                before_physics(env)
            for _ in range(env.frame_skip):
                mujoco.mj_step(m, d)
                for c in d.contact[: d.ncon]:
                    pairs.add((c.geom1, c.geom2))
                    deepest, touched = max(deepest, -c.dist), True
                if not touched:
                    moved = max(moved, float(np.linalg.norm(np.array(where(env)) - start)))
            mujoco.mj_kinematics(m, d)
            obs = env._get_obs()
        pen.append(deepest)
        early.append(moved)
    return np.array(pen), np.array(early), pairs


def assert_pins(spec) -> None:
    """Fast versions of the calibration's pins (400 seeds there): expert >= 0.98, random <= 0.05."""
    assert success_rate(spec, calibration.expert_policy(spec), PIN_SEEDS) >= 0.98
    assert success_rate(spec, calibration.random_policy(2), RANDOM_SEEDS) <= 0.05


def assert_tagged_and_calibrated(spec, tags: tuple, env_id: str) -> None:
    assert spec.tags == tags and spec.env_id == env_id
    assert all(k in spec.calibration for k in CALIBRATED)
    assert all(calibration.within_bounds(spec.calibration).values())
    assert spec.calibration["expert_final"] < spec.threshold < spec.calibration["random_final"]


def assert_calibration_matches(spec) -> None:
    """The calibration measured anew (400 seeds, the clone of 60 episodes) meets the suite's
    bounds and gives the spec's figures."""
    fig = calibration.measure(spec, 400, bc=True)
    assert all(calibration.within_bounds(fig).values()), fig
    for key, value in spec.calibration.items():
        assert fig[key] == pytest.approx(value, abs=1e-4), key


def assert_expert_stateless(env, expert) -> None:
    """The expert maps observations to actions, batched or one at a time, inside the box."""
    obs = np.stack([env.reset(seed=s)[0] for s in range(16)])
    a = expert.act(obs)
    assert a.shape == (16, 2) and a.dtype == np.float32 and (np.abs(a) <= 1).all()
    np.testing.assert_array_equal(a[5], expert.act(obs[5]))


def assert_progress_falls_while_distance_is_flat(env, expert, seeds) -> None:
    """Why the intervener gets progress_cost: before the first touch the graded distance does not
    move at all, even under the expert, while the progress cost falls."""
    for seed in seeds:
        obs, first = env.reset(seed=seed)
        last, flat = first, 0
        while True:
            obs, _, _, _, info = env.step(expert.act(obs))
            if info["distance"] != first["distance"]:
                break
            last, flat = info, flat + 1
        assert flat >= 5 and last["progress_cost"] < first["progress_cost"] - 0.02


def assert_never_succeeds(spec, policies, seeds=range(20)) -> dict:
    """Known-failing policies (``act(obs) -> actions``): no episode is reported a success."""
    for policy in policies:
        res = calibration.rollout(spec, lambda obs, s, p=policy: p(obs), seeds)
        assert not res["success"].any() and (res["first_success"] < 0).all()
    return res


def assert_bad_actions_refused(env) -> None:
    """A wrong-shape or non-finite action is refused, not silently clipped or stepped."""
    env.reset(seed=0)
    for bad in (np.zeros(3), np.array([np.nan, 0.0])):
        with pytest.raises(ValueError):
            env.step(bad)


def reward_steps(env, seeds, steps: int, actions):
    """(action, reward, info) of random play, after checking the reward is the sum of its
    ``reward_*`` terms on every step."""
    for seed in seeds:
        env.reset(seed=seed)
        for a in actions(seed, steps):
            _, r, term, _, info = env.step(a)
            terms = {k: v for k, v in info.items() if k.startswith("reward_")}
            assert r == pytest.approx(sum(terms.values()), abs=1e-12)
            yield a, r, term, info
            if term:
                break


def glide(env, speed: float) -> tuple[float, float]:
    """A puck released at ``speed`` along x with the arm parked: (how far it glides in 0.5 s,
    its speed then)."""
    env.reset(seed=0)
    qpos, qvel = env.data.qpos.copy(), np.zeros(env.model.nv)
    qpos[env._puck_qpos], qvel[env._puck_dof] = (0.1, -0.1), (speed, 0.0)
    env.set_state(qpos, qvel)
    for _ in range(25):
        env.step(np.zeros(2))
    return float(env.puck()[0] - 0.1), float(np.linalg.norm(env.puck_velocity()))


def after_random_play(env, seed: int = 3, steps: int = 20):
    """The observation after ``steps`` random actions from ``reset(seed)``."""
    obs, _ = env.reset(seed=seed)
    for a in np.random.default_rng(seed).uniform(-1, 1, (steps, 2)):
        obs, *_ = env.step(a)
    return obs


def assert_euler_control_period(env, module) -> None:
    """The task's integrator step and frame skip, as its module says: a 0.02 s control period
    under Euler (no force acts inside a step without a listed contact)."""
    m = env.model
    assert m.opt.timestep == module.TIMESTEP and env.frame_skip == module.FRAME_SKIP
    assert env.dt == pytest.approx(0.02) and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER


def push_observation(env) -> np.ndarray:
    """Push's 18 observation components, read from the physics (the slot's 22 begin with them)."""
    q, tip, puck, goal = env.arm_q(), env.fingertip(), env.puck(), env.goal()
    parts = [np.cos(q), np.sin(q), env.arm_qvel(), tip, puck, env.puck_velocity(), goal]
    return np.concatenate([*parts, puck - tip, goal - puck])
