"""pusher_dial: the 2-link arm must turn a hinged bar (a dial) to a target angle by pushing it.

A gymnasium ``MujocoEnv`` over ``assets/pusher_dial.xml``: the shared arm mounted one layer above
the bar, as in pusher_push, its fingertip a pin down to the bar's layer, so the fingertip-bar
pair is the only contact. The bar turns on a hinge whose pivot is placed anew at each reset.

What makes it harder than pushing a puck: the object is articulated. A push moves the bar only
along its circle, so the contact point travels on an arc and the fingertip must follow it; the
pushing side depends on the sign of the error, and crossing to the other side means going round
an end of the bar; the bar near the pivot barely turns, so where along it one pushes matters.

Observation (float32, 21): ``cos q (2), sin q (2), qvel (2), fingertip xy, pivot xy, bar direction
(cos, sin), bar angular velocity, target direction (cos, sin), angle error (sin, cos), handle -
fingertip, target end - bar end``. The handle is the bar's point 0.045 m from the pivot, the end
its free end 0.06 m out; the angle error is ``target - bar``.

Action (float32, 2): shoulder and elbow motor commands in [-1, 1] (gear 200).

Reward, ``reward_type="dense"`` (Gymnasium Pusher's terms): ``reward_dist = -1.0 distance``,
``reward_near = -0.5 |fingertip - handle|``, ``reward_ctrl = -0.1 |a|^2``. ``"sparse"``:
``reward_success = 1`` on a step that ends inside the success arc, else 0. Every ``info`` key
starting ``reward_`` is a term of the reward and they sum to it; ``info["dense_reward"]`` is the
dense reward in both modes.

``info["distance"]`` is the graded metric: the arc, in metres, between the bar's free end and
the target end (``0.06 |angle error|``, the error wrapped into [-pi, pi)), so the suite's metres
apply; success is ``distance < success_radius`` (0.006 m: 0.1 rad, 5.7 degrees).
``info["progress_cost"] = distance + 0.5 |fingertip - handle|`` is the intervener's progress
signal: the arc alone stays flat until the first touch.

Episodes: gymnasium's ``TimeLimit`` (``max_episode_steps = 100``, 2 s) truncates; the env
terminates only on success, when ``terminate_on_success``. The bar cannot leave the workspace, so
there is no out-of-reach ending.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from gymnasium import spaces

from hilserl.tasks import contact
from hilserl.tasks.arm2link import REACH, resolve_model
from hilserl.tasks.contact import ContactEnv

ENV_ID = "hilserl/PusherDial-v0"
# from the MJCF, as pusher_push (the contact's solref needs 2 steps); 0.02 s control period
TIMESTEP, FRAME_SKIP = 0.005, 4
MAX_EPISODE_STEPS = 100
# arc at the free end (m): 0.1 rad. A bar spun to a uniformly random angle lands within it 3.2 %
# of the time, the floor under random play's success; at 0.01 m (0.167 rad, 5.3 %) uniform
# random play succeeded 0.0425 of 400 episodes, too near the suite's 0.05 bound
SUCCESS_RADIUS = 0.006
DIST_WEIGHT, NEAR_WEIGHT, CTRL_COST_WEIGHT = 1.0, 0.5, 0.1  # Gymnasium Pusher's weights
BAR_LENGTH = 0.06  # pivot -> free end (m), from the MJCF; tests check it
BAR_RADIUS = 0.008
HANDLE = 0.045  # pivot -> handle site (m): where the expert pushes
FINGERTIP_RADIUS = 0.01
# Layout. The pivot's annulus keeps the whole bar (and the fingertip beside its handle) inside
# the reach and off the shoulder's near-singular centre at every angle: the bar's end sweeps
# 0.03 .. 0.17 m from the shoulder, the handle 0.045 .. 0.155 m.
PIVOT_MIN_RADIUS, PIVOT_MAX_RADIUS = 0.09, 0.11
TURN_MIN, TURN_MAX = 0.7, 2.0  # |target - start| (rad): 40 - 115 degrees, 4.2 - 12 cm of arc
INIT_QPOS_NOISE, INIT_QVEL_NOISE = 0.1, 0.005  # the arm's start noise, as pusher_push

OBS_DIM = 21
# typical magnitudes, as pusher_push's: positions 0.1 m, joint speeds 4 rad/s, unit vectors 1,
# the bar's speed 5 rad/s (under the expert's pushes it turns at a median 2.4 rad/s while moving,
# 6.4 at the 95th percentile, 7.8 at most, on 50 tuning layouts)
OBS_SCALE = (1.0,) * 4 + (4.0, 4.0) + (0.1,) * 4 + (1.0, 1.0, 5.0) + (1.0,) * 4 + (0.1,) * 4


def _observation_space(pivot_max_radius: float) -> spaces.Box:
    inf, r, p, d = np.inf, REACH, pivot_max_radius, 2 * REACH
    low = [-1.0] * 4 + [-inf] * 2 + [-r, -r, -p, -p] + [-1.0, -1.0, -inf] + [-1.0] * 4
    low += [-d, -d] + [-2 * BAR_LENGTH] * 2
    low = np.array(low, dtype=np.float32)
    return spaces.Box(low=low, high=-low, dtype=np.float32)


def wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


class PusherDialEnv(ContactEnv):
    """The pusher_dial task. Every setting is a keyword argument."""

    def __init__(
        self,
        model_path: str | os.PathLike | None = None, reward_type: str = "dense",
        terminate_on_success: bool = False, success_radius: float = SUCCESS_RADIUS,
        pivot_min_radius: float = PIVOT_MIN_RADIUS, pivot_max_radius: float = PIVOT_MAX_RADIUS,
        turn_min: float = TURN_MIN, turn_max: float = TURN_MAX,
        init_qpos_noise: float = INIT_QPOS_NOISE, init_qvel_noise: float = INIT_QVEL_NOISE,
        render_mode: str | None = None,
        width: int = 480, height: int = 480, camera_name: str = "top",
    ):  # fmt: skip
        contact.check_reward_type(reward_type)
        if not 0 < success_radius < BAR_LENGTH * turn_min:
            # a bar starting inside the success arc would be an episode solved at reset
            raise ValueError("need 0 < success_radius < BAR_LENGTH * turn_min")
        if not (
            BAR_LENGTH < pivot_min_radius < pivot_max_radius <= REACH - BAR_LENGTH
            and 0 < turn_min < turn_max <= np.pi
        ):
            raise ValueError("inconsistent layout: check the pivot radii and the turn range")
        path = resolve_model(model_path, "pusher_dial.xml")
        noise = (init_qpos_noise, init_qvel_noise)
        self._store_settings(reward_type, terminate_on_success, success_radius, noise)
        self.pivot_radii = (float(pivot_min_radius), float(pivot_max_radius))
        self.turns = (float(turn_min), float(turn_max))
        render = {"render_mode": render_mode, "width": width, "height": height}
        self._open(path, FRAME_SKIP, _observation_space(self.pivot_radii[1]), camera_name, **render)

    def _init_task(self, path: str) -> None:
        m, obj = self.model, mujoco.mjtObj
        joint = mujoco.mj_name2id(m, obj.mjOBJ_JOINT, "dial")
        self._dial = mujoco.mj_name2id(m, obj.mjOBJ_BODY, "dial")
        target = mujoco.mj_name2id(m, obj.mjOBJ_BODY, "target")
        sites = [mujoco.mj_name2id(m, obj.mjOBJ_SITE, s) for s in ("handle", "bar_end")]
        if min(joint, self._dial, target, *sites) < 0 or m.body_mocapid[target] < 0:
            raise ValueError(f"{path} is not a pusher_dial model (needs a dial hinge, a target)")
        self._dial_qpos, self._dial_dof = int(m.jnt_qposadr[joint]), int(m.jnt_dofadr[joint])
        self._handle, self._end = sites
        self._mocap = int(m.body_mocapid[target])
        self.target_angle = 0.0

    # ---- physics queries -------------------------------------------------------------------
    def pivot(self) -> np.ndarray:
        return self.data.xpos[self._dial, :2].copy()

    def angle(self) -> float:
        return float(self.data.qpos[self._dial_qpos])

    def angular_velocity(self) -> float:
        return float(self.data.qvel[self._dial_dof])

    def handle(self) -> np.ndarray:
        return self.data.site_xpos[self._handle, :2].copy()

    def bar_end(self) -> np.ndarray:
        return self.data.site_xpos[self._end, :2].copy()

    def target_end(self) -> np.ndarray:
        t = self.target_angle
        return self.pivot() + BAR_LENGTH * np.array([np.cos(t), np.sin(t)])

    def angle_error(self) -> float:
        """``target - bar`` (rad), wrapped into [-pi, pi)."""
        return wrap(self.target_angle - self.angle())

    def distance(self) -> float:
        """The free end's arc to the target end (m): the graded metric."""
        return BAR_LENGTH * abs(self.angle_error())

    # ---- task ------------------------------------------------------------------------------
    def reset_model(self) -> np.ndarray:
        rng = self.np_random
        r = np.sqrt(rng.uniform(self.pivot_radii[0] ** 2, self.pivot_radii[1] ** 2))
        phi = rng.uniform(-np.pi, np.pi)
        start = rng.uniform(-np.pi, np.pi)
        turn = rng.choice([-1.0, 1.0]) * rng.uniform(*self.turns)
        self.target_angle = wrap(start + turn)
        pivot = (r * np.cos(phi), r * np.sin(phi), 0.0)
        self.model.body_pos[self._dial] = pivot
        self.data.mocap_pos[self._mocap] = pivot
        half = self.target_angle / 2
        self.data.mocap_quat[self._mocap] = (np.cos(half), 0.0, 0.0, np.sin(half))
        qpos, qvel = contact.noisy_arm_state(self)
        qpos[self._dial_qpos], qvel[self._dial_dof] = start, 0.0
        self.set_state(qpos, qvel)  # mj_forward: the moved pivot is in every position after
        return self._get_obs()

    def _get_obs(self) -> np.ndarray:
        q, tip, theta, err = self.arm_q(), self.fingertip(), self.angle(), self.angle_error()
        t = self.target_angle
        parts = [np.cos(q), np.sin(q), self.arm_qvel(), tip, self.pivot()]
        parts += [[np.cos(theta), np.sin(theta), self.angular_velocity()]]
        parts += [[np.cos(t), np.sin(t), np.sin(err), np.cos(err)]]
        parts += [self.handle() - tip, self.target_end() - self.bar_end()]
        return np.concatenate(parts).astype(np.float32)

    def _metrics(self) -> dict:
        d, near = self.distance(), float(np.linalg.norm(self.handle() - self.fingertip()))
        middle = {"angle_error": self.angle_error(), "tip_to_handle": near}
        # fixed weights, not the reward's: an intervener's signal should not move with them
        return contact.contact_metrics(
            d, self.success_radius, middle, d + NEAR_WEIGHT / DIST_WEIGHT * near
        )

    def step(self, action):
        a = self.check_action(action)
        self.do_simulation(a, self.frame_skip)
        info = self._metrics()
        weights = (DIST_WEIGHT, NEAR_WEIGHT, CTRL_COST_WEIGHT)
        terms, dense = contact.contact_reward(self, a, info, "tip_to_handle", weights)
        info |= terms | {"dense_reward": dense}
        terminated = self.terminate_on_success and info["is_success"]
        return self._get_obs(), float(sum(terms.values())), terminated, False, info


THRESHOLD = SUCCESS_RADIUS  # samples-to-threshold: eval mean final arc below the success arc
# progress: the arc alone is flat through the approach. Calibration: `python -m
# hilserl.tasks.calibration pusher_dial --bc` (hilserl.tasks.calibration.measure with its
# defaults): expert and uniform random on 400 fresh layouts each (seeds 6,000,000+, 6,500,000+),
# the clone of 60 expert episodes the mean of training seeds 0-2 (0.09, 0.08, 0.11) on 100
# layouts (4,000,000+); the expert's median time to success is 41 steps. Measured with mujoco
# 4.0.1 and torch 2.13 (CPU, one thread) before any online run.
SPEC = contact.contact_spec(
    PusherDialEnv, "scripted_expert.pusher_dial:DialExpert",
    calibration={"expert_success": 1.0, "expert_final": 0.00094, "random_success": 0.03,
                 "random_final": 0.0848, "bc60_success": 0.0933},
    description="turn a hinged bar to a target angle by pushing it; dense reward",
    tags=("medium", "dense", "contact"),
)  # fmt: skip
