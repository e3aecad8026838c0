"""pusher_reach: the 2-link arm must bring its fingertip to a target.

A gymnasium ``MujocoEnv`` over ``assets/pusher_reach.xml`` (which includes the shared arm).
Physics queries (fingertip and target positions, their distance) are kept apart from the task
(reset, observe, reward), in the manner of dm_control's reacher.

Observation (float32, 10): ``cos q0, cos q1, sin q0, sin q1, target_x, target_y, qvel0, qvel1,
fingertip_x - target_x, fingertip_y - target_y``.

Action (float32, 2): shoulder and elbow motor commands in [-1, 1] (gear 200).

Reward: ``reward_dist + reward_ctrl`` with ``reward_dist = -distance`` and
``reward_ctrl = -ctrl_cost_weight * |a|^2``; both terms are in ``info`` and sum to the reward.

Control period: ``timestep * frame_skip = 0.01 s * 2 = 0.02 s`` (50 Hz). The task has no
terminal state: ``terminated`` is always False, and gymnasium's ``TimeLimit`` (registered with
``max_episode_steps = 50``, 1 s) truncates, so learners must bootstrap through the time-out.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from gymnasium import spaces

from hilserl.tasks.arm2link import REACH, Arm2LinkEnv, resolve_model
from hilserl.tasks.spec import Budgets, TaskSpec

ENV_ID = "hilserl/PusherReach-v0"
TIMESTEP = 0.01  # MuJoCo integrator step (s), from the MJCF
FRAME_SKIP = 2  # physics steps per control step
CONTROL_DT = TIMESTEP * FRAME_SKIP  # 0.02 s
MAX_EPISODE_STEPS = 50
SUCCESS_RADIUS = 0.05
THRESHOLD = 0.10  # the reference chapter's samples-to-threshold line (m)
CTRL_COST_WEIGHT = 0.1  # as Gymnasium's Reacher
TARGET_MIN_RADIUS = 0.02  # closest target to the shoulder that the elbow limit allows reaching
TARGET_MAX_RADIUS = 0.20  # inside the 0.21 m reach, as Reacher
# Typical magnitude of each observation component; the networks divide by it. Joint velocities
# reach +-15 rad/s while target and offsets are ~0.1 m, and unscaled they swamp the first layer:
# behaviour cloning on 60 expert episodes ended at 0.07-0.10 m without it and 0.01-0.06 m with it
# (seeds 0-2, 5,000 steps). A fixed constant, not data statistics, so both arms see the same.
OBS_SCALE = (1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 4.0, 4.0, 0.1, 0.1)
_DIAMETER = 2 * REACH  # bound on any fingertip-to-target component


def _observation_space() -> spaces.Box:
    inf = np.inf
    r, d = TARGET_MAX_RADIUS, _DIAMETER
    low = np.array([-1, -1, -1, -1, -r, -r, -inf, -inf, -d, -d], dtype=np.float32)
    return spaces.Box(low=low, high=-low, dtype=np.float32)


class PusherReachEnv(Arm2LinkEnv):
    """The pusher_reach task. Every setting is a keyword argument."""

    def __init__(
        self, model_path: str | os.PathLike | None = None, success_radius: float = SUCCESS_RADIUS,
        ctrl_cost_weight: float = CTRL_COST_WEIGHT, target_min_radius: float = TARGET_MIN_RADIUS,
        target_max_radius: float = TARGET_MAX_RADIUS, init_qpos_noise: float = 0.1,
        init_qvel_noise: float = 0.005, render_mode: str | None = None, width: int = 480,
        height: int = 480, camera_name: str = "top",
    ):  # fmt: skip
        if success_radius <= 0:
            raise ValueError(f"success_radius must be > 0, got {success_radius}")
        if not 0 <= target_min_radius < target_max_radius <= REACH:
            raise ValueError("need 0 <= target_min_radius < target_max_radius <= reach (0.21 m)")
        path = resolve_model(model_path, "pusher_reach.xml")
        self.success_radius = float(success_radius)
        self.ctrl_cost_weight = float(ctrl_cost_weight)
        self.target_min_radius = float(target_min_radius)
        self.target_max_radius = float(target_max_radius)
        self.init_qpos_noise = float(init_qpos_noise)
        self.init_qvel_noise = float(init_qvel_noise)
        render = {"render_mode": render_mode, "width": width, "height": height}
        self._init_mujoco(path, FRAME_SKIP, _observation_space(), camera_name=camera_name, **render)
        m = self.model
        target_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "target")
        if target_body < 0 or m.nq != 2:
            raise ValueError(f"{path} is not a pusher_reach model (needs 2 hinges and a target)")
        self._mocap = int(m.body_mocapid[target_body])
        zone = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "success_zone")
        if zone >= 0:
            m.geom_size[zone, 0] = self.success_radius

    # ---- physics queries -------------------------------------------------------------------
    def target(self) -> np.ndarray:
        return self.data.mocap_pos[self._mocap, :2].copy()

    def distance(self) -> float:
        return float(np.linalg.norm(self.fingertip() - self.target()))

    # ---- task ------------------------------------------------------------------------------
    def reset_model(self) -> np.ndarray:
        rng = self.np_random
        # uniform over the annulus' area: r = sqrt(U(r_min^2, r_max^2))
        r = np.sqrt(rng.uniform(self.target_min_radius**2, self.target_max_radius**2))
        phi = rng.uniform(-np.pi, np.pi)
        self.data.mocap_pos[self._mocap, :2] = r * np.cos(phi), r * np.sin(phi)
        qpos = self.init_qpos + rng.uniform(-self.init_qpos_noise, self.init_qpos_noise, 2)
        qvel = self.init_qvel + rng.uniform(-self.init_qvel_noise, self.init_qvel_noise, 2)
        self.set_state(qpos, qvel)
        return self._get_obs()

    def _get_obs(self) -> np.ndarray:
        q, qd = self.data.qpos, self.data.qvel
        target = self.target()
        return np.concatenate([np.cos(q), np.sin(q), target, qd, self.fingertip() - target]).astype(
            np.float32
        )

    def _get_reset_info(self) -> dict:
        d = self.distance()
        return {"distance": d, "is_success": d < self.success_radius}

    def step(self, action):
        a = self.check_action(action)
        self.do_simulation(a, self.frame_skip)
        d = self.distance()
        reward_dist = -d
        reward_ctrl = -self.ctrl_cost_weight * float(a @ a)
        info = {
            "reward_dist": reward_dist,
            "reward_ctrl": reward_ctrl,
            "distance": d,
            "is_success": d < self.success_radius,
        }
        return self._get_obs(), reward_dist + reward_ctrl, False, False, info


SPEC = TaskSpec(
    name="pusher_reach",
    env_id=ENV_ID,
    entry_point="hilserl.tasks.pusher_reach:PusherReachEnv",
    max_episode_steps=MAX_EPISODE_STEPS,
    expert="scripted_expert.reach:ReachExpert",
    threshold=THRESHOLD,
    success_radius=SUCCESS_RADIUS,
    metric="distance",
    progress="distance",
    obs_scale=OBS_SCALE,
    # the reference chapter's experiment: 5,000 HIL-SERL steps against 10,000 from scratch
    budgets=Budgets(hil_steps=5_000, scratch_steps=10_000, eval_interval=1_000),
    # chosen from the measured ablation (benchmarks/ablation.py, README)
    recommended={"utd": 4, "actor_objective": "sac_bc"},
    # `hilserl baseline --env pusher_reach --policy random|expert --episodes 500` (tested)
    calibration={"random_final": 0.1753, "expert_final": 3.0e-08},
    description="fingertip to a target; saturated: the prior alone clears the threshold",
    tags=("easy", "dense"),
)
