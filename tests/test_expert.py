"""The analytic-IK expert: IK accuracy, it solves the task, and its return is pinned."""

import gymnasium as gym
import numpy as np
import pytest

import hilserl  # noqa: F401
from hilserl.tasks.arm2link import LINK1, LINK2
from hilserl.tasks.pusher_reach import ENV_ID
from scripted_expert import ScriptedExpert, ik, joint_angles


def fk(q):
    return np.stack(
        [
            LINK1 * np.cos(q[..., 0]) + LINK2 * np.cos(q[..., 0] + q[..., 1]),
            LINK1 * np.sin(q[..., 0]) + LINK2 * np.sin(q[..., 0] + q[..., 1]),
        ],
        -1,
    )


def test_ik_reaches_random_targets_with_a_fixed_elbow_branch():
    rng = np.random.default_rng(0)
    r = np.sqrt(rng.uniform(0.02**2, 0.2**2, 1000))
    phi = rng.uniform(-np.pi, np.pi, 1000)
    targets = np.stack([r * np.cos(phi), r * np.sin(phi)], -1)
    q = ik(targets)
    assert np.abs(fk(q) - targets).max() < 1e-9
    assert (q[:, 1] >= 0).all()  # the branch never flips
    q_down = ik(targets, elbow=-1)
    assert np.abs(fk(q_down) - targets).max() < 1e-9 and (q_down[:, 1] <= 0).all()


def test_joint_angles_from_observation():
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=4)
    assert joint_angles(obs) == pytest.approx(env.unwrapped.data.qpos, abs=1e-6)


def run_expert(seeds, **env_kw):
    env = gym.make(ENV_ID, **env_kw)
    expert = ScriptedExpert()
    finals, returns = [], []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        ret, done = 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(expert.act(obs))
            ret += r
            done = term or trunc
        finals.append(info["distance"])
        returns.append(ret)
    return np.array(finals), np.array(returns)


def test_expert_solves_every_one_of_200_seeds():
    finals, _ = run_expert(range(20_000, 20_200))
    assert finals.max() < 0.01


def test_expert_solves_from_random_starts_far_from_home():
    # starts anywhere on the shoulder circle, elbow anywhere in range: IK + PD still converge
    finals, _ = run_expert(range(30), init_qpos_noise=2.9)
    assert finals.max() < 0.01


def test_expert_actions_are_in_the_box_and_batch_like_single():
    env = gym.make(ENV_ID)
    expert = ScriptedExpert()
    obs = np.stack([env.reset(seed=s)[0] for s in range(16)])
    a = expert.act(obs)
    assert a.shape == (16, 2) and a.dtype == np.float32
    assert (np.abs(a) <= 1).all()
    assert np.array_equal(a[3], expert.act(obs[3]))


# Pinned on seeds 0..19. A change to the MJCF, the env's reward or the expert moves this figure;
# if the change is intended, re-measure with `hilserl baseline --policy expert` and update.
EXPERT_MEAN_RETURN_SEEDS_0_19 = -2.27226


def test_expert_return_regression():
    _, returns = run_expert(range(20))
    assert returns.mean() == pytest.approx(EXPERT_MEAN_RETURN_SEEDS_0_19, abs=1e-4)
