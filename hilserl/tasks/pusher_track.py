"""pusher_track: the 2-link arm must push a puck onto a goal that keeps moving, and keep it there.

pusher_push with a moving target: ``PusherPushEnv`` over ``assets/pusher_track.xml`` (push's
model integrated with Euler), whose goal circles the shoulder at a constant angular speed drawn
per episode from 0.5 - 1.0 rad/s, the way round that takes it away from the puck (so a puck left
where it starts never meets it): 3.5 - 17 cm/s, a quarter to a half turn over an episode.
Layout, action, reward terms, ``info`` keys and the out-of-reach ending are push's
(``hilserl.tasks.pusher_push``); because this task shares that code, a change to push's dynamics
or reward bumps this task's ``-vN`` as well as push's.

What makes it hard: the target is not stationary. Success is judged at the episode's last step
against where the goal is then, so a policy must lead the goal (aim where it will be, not where
it is) and, once there, keep the puck moving with it: there is no resting state to settle into.
Push's expert, aiming at the goal's present position, succeeds 0.9075 of 400 tuning layouts;
leading it (by the time the puck needs to get there), 0.9975.

Observation (float32, 20): pusher_push's 18 (``cos q, sin q, qvel, fingertip xy, puck xy, puck
velocity xy, goal xy, puck - fingertip, goal - puck``), then the goal's velocity xy.

``info["distance"]`` is the graded metric (puck to the goal's present position) and success is
``distance < success_radius`` (0.05 m); ``info["progress_cost"]`` is push's progress signal.
Episodes: gymnasium's ``TimeLimit`` (``max_episode_steps = 150``, 3 s) truncates (at push's 100
an expert leading by 0.3 s succeeded 0.925: a goal circling away takes longer to catch); the env
terminates on success when ``terminate_on_success`` and when the puck leaves the reach (push's).
"""

from __future__ import annotations

import os

import numpy as np
from gymnasium import spaces

from hilserl.tasks.contact import contact_spec
from hilserl.tasks.pusher_push import OBS_SCALE as PUSH_OBS_SCALE
from hilserl.tasks.pusher_push import PusherPushEnv
from hilserl.tasks.pusher_push import _observation_space as _push_observation_space

__all__ = ["ENV_ID", "SPEC", "PusherTrackEnv"]

ENV_ID = "hilserl/PusherTrack-v0"
SUCCESS_RADIUS = 0.05  # push's
MAX_EPISODE_STEPS = 150
# The goal's angular speed round the shoulder (rad/s). Push's expert, blind to the motion, still
# succeeded 0.995 of 400 tuning layouts at 0.3 - 0.6 (in 100 steps) and 0.9075 at 0.5 - 1.0, where
# leading the goal matters; at 0.7 - 1.2 even the leading expert succeeded only 0.91 (the puck
# cannot be pushed much faster than 0.25 m/s, and the goal moved away from it at up to 0.2)
OMEGA_MIN, OMEGA_MAX = 0.5, 1.0

OBS_DIM = 20
# push's, and the goal's velocity (up to 0.17 m/s: push's puck-velocity scale of 0.5 m/s would
# leave it near zero; a tenth of a metre per second is its typical size)
OBS_SCALE = PUSH_OBS_SCALE + (0.1, 0.1)


class PusherTrackEnv(PusherPushEnv):
    """pusher_push over ``assets/pusher_track.xml`` with a goal that circles the shoulder; the
    keyword arguments are ``PusherPushEnv``'s, and ``omega_min`` / ``omega_max`` (rad/s)."""

    def __init__(
        self, model_path: str | os.PathLike | None = None, omega_min: float = OMEGA_MIN,
        omega_max: float = OMEGA_MAX, horizon: int = MAX_EPISODE_STEPS, **kwargs,
    ):  # fmt: skip
        if not 0 <= omega_min <= omega_max:
            raise ValueError("need 0 <= omega_min <= omega_max")
        if model_path is None:
            from hilserl.tasks.arm2link import asset_path

            model_path = asset_path("pusher_track.xml")
        super().__init__(model_path=model_path, horizon=horizon, **kwargs)
        self.omega_range = (float(omega_min), float(omega_max))
        self.omega = 0.0  # this episode's angular speed (rad/s), drawn at reset
        # push's bounds, and the goal's velocity: at most omega_max times the goal's radius
        v = self.omega_range[1] * self.goal_radii[1]
        low = np.concatenate([_push_observation_space().low, [-v, -v]]).astype(np.float32)
        self.observation_space = spaces.Box(low, -low, dtype=np.float32)

    def goal_velocity(self) -> np.ndarray:
        g = self.goal()
        return self.omega * np.array([-g[1], g[0]])

    def reset_model(self) -> np.ndarray:
        super().reset_model()
        # the goal circles away from the puck (its bearing from the shoulder moving away from the
        # puck's), so a puck left where it starts never meets it
        puck, goal = self.puck(), self.goal()
        away = 1.0 if puck[0] * goal[1] - puck[1] * goal[0] >= 0 else -1.0
        self.omega = away * float(self.np_random.uniform(*self.omega_range))
        return self._get_obs()

    def move_goal(self) -> None:
        """One control step's turn of the goal round the shoulder."""
        g, turn = self.goal(), self.omega * self.dt
        c, s = np.cos(turn), np.sin(turn)
        self.data.mocap_pos[self._mocap, :2] = (c * g[0] - s * g[1], s * g[0] + c * g[1])

    def step(self, action):
        self.move_goal()  # first, so the step's reward and success are judged where it now is
        return super().step(action)

    def _get_obs(self) -> np.ndarray:
        return np.concatenate([super()._get_obs(), self.goal_velocity()]).astype(np.float32)


THRESHOLD = SUCCESS_RADIUS  # samples-to-threshold: eval mean final distance below the radius
# progress: push's. Calibration: `python -m hilserl.tasks.calibration pusher_track --bc`
# (hilserl.tasks.calibration.measure with its defaults): expert and uniform random on 400 fresh
# layouts each (seeds 6,000,000+, 6,500,000+), the clone of 60 expert episodes the mean of
# training seeds 0-2 (0.10, 0.15, 0.11) on 100 layouts (4,000,000+); the expert's median time to
# success is 54 steps. Measured with mujoco 4.0.1 and torch 2.13 (CPU, one thread) before any
# online run.
SPEC = contact_spec(
    PusherTrackEnv, "scripted_expert.pusher_track:TrackExpert", tags=("hard", "dense", "contact"),
    calibration={"expert_success": 0.9925, "expert_final": 0.01257, "random_success": 0.0075,
                 "random_final": 0.2216, "bc60_success": 0.12},
    description="push a puck onto a goal that circles the shoulder, and keep it there; dense",
)  # fmt: skip
