"""The planar 2-link arm every suite task is built on: its geometry, asset lookup, and a base
``MujocoEnv`` with the physics queries the tasks share (fingertip, joint state, action checks).

The arm's MJCF is written once, in ``assets/common/arm2link.xml``, and ``<include>``d by each
task's model; the constants below are checked against the compiled models by the tests.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
from gymnasium.envs.mujoco.mujoco_env import MujocoEnv

LINK1 = 0.10  # shoulder -> elbow (m)
LINK2 = 0.11  # elbow -> fingertip (m)
REACH = LINK1 + LINK2
ELBOW_LIMIT = 3.0  # |q1| bound of the elbow hinge (rad)
ACT_DIM = 2  # shoulder and elbow motors, ctrlrange [-1, 1], gear 200


def asset_path(name: str) -> Path:
    """Locate an MJCF asset in a source checkout (``<repo>/assets``) or an installed wheel
    (``hilserl/assets``, where the build copies it)."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "assets" / name, here.parent / "assets" / name):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"asset {name!r} not found next to the hilserl package")


def resolve_model(model_path: str | os.PathLike | None, default: str) -> str:
    path = Path(model_path) if model_path is not None else asset_path(default)
    if not path.is_file():
        raise FileNotFoundError(f"MJCF model not found: {path}")
    return str(path.resolve())


class Arm2LinkEnv(MujocoEnv):
    """Base of the arm tasks. Subclasses implement ``reset_model``, ``_get_obs`` and ``step``.

    Episodes have no built-in length: each task is registered with gymnasium's
    ``max_episode_steps``, so the ``TimeLimit`` wrapper truncates, as for gymnasium's own MuJoCo
    envs.
    """

    # offscreen modes only: the suite is headless-first (check_env renders every listed mode)
    metadata = {"render_modes": ["rgb_array", "depth_array"], "render_fps": 50}

    def _init_mujoco(self, path: str, frame_skip: int, observation_space, **render) -> None:
        """``MujocoEnv.__init__`` (``render``: render_mode, width, height, camera_name), then
        the arm's ids."""
        MujocoEnv.__init__(self, path, frame_skip, observation_space=observation_space, **render)
        self._init_arm()

    def _init_arm(self) -> None:
        """Look up the arm's ids by name once; call after ``MujocoEnv.__init__``."""
        m = self.model
        self._tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "fingertip")
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in ("joint0", "joint1")]
        if self._tip < 0 or m.nu != ACT_DIM or min(joints) < 0:
            raise ValueError(
                "model is not a 2-link arm (needs joint0, joint1, 2 motors, fingertip)"
            )
        self._arm_qpos = [int(m.jnt_qposadr[j]) for j in joints]
        self._arm_dof = [int(m.jnt_dofadr[j]) for j in joints]

    def _step_mujoco_simulation(self, ctrl, n_frames):
        self.data.ctrl[:] = ctrl
        mujoco.mj_step(self.model, self.data, nstep=n_frames)
        # mj_step leaves position-derived quantities one substep stale; refresh the kinematics
        # so the fingertip (observation, reward, info) matches the qpos it is reported with
        mujoco.mj_kinematics(self.model, self.data)

    @staticmethod
    def check_action(action) -> np.ndarray:
        """The action as float64 (2,), clipped to the motors' range; ValueError if malformed."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (ACT_DIM,):
            raise ValueError(f"action must have shape ({ACT_DIM},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        # the motors clamp to ctrlrange anyway; clipping here keeps the control cost bounded too
        return np.clip(a, -1.0, 1.0)

    # ---- physics queries -------------------------------------------------------------------
    def fingertip(self) -> np.ndarray:
        return self.data.site_xpos[self._tip, :2].copy()

    def fingertip_height(self) -> float:
        """The fingertip's z (m): the plane a teleoperator's cursor drives it in."""
        return float(self.data.site_xpos[self._tip, 2])

    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self._arm_qpos].copy()

    def arm_qvel(self) -> np.ndarray:
        return self.data.qvel[self._arm_dof].copy()
