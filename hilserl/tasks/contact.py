"""What the contact tasks share: the puck's physics queries, the reward's assembly, the settings'
checks and the ``TaskSpec`` that pusher_dial, pusher_slot, pusher_precise and pusher_track
register. Each task keeps its own constants in its own module; the pieces here take them as
arguments (or, for ``contact_spec``, read them from the task's module).

The reward is pusher_push's (Gymnasium Pusher's terms): ``reward_dist = -w_dist * distance``,
``reward_near = -w_near * near``, ``reward_ctrl = -w_ctrl |a|^2`` in dense mode,
``reward_success`` in sparse mode, with ``reward_out_of_reach`` for the tasks that end when the
puck leaves the reach (``hilserl.tasks.pusher_push``'s docstring gives the argument).
"""

from __future__ import annotations

import sys

import mujoco
import numpy as np

from hilserl.tasks.arm2link import Arm2LinkEnv
from hilserl.tasks.spec import TaskSpec

__all__ = ["REWARD_TYPES", "ContactEnv", "contact_reward", "contact_spec", "noisy_arm_state"]

REWARD_TYPES = ("dense", "sparse")


def check_reward_type(reward_type: str) -> None:
    if reward_type not in REWARD_TYPES:
        raise ValueError(f"reward_type must be one of {REWARD_TYPES}, got {reward_type!r}")


def check_horizon(horizon: int) -> None:
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")


def noisy_arm_state(env) -> tuple[np.ndarray, np.ndarray]:
    """The model's initial state with the arm's start noise drawn (qpos first, then qvel)."""
    rng, n_arm = env.np_random, len(env._arm_qpos)
    qpos, qvel = env.init_qpos.copy(), env.init_qvel.copy()
    qpos[env._arm_qpos] += rng.uniform(-env.init_qpos_noise, env.init_qpos_noise, n_arm)
    qvel[env._arm_dof] += rng.uniform(-env.init_qvel_noise, env.init_qvel_noise, n_arm)
    return qpos, qvel


def contact_metrics(d: float, success_radius: float, middle: dict, progress: float) -> dict:
    """``distance``, ``is_success``, the task's own keys, then ``progress_cost`` (in that order)."""
    return {"distance": d, "is_success": d < success_radius, **middle, "progress_cost": progress}


def contact_reward(env, a, info: dict, near_key: str, weights, out: bool | None = None):
    """``(terms, dense)``: the reward's terms (they sum to the reward) and the dense reward.
    ``out`` is None for a task without the out-of-reach ending (no ``reward_out_of_reach``)."""
    dist_weight, near_weight, ctrl_weight = weights
    reward_dist = -dist_weight * info["distance"]
    reward_near = -near_weight * info[near_key]
    reward_ctrl = -ctrl_weight * float(a @ a)
    dense = reward_dist + reward_near + reward_ctrl
    if env.reward_type == "dense":
        terms = {"reward_dist": reward_dist, "reward_near": reward_near, "reward_ctrl": reward_ctrl}
        if out is not None:  # the return of staying stuck until the time limit
            remaining = max(env.horizon - env.t, 0)
            terms["reward_out_of_reach"] = remaining * (reward_dist + reward_near) if out else 0.0
    else:
        terms = {"reward_success": float(info["is_success"])}
        if out is not None:
            terms["reward_out_of_reach"] = 0.0
    return terms, dense


class ContactEnv(Arm2LinkEnv):
    """The settings every contact task stores, and the puck's queries and step (used by the
    tasks with a puck: pusher_push and those over it, pusher_slot)."""

    def _store_settings(self, reward_type, terminate_on_success, success_radius, noise) -> None:
        self.reward_type = reward_type
        self.terminate_on_success = bool(terminate_on_success)
        self.success_radius = float(success_radius)
        self.init_qpos_noise, self.init_qvel_noise = float(noise[0]), float(noise[1])

    def _open(self, path: str, frame_skip: int, space, camera_name: str, **render) -> None:
        self._init_mujoco(path, frame_skip, space, camera_name=camera_name, **render)
        self._init_task(path)

    def _find_puck(self) -> list[int]:
        """The puck's body (``self._puck``) and its two slides' joint ids."""
        m, obj = self.model, mujoco.mjtObj
        joints = [mujoco.mj_name2id(m, obj.mjOBJ_JOINT, j) for j in ("puck_x", "puck_y")]
        self._puck = mujoco.mj_name2id(m, obj.mjOBJ_BODY, "puck")
        return joints

    def _keep_puck(self, joints: list[int]) -> None:
        m = self.model
        self._puck_qpos = [int(m.jnt_qposadr[j]) for j in joints]
        self._puck_dof = [int(m.jnt_dofadr[j]) for j in joints]
        zone = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "success_zone")
        if zone >= 0:
            m.geom_size[zone, 0] = self.success_radius

    # ---- physics queries -------------------------------------------------------------------
    def puck(self) -> np.ndarray:
        return self.data.xpos[self._puck, :2].copy()

    def puck_velocity(self) -> np.ndarray:
        return self.data.qvel[self._puck_dof].copy()

    def goal(self) -> np.ndarray:
        return self.data.mocap_pos[self._mocap, :2].copy()

    def distance(self) -> float:
        """Puck-goal distance: the graded metric."""
        return float(np.linalg.norm(self.puck() - self.goal()))

    def tip_to_puck(self) -> float:
        return float(np.linalg.norm(self.puck() - self.fingertip()))

    def _start(self, qpos: np.ndarray, qvel: np.ndarray, puck: np.ndarray) -> np.ndarray:
        """Set the state with the puck at rest at ``puck``; the first observation."""
        # slide coordinates are offsets from the puck body's position in the model
        qpos[self._puck_qpos] = puck - self.model.body_pos[self._puck, :2]
        qvel[self._puck_dof] = 0.0
        self.set_state(qpos, qvel)
        self.t = 0
        return self._get_obs()

    def _puck_obs_parts(self) -> list:
        """pusher_push's 18 observation components, in its order."""
        q, tip, puck, goal = self.arm_q(), self.fingertip(), self.puck(), self.goal()
        parts = [np.cos(q), np.sin(q), self.arm_qvel(), tip, puck, self.puck_velocity(), goal]
        return parts + [puck - tip, goal - puck]

    def _get_reset_info(self) -> dict:
        return self._metrics()

    def _puck_step(self, action, weights):
        """One control step of a puck task: the reward of ``contact_reward`` with ``weights``,
        ending on success (with ``terminate_on_success``) or the puck out of reach."""
        a = self.check_action(action)
        self.do_simulation(a, self.frame_skip)
        self.t += 1
        info = self._metrics()
        success = info["is_success"]
        out = not success and float(np.linalg.norm(self.puck())) > self.out_of_reach_radius
        terms, dense = contact_reward(self, a, info, "tip_to_puck", weights, out)
        info |= terms | {"dense_reward": dense, "out_of_reach": out}
        terminated = out or (self.terminate_on_success and success)
        return self._get_obs(), float(sum(terms.values())), terminated, False, info


def contact_spec(env_cls, expert: str, calibration: dict, description: str, tags) -> TaskSpec:
    """The ``TaskSpec`` of a contact task whose env is ``env_cls``: its name, ``ENV_ID``,
    ``MAX_EPISODE_STEPS``, ``THRESHOLD``, ``SUCCESS_RADIUS`` and ``OBS_SCALE`` read from the
    env's module; graded on ``distance``, progress ``progress_cost``, dense by default (sparse
    terminating on success), pusher_push's budgets (20,000 online samples per arm, 50 validation
    and 100 test episodes), its checkpoint choice by success, and its preset recommended."""
    # imported here: pusher_push imports this module
    from hilserl.tasks.pusher_push import BUDGETS, RECOMMENDED, SELECT

    mod = sys.modules[env_cls.__module__]
    return TaskSpec(
        name=mod.__name__.rsplit(".", 1)[-1],
        env_id=mod.ENV_ID,
        entry_point=f"{env_cls.__module__}:{env_cls.__qualname__}",
        max_episode_steps=mod.MAX_EPISODE_STEPS,
        expert=expert,
        threshold=mod.THRESHOLD,
        success_radius=mod.SUCCESS_RADIUS,
        metric="distance",
        progress="progress_cost",
        obs_scale=mod.OBS_SCALE,
        kwargs={"reward_type": "dense"},
        budgets=BUDGETS,
        select=SELECT,
        calibration=calibration,
        recommended=RECOMMENDED,
        default_preset="recommended",
        rewards={
            "dense": {"reward_type": "dense", "terminate_on_success": False},
            "sparse": {"reward_type": "sparse", "terminate_on_success": True},
        },
        success_termination="terminate_on_success",
        description=description,
        tags=tuple(tags),
    )
