"""pusher_slot: the 2-link arm must push a puck through a slot in a wall onto a goal behind it.

A gymnasium ``MujocoEnv`` over ``assets/pusher_slot.xml``: pusher_push's arm, fingertip and puck,
and a wall along a ray from the shoulder with a slot 0.08 m wide, placed anew at each reset. The
puck starts on one side, in a 20-degree cone before the slot, and the goal lies on the other,
off to the side: the layout guarantees that the straight push from puck to goal meets the wall's
face (the puck's edge clear of the slot's corner by 5 mm at least).

What makes it hard: the dense reward is deceptive. Following ``-|puck - goal|`` downhill drives
the puck into the wall, where it stays (the push expert, blind to the wall, succeeds on none of
20 layouts); the way to the goal first moves the puck *away* from the goal's line, threads it
through the slot (2 cm to spare a side), and turns it towards the goal on the far side, where the
fingertip has followed it through the slot.

Observation (float32, 22): pusher_push's 18 (``cos q, sin q, qvel, fingertip xy, puck xy, puck
velocity xy, goal xy, puck - fingertip, goal - puck``), then the slot's centre xy and the wall's
through-normal xy (the unit vector across the wall from the puck's side to the goal's).

Action (float32, 2): shoulder and elbow motor commands in [-1, 1] (gear 200).

Reward, ``reward_type="dense"``: pusher_push's (Gymnasium Pusher's terms) ``reward_dist = -1.0
|puck - goal|``, ``reward_near = -0.5 |fingertip - puck|``, ``reward_ctrl = -0.1 |a|^2``, and
``reward_out_of_reach`` (below). ``"sparse"``: ``reward_success = 1`` on a step that ends with the
puck within ``success_radius`` of the goal, else 0. Every ``info`` key starting ``reward_`` is a
term of the reward and they sum to it; ``info["dense_reward"]`` is the dense reward in both modes.

``info["distance"]`` is the puck-goal distance, the graded metric; success is ``distance <
success_radius`` (0.05 m; a puck anywhere on the near side, or in the slot, is at least 6.4 cm
from the goal on 5,000 layouts, so it cannot count). ``info["path_distance"]`` is the distance
the puck still has to travel (through the slot's centre while it is on the near side) and
``info["progress_cost"] = path_distance + 0.5 |fingertip - puck|`` the intervener's progress
signal: pinning the puck against the wall (push's expert, blind to the wall) lowers the straight
distance by 8.3 cm on average over 40 layouts while the path distance stays put (+0.6 cm), so a
stall rule on the straight distance would see progress where there is none.

Episodes: gymnasium's ``TimeLimit`` (``max_episode_steps = 150``, 3 s) truncates. The env
terminates on success when ``terminate_on_success``, and, as pusher_push, when the puck leaves the
reach (> 0.20 m from the shoulder): unrecoverable, so the episode ends as a failure
(``info["out_of_reach"]``), and in dense mode that step adds ``reward_out_of_reach = (horizon - t)
* (reward_dist + reward_near)``, the return of staying stuck there, so knocking the puck away is
never cheaper than leaving it (pusher_push's docstring gives the argument).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from gymnasium import spaces

from hilserl.tasks import contact
from hilserl.tasks.arm2link import LINK1, LINK2, REACH, resolve_model
from hilserl.tasks.contact import ContactEnv

ENV_ID = "hilserl/PusherSlot-v0"
TIMESTEP = 0.005  # from the MJCF, as pusher_push: the contact's solref needs 2 steps
FRAME_SKIP = 4  # 0.02 s control period, as every arm task
# 1.6 times the expert's median time to success (93 steps; its slowest of 400 tuning layouts
# took 133)
MAX_EPISODE_STEPS = 150
SUCCESS_RADIUS = 0.05  # pusher_push's
DIST_WEIGHT, NEAR_WEIGHT, CTRL_COST_WEIGHT = 1.0, 0.5, 0.1  # Gymnasium Pusher's weights
PUCK_RADIUS, FINGERTIP_RADIUS = 0.02, 0.01  # from the MJCF; tests check them
SLOT_WIDTH = 0.08  # from the MJCF (the segments' placement): the puck's diameter + 2 cm a side
WALL_HALF_THICKNESS = 0.012
WALL_HALF_LENGTH = 0.1
# Layout in the wall's frame: s across the wall (negative on the puck's side), l along it from the
# slot's centre (positive away from the shoulder). The slot's centre lies on the annulus below;
# the puck starts in a cone before the slot (so a straight push reaches it), the goal on the far
# side, off the slot's axis enough that the straight puck -> goal push meets the wall's face.
SLOT_MIN_RADIUS, SLOT_MAX_RADIUS = 0.10, 0.13
PUCK_S = (-0.11, -0.06)  # the puck's s at reset (its edge 2.8 - 7.8 cm before the wall's face)
# |l| / |s| of the puck at reset: inside a cone of half-angle 20 degrees, from which a puck aimed
# at the slot's centre clears its corners by 1.3 cm (from 30 degrees the expert's pucks grazed a
# corner, and the fingertip behind them sank 3.1 mm in, against 1.4 mm from 20)
PUCK_CONE = 0.364
PRE_PUSH_MAX_RADIUS = 0.19  # the fingertip's first pre-push point (4.5 cm behind the puck)
GOAL_S = (0.055, 0.09)  # the goal's s (m)
GOAL_L = 0.11  # |l| of the goal at most (m)
# the straight push's line must cross the wall's line this far past the slot's edge at least
# (m): its puck then meets the wall's face, its edge clear of the slot's corner. With the line
# merely past the slot (margin 5 mm) the corner deflected the blind push expert's puck into the
# slot on 6 of 20 layouts, and with the puck's edge just over the wall, on 19 of 20
BLOCK_MARGIN = PUCK_RADIUS + 0.005
OBJECT_MIN_RADIUS, OBJECT_MAX_RADIUS = 0.06, 0.17  # puck and goal from the shoulder (m)
TIP_CLEARANCE = 0.035  # the arm's start fingertip at least this far from the wall's line (m)
OUT_OF_REACH_RADIUS = 0.20  # pusher_push's
MAX_LAYOUT_DRAWS = 10_000
INIT_QPOS_NOISE, INIT_QVEL_NOISE = 0.1, 0.005  # the arm's start noise, as pusher_push

OBS_DIM = 22
# pusher_push's scales for its 18 components; the slot's centre is a position (0.1 m), the
# through-normal a unit vector
OBS_SCALE = (1.0, 1.0, 1.0, 1.0, 4.0, 4.0) + (0.1,) * 4 + (0.5, 0.5) + (0.1,) * 6
OBS_SCALE += (0.1, 0.1, 1.0, 1.0)


def _observation_space() -> spaces.Box:
    inf, r, g, c = np.inf, REACH, OBJECT_MAX_RADIUS, SLOT_MAX_RADIUS
    low = [-1.0] * 4 + [-inf] * 2 + [-r, -r] + [-inf] * 4 + [-g, -g] + [-inf] * 4
    low += [-c, -c, -1.0, -1.0]
    low = np.array(low, dtype=np.float32)
    return spaces.Box(low=low, high=-low, dtype=np.float32)


class PusherSlotEnv(ContactEnv):
    """The pusher_slot task. Every setting is a keyword argument; ``horizon`` is the episode
    length the out-of-reach penalty counts down from (keep it equal to ``max_episode_steps``)."""

    def __init__(
        self, model_path: str | os.PathLike | None = None, reward_type: str = "dense",
        terminate_on_success: bool = False, success_radius: float = SUCCESS_RADIUS,
        out_of_reach_radius: float = OUT_OF_REACH_RADIUS, horizon: int = MAX_EPISODE_STEPS,
        init_qpos_noise: float = INIT_QPOS_NOISE,
        init_qvel_noise: float = INIT_QVEL_NOISE, render_mode: str | None = None, width: int = 480,
        height: int = 480, camera_name: str = "top",
    ):  # fmt: skip
        contact.check_reward_type(reward_type)
        if not 0 < success_radius <= 0.05:
            # larger, and a puck still in the slot could count as a success
            raise ValueError("need 0 < success_radius <= 0.05")
        contact.check_horizon(horizon)
        self.out_of_reach_radius, self.horizon = float(out_of_reach_radius), int(horizon)
        path = resolve_model(model_path, "pusher_slot.xml")
        noise = (init_qpos_noise, init_qvel_noise)
        self._store_settings(reward_type, terminate_on_success, success_radius, noise)
        render = {"render_mode": render_mode, "width": width, "height": height}
        self._open(path, FRAME_SKIP, _observation_space(), camera_name, **render)
        self.t = 0  # control steps since reset; read only by the out-of-reach penalty

    def _init_task(self, path: str) -> None:
        m, obj, joints = self.model, mujoco.mjtObj, self._find_puck()
        bodies = [mujoco.mj_name2id(m, obj.mjOBJ_BODY, b) for b in ("goal", "wall_in", "wall_out")]
        if min(*joints, self._puck, *bodies) < 0 or min(m.body_mocapid[bodies]) < 0:
            raise ValueError(f"{path} is not a pusher_slot model (needs a puck, goal and wall)")
        self._keep_puck(joints)
        self._mocap, self._wall_in, self._wall_out = (int(m.body_mocapid[b]) for b in bodies)
        self.slot_centre, self.normal = np.array([SLOT_MIN_RADIUS, 0.0]), np.array([0.0, 1.0])

    # ---- physics queries (and ContactEnv's puck, puck_velocity, goal, distance, tip_to_puck) --
    def across(self, p: np.ndarray) -> float:
        """Signed distance of point ``p`` from the wall's centre line (negative: puck side)."""
        return float((np.asarray(p) - self.slot_centre) @ self.normal)

    def path_distance(self) -> float:
        puck, goal = self.puck(), self.goal()
        if self.across(puck) >= 0:
            return float(np.linalg.norm(goal - puck))
        c = self.slot_centre
        return float(np.linalg.norm(c - puck) + np.linalg.norm(goal - c))

    # ---- task ------------------------------------------------------------------------------
    def _layout(self, tip: np.ndarray):
        """Slot centre, through-normal, puck and goal by rejection sampling."""
        rng = self.np_random
        for _ in range(MAX_LAYOUT_DRAWS):
            bearing = rng.uniform(-np.pi, np.pi)
            along = np.array([np.cos(bearing), np.sin(bearing)])
            normal = np.array([-along[1], along[0]])
            if tip @ normal > 0:  # the puck's side is the side the fingertip starts on
                normal = -normal
            if abs(tip @ normal) < TIP_CLEARANCE:
                continue
            centre = rng.uniform(SLOT_MIN_RADIUS, SLOT_MAX_RADIUS) * along
            s_p = rng.uniform(*PUCK_S)
            l_p = rng.uniform(-PUCK_CONE, PUCK_CONE) * -s_p
            s_g, l_g = rng.uniform(*GOAL_S), rng.uniform(-GOAL_L, GOAL_L)
            puck = centre + s_p * normal + l_p * along
            goal = centre + s_g * normal + l_g * along
            radii = np.linalg.norm([puck, goal], axis=1)
            if radii.min() < OBJECT_MIN_RADIUS or radii.max() > OBJECT_MAX_RADIUS:
                continue
            aim = (centre - puck) / np.linalg.norm(centre - puck)
            if np.linalg.norm(puck - 0.045 * aim) > PRE_PUSH_MAX_RADIUS:
                continue
            # the straight push: where the puck's centre crosses the wall's line
            l_cross = l_p + (l_g - l_p) * -s_p / (s_g - s_p)
            if abs(l_cross) < SLOT_WIDTH / 2 + BLOCK_MARGIN:
                continue
            return centre, normal, puck, goal
        raise ValueError("the layout settings admit (almost) no slot layout")

    def _place_wall(self, centre: np.ndarray, normal: np.ndarray) -> None:
        along = centre / np.linalg.norm(centre)
        offset = SLOT_WIDTH / 2 + WALL_HALF_LENGTH
        angle = np.arctan2(along[1], along[0])
        quat = (np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2))
        for mocap, sign in ((self._wall_in, -1.0), (self._wall_out, 1.0)):
            self.data.mocap_pos[mocap, :2] = centre + sign * offset * along
            self.data.mocap_pos[mocap, 2] = 0.0
            self.data.mocap_quat[mocap] = quat
        self.slot_centre, self.normal = centre.copy(), normal.copy()

    def reset_model(self) -> np.ndarray:
        qpos, qvel = contact.noisy_arm_state(self)
        q0, q1 = qpos[self._arm_qpos]
        tip = np.array([LINK1 * np.cos(q0) + LINK2 * np.cos(q0 + q1),
                        LINK1 * np.sin(q0) + LINK2 * np.sin(q0 + q1)])  # fmt: skip
        centre, normal, puck, goal = self._layout(tip)
        self._place_wall(centre, normal)
        self.data.mocap_pos[self._mocap, :2] = goal
        return self._start(qpos, qvel, puck)

    def _get_obs(self) -> np.ndarray:
        parts = self._puck_obs_parts() + [self.slot_centre, self.normal]
        return np.concatenate(parts).astype(np.float32)

    def _metrics(self) -> dict:
        d, near, path = self.distance(), self.tip_to_puck(), self.path_distance()
        # fixed weights, not the reward's: an intervener's signal should not move with them
        progress = path + NEAR_WEIGHT / DIST_WEIGHT * near
        middle = {"tip_to_puck": near, "path_distance": path}
        return contact.contact_metrics(d, self.success_radius, middle, progress)

    def step(self, action):
        return self._puck_step(action, (DIST_WEIGHT, NEAR_WEIGHT, CTRL_COST_WEIGHT))


THRESHOLD = SUCCESS_RADIUS  # samples-to-threshold: eval mean final distance below the radius
# progress: the path left (the straight distance falls into the wall too). Calibration: `python
# -m hilserl.tasks.calibration pusher_slot --bc` (hilserl.tasks.calibration.measure with its
# defaults): expert and uniform random on 400 fresh layouts each (seeds 6,000,000+, 6,500,000+),
# the clone of 60 expert episodes the mean of training seeds 0-2 (0.15, 0.11, 0.08) on 100
# layouts (4,000,000+); the expert's median time to success is 93 steps. Measured with mujoco
# 4.0.1 and torch 2.13 (CPU, one thread) before any online run.
SPEC = contact.contact_spec(
    PusherSlotEnv, "scripted_expert.pusher_slot:SlotExpert", tags=("hard", "dense", "contact"),
    description="push a puck through a slot in a wall onto a goal behind it; dense reward",
    calibration={"expert_success": 1.0, "expert_final": 0.00323, "random_success": 0.0025,
                 "random_final": 0.1913, "bc60_success": 0.1133},
)  # fmt: skip
