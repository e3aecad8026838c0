"""pusher_reach: a planar 2-link arm that must bring its fingertip to a target.

A gymnasium ``MujocoEnv`` over ``assets/pusher_reach.xml``. Physics queries (fingertip and target
positions, their distance) are kept apart from the task (reset, observe, reward), in the manner of
dm_control's reacher.

Observation (float32, 10): ``cos q0, cos q1, sin q0, sin q1, target_x, target_y, qvel0, qvel1,
fingertip_x - target_x, fingertip_y - target_y``.

Action (float32, 2): shoulder and elbow motor commands in [-1, 1] (gear 200).

Reward: ``reward_dist + reward_ctrl`` with ``reward_dist = -distance`` and
``reward_ctrl = -ctrl_cost_weight * |a|^2``; both terms are in ``info`` and sum to the reward.

Control period: ``timestep * frame_skip = 0.01 s * 2 = 0.02 s`` (50 Hz); an episode is
``episode_steps = 50`` control steps (1 s) and ends by **truncation**: the task has no terminal
state, so ``terminated`` is always False and learners must bootstrap through the time-out.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.envs.mujoco.mujoco_env import MujocoEnv

ENV_ID = "hilserl/PusherReach-v0"

# Geometry of assets/pusher_reach.xml; tests check these against the compiled model.
LINK1 = 0.10  # shoulder -> elbow (m)
LINK2 = 0.11  # elbow -> fingertip (m)
ELBOW_LIMIT = 3.0  # |q1| bound of the elbow hinge (rad)

TIMESTEP = 0.01  # MuJoCo integrator step (s), from the MJCF
FRAME_SKIP = 2  # physics steps per control step
CONTROL_DT = TIMESTEP * FRAME_SKIP  # 0.02 s
EPISODE_STEPS = 50
SUCCESS_RADIUS = 0.05
CTRL_COST_WEIGHT = 0.1  # as Gymnasium's Reacher
TARGET_MIN_RADIUS = 0.02  # closest target to the shoulder that the elbow limit allows reaching
TARGET_MAX_RADIUS = 0.20  # inside the 0.21 m reach, as Reacher

OBS_DIM = 10
ACT_DIM = 2
# Typical magnitude of each observation component; the networks divide by it. Joint velocities
# reach +-15 rad/s while target and offsets are ~0.1 m, and unscaled they swamp the first layer:
# behaviour cloning on 60 expert episodes ended at 0.07-0.10 m without it and 0.01-0.06 m with it
# (seeds 0-2, 5,000 steps). A fixed constant, not data statistics, so both arms see the same.
OBS_SCALE = (1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 4.0, 4.0, 0.1, 0.1)
_DIAMETER = 2 * (LINK1 + LINK2)  # bound on any fingertip-to-target component


def asset_path(name: str = "pusher_reach.xml") -> Path:
    """Locate an MJCF asset in a source checkout (``<repo>/assets``) or an installed wheel
    (``hilserl/assets``, where the build copies it)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "assets" / name, here.parent / "assets" / name):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"asset {name!r} not found next to the hilserl package")


def _observation_space() -> spaces.Box:
    inf = np.inf
    r, d = TARGET_MAX_RADIUS, _DIAMETER
    low = np.array([-1, -1, -1, -1, -r, -r, -inf, -inf, -d, -d], dtype=np.float32)
    return spaces.Box(low=low, high=-low, dtype=np.float32)


class PusherReachEnv(MujocoEnv):
    """The pusher_reach task. Every setting is a keyword argument."""

    # offscreen modes only: the suite is headless-first (check_env renders every listed mode)
    metadata = {"render_modes": ["rgb_array", "depth_array"], "render_fps": 50}

    def __init__(
        self,
        model_path: str | os.PathLike | None = None,
        episode_steps: int = EPISODE_STEPS,
        success_radius: float = SUCCESS_RADIUS,
        ctrl_cost_weight: float = CTRL_COST_WEIGHT,
        target_min_radius: float = TARGET_MIN_RADIUS,
        target_max_radius: float = TARGET_MAX_RADIUS,
        init_qpos_noise: float = 0.1,
        init_qvel_noise: float = 0.005,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera_name: str = "top",
    ):
        if episode_steps < 1:
            raise ValueError(f"episode_steps must be >= 1, got {episode_steps}")
        if success_radius <= 0:
            raise ValueError(f"success_radius must be > 0, got {success_radius}")
        if not 0 <= target_min_radius < target_max_radius <= LINK1 + LINK2:
            raise ValueError("need 0 <= target_min_radius < target_max_radius <= reach (0.21 m)")
        path = Path(model_path) if model_path is not None else asset_path()
        if not path.is_file():
            raise FileNotFoundError(f"MJCF model not found: {path}")
        self.episode_steps = int(episode_steps)
        self.success_radius = float(success_radius)
        self.ctrl_cost_weight = float(ctrl_cost_weight)
        self.target_min_radius = float(target_min_radius)
        self.target_max_radius = float(target_max_radius)
        self.init_qpos_noise = float(init_qpos_noise)
        self.init_qvel_noise = float(init_qvel_noise)
        MujocoEnv.__init__(
            self,
            str(path.resolve()),
            FRAME_SKIP,
            observation_space=_observation_space(),
            render_mode=render_mode,
            width=width,
            height=height,
            camera_name=camera_name,
        )
        # ids looked up by name once
        m = self.model
        self._tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "fingertip")
        self._target_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "target")
        target_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "target")
        if min(self._tip, self._target_site, target_body) < 0 or m.nu != ACT_DIM or m.nq != 2:
            raise ValueError(
                f"{path} is not a pusher_reach model (needs 2 hinges, 2 motors, sites)"
            )
        self._mocap = int(m.body_mocapid[target_body])
        zone = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "success_zone")
        if zone >= 0:
            m.geom_size[zone, 0] = self.success_radius
        self._t = 0

    def _step_mujoco_simulation(self, ctrl, n_frames):
        self.data.ctrl[:] = ctrl
        mujoco.mj_step(self.model, self.data, nstep=n_frames)
        # mj_step leaves positions-derived quantities one substep stale; refresh the kinematics
        # so the fingertip (observation, reward, info) matches the qpos it is reported with
        mujoco.mj_kinematics(self.model, self.data)

    # ---- physics queries -------------------------------------------------------------------
    def fingertip(self) -> np.ndarray:
        return self.data.site_xpos[self._tip, :2].copy()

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
        self._t = 0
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
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (ACT_DIM,):
            raise ValueError(f"action must have shape ({ACT_DIM},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        # the motors clamp to ctrlrange anyway; clipping here keeps the control cost bounded too
        a = np.clip(a, -1.0, 1.0)
        self.do_simulation(a, self.frame_skip)
        self._t += 1
        d = self.distance()
        reward_dist = -d
        reward_ctrl = -self.ctrl_cost_weight * float(a @ a)
        info = {
            "reward_dist": reward_dist,
            "reward_ctrl": reward_ctrl,
            "distance": d,
            "is_success": d < self.success_radius,
        }
        truncated = self._t >= self.episode_steps
        return self._get_obs(), reward_dist + reward_ctrl, False, truncated, info
