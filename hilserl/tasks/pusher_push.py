"""pusher_push: the 2-link arm must push a puck onto a goal disc.

A gymnasium ``MujocoEnv`` over ``assets/pusher_push.xml``: the shared arm mounted one layer above
the puck, its fingertip a pin down to the puck's layer, so the fingertip-puck pair is the only
contact. Physics queries (fingertip, puck, goal) are kept apart from the task (reset, observe,
reward), as in dm_control's suite.

Observation (float32, 18): ``cos q (2), sin q (2), qvel (2), fingertip xy, puck xy, puck velocity
xy, goal xy, puck - fingertip, goal - puck``.

Action (float32, 2): shoulder and elbow motor commands in [-1, 1] (gear 200).

Reward, ``reward_type="dense"`` (Gymnasium's Pusher): ``reward_dist = -1.0 |puck - goal|``,
``reward_near = -0.5 |fingertip - puck|``, ``reward_ctrl = -0.1 |a|^2``. ``"sparse"``:
``reward_success = 1`` on a step that ends with the puck within ``success_radius`` of the goal,
else 0 (gym-hil's default). Either way every ``info`` key starting ``reward_`` is a term of the
reward returned and they sum to it; ``info["dense_reward"]`` is the dense reward in both modes,
so runs with different reward types can be compared on one scale.

``info["distance"]`` is the puck-goal distance, the graded metric. ``info["progress_cost"] =
|puck - goal| + 0.5 |fingertip - puck|`` (the dense reward's first two terms, negated) is the
progress signal for an intervener: the puck-goal distance alone stays flat through the whole
approach (20-40 steps, even under the expert), so a stall rule on it misfires.

Episodes: gymnasium's ``TimeLimit`` (registered with ``max_episode_steps = 100``, 2 s) truncates.
The env terminates only (a) on success, when ``terminate_on_success`` (HIL-SERL's choice), and
(b) when the puck is knocked out of reach (> 0.20 m from the shoulder, where the fingertip can
no longer get behind it): unrecoverable, so, as gym-hil does for an object out of bounds, the
episode ends as a failure (``info["out_of_reach"]``) instead of wasting the rest of it. A puck
resting inside the success disc is never out of reach.

**Why that termination carries a penalty.** The dense reward is negative on every step, so ending
an episode early would be a *gain*: knocking the puck away would stop the stream of costs. In
dense mode the terminating step therefore adds ``reward_out_of_reach = (horizon - t) *
(reward_dist + reward_near)``, the return the agent would have collected staying stuck there
until the time limit, so knocking the puck away is never cheaper than leaving it (sparse mode:
the term is 0, termination forfeits the chance of success, which is penalty enough). For this
alone the env counts its steps since reset, in the public attribute ``t`` (a resume can read it);
``horizon`` must match the registered ``max_episode_steps``, which the env never enforces.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from gymnasium import spaces

from hilserl.tasks import contact
from hilserl.tasks.arm2link import REACH, resolve_model
from hilserl.tasks.contact import ContactEnv
from hilserl.tasks.spec import Budgets, TaskSpec

ENV_ID = "hilserl/PusherPush-v0"
TIMESTEP = 0.005  # MuJoCo integrator step (s), from the MJCF: 1.4 mm worst expert penetration
FRAME_SKIP = 4  # physics steps per control step
CONTROL_DT = TIMESTEP * FRAME_SKIP  # 0.02 s, as pusher_reach
# the expert's median time to success is 50 steps; at 50 steps it succeeds only 53-65 %
MAX_EPISODE_STEPS = 100
SUCCESS_RADIUS = 0.05  # the field's standard (FetchPush, panda-gym, Meta-World push)
DIST_WEIGHT = 1.0  # Gymnasium Pusher's reward_dist_weight
NEAR_WEIGHT = 0.5  # Gymnasium Pusher's reward_near_weight
CTRL_COST_WEIGHT = 0.1  # Gymnasium Pusher's reward_control_weight
PUCK_RADIUS = 0.02  # from the MJCF; tests check it
FINGERTIP_RADIUS = 0.01
# Layout (m from the shoulder). The puck's annulus keeps the contact point behind it reachable
# in every direction; the push line's clearance keeps it off the IK's near-singular centre.
PUCK_MIN_RADIUS, PUCK_MAX_RADIUS = 0.07, 0.16
GOAL_MIN_RADIUS, GOAL_MAX_RADIUS = 0.07, 0.17
PUSH_MIN_DISTANCE, PUSH_MAX_DISTANCE = 0.06, 0.15  # puck-goal at reset (mean ~0.106)
LINE_CLEARANCE = 0.05  # straight puck->goal segment at least this far from the shoulder
OUT_OF_REACH_RADIUS = 0.20  # puck farther than this from the shoulder: episode ends (failure)
MAX_LAYOUT_DRAWS = 10_000  # rejection sampling gives up: the layout settings are infeasible
INIT_QPOS_NOISE = 0.1  # arm start pose noise (rad), as pusher_reach
INIT_QVEL_NOISE = 0.005

OBS_DIM = 18
# Typical magnitude of each observation component; the networks divide by it (see pusher_reach:
# unscaled joint velocities of +-15 rad/s swamp 0.1 m positions in the first layer). The puck's
# velocity reaches ~0.4 m/s under the expert's pushes and more when struck. A fixed constant,
# not data statistics, so every arm of an experiment sees the same.
OBS_SCALE = (1.0, 1.0, 1.0, 1.0, 4.0, 4.0) + (0.1,) * 4 + (0.5, 0.5) + (0.1,) * 6


def _observation_space() -> spaces.Box:
    # finite where physics bounds it: the fingertip lies in the reach disk and the goal in its
    # annulus; the puck's slides are unlimited and the joint velocities are not capped
    inf, r, g = np.inf, REACH, GOAL_MAX_RADIUS
    low = [-1.0] * 4 + [-inf] * 2 + [-r, -r] + [-inf] * 4 + [-g, -g] + [-inf] * 4
    low = np.array(low, dtype=np.float32)
    return spaces.Box(low=low, high=-low, dtype=np.float32)


class PusherPushEnv(ContactEnv):
    """The pusher_push task. Every setting is a keyword argument.

    ``horizon`` is the episode length the out-of-reach penalty counts down from; keep it equal
    to the ``max_episode_steps`` the env is made with (the env itself never truncates).
    """

    def __init__(
        self, model_path: str | os.PathLike | None = None, reward_type: str = "dense",
        terminate_on_success: bool = False, success_radius: float = SUCCESS_RADIUS,
        dist_weight: float = DIST_WEIGHT, near_weight: float = NEAR_WEIGHT,
        ctrl_cost_weight: float = CTRL_COST_WEIGHT, puck_min_radius: float = PUCK_MIN_RADIUS,
        puck_max_radius: float = PUCK_MAX_RADIUS, goal_min_radius: float = GOAL_MIN_RADIUS,
        goal_max_radius: float = GOAL_MAX_RADIUS, push_min_distance: float = PUSH_MIN_DISTANCE,
        push_max_distance: float = PUSH_MAX_DISTANCE, line_clearance: float = LINE_CLEARANCE,
        out_of_reach_radius: float = OUT_OF_REACH_RADIUS, horizon: int = MAX_EPISODE_STEPS,
        init_qpos_noise: float = INIT_QPOS_NOISE, init_qvel_noise: float = INIT_QVEL_NOISE,
        render_mode: str | None = None, width: int = 480, height: int = 480,
        camera_name: str = "top",
    ):  # fmt: skip
        contact.check_reward_type(reward_type)
        if not 0 < success_radius < push_min_distance:
            # a puck starting inside the success disc would be an episode solved at reset
            raise ValueError("need 0 < success_radius < push_min_distance")
        if not (
            0 < puck_min_radius < puck_max_radius < out_of_reach_radius
            and 0 < goal_min_radius < goal_max_radius <= REACH
            and push_min_distance < push_max_distance
            and 0 <= line_clearance < min(puck_min_radius, goal_min_radius)
        ):
            raise ValueError("inconsistent layout: check the radii, distances and clearance")
        contact.check_horizon(horizon)
        path = resolve_model(model_path, "pusher_push.xml")
        noise = (init_qpos_noise, init_qvel_noise)
        self._store_settings(reward_type, terminate_on_success, success_radius, noise)
        self.dist_weight, self.near_weight = float(dist_weight), float(near_weight)
        self.ctrl_cost_weight = float(ctrl_cost_weight)
        self.puck_radii = (float(puck_min_radius), float(puck_max_radius))
        self.goal_radii = (float(goal_min_radius), float(goal_max_radius))
        self.push_distances = (float(push_min_distance), float(push_max_distance))
        self.line_clearance = float(line_clearance)
        self.out_of_reach_radius = float(out_of_reach_radius)
        self.horizon = int(horizon)
        render = {"render_mode": render_mode, "width": width, "height": height}
        self._open(path, FRAME_SKIP, _observation_space(), camera_name, **render)
        self.t = 0  # control steps since reset; read only by the out-of-reach penalty

    def _init_task(self, path: str) -> None:
        m, joints = self.model, self._find_puck()
        goal = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "goal")
        if min(*joints, self._puck, goal) < 0 or m.body_mocapid[goal] < 0:
            raise ValueError(f"{path} is not a pusher_push model (needs puck_x/y slides, a goal)")
        if not np.array_equal(m.jnt_axis[joints], np.eye(3)[:2]):
            # the observation reads the slides' velocities as the puck's world-frame velocity
            raise ValueError(f"{path}: the puck's slides must be along world x and y")
        self._keep_puck(joints)
        self._mocap = int(m.body_mocapid[goal])

    # physics queries (puck, puck_velocity, goal, distance, tip_to_puck): ContactEnv's
    # ---- task ------------------------------------------------------------------------------
    def _annulus(self, radii: tuple[float, float]) -> np.ndarray:
        # uniform over the annulus' area: r = sqrt(U(r_min^2, r_max^2))
        r = np.sqrt(self.np_random.uniform(radii[0] ** 2, radii[1] ** 2))
        phi = self.np_random.uniform(-np.pi, np.pi)
        return np.array([r * np.cos(phi), r * np.sin(phi)])

    def _layout(self) -> tuple[np.ndarray, np.ndarray]:
        """Puck and goal by rejection sampling (about 1 in 3.4 draws is kept by default)."""
        for _ in range(MAX_LAYOUT_DRAWS):
            puck, goal = self._annulus(self.puck_radii), self._annulus(self.goal_radii)
            d = np.linalg.norm(goal - puck)
            if not self.push_distances[0] <= d <= self.push_distances[1]:
                continue
            # the shoulder's distance to the segment puck -> goal
            s = np.clip(-puck @ (goal - puck) / d**2, 0.0, 1.0)
            if np.linalg.norm(puck + s * (goal - puck)) >= self.line_clearance:
                return puck, goal
        raise ValueError("the layout settings admit (almost) no puck-goal layout")

    def reset_model(self) -> np.ndarray:
        puck, goal = self._layout()
        self.data.mocap_pos[self._mocap, :2] = goal
        qpos, qvel = contact.noisy_arm_state(self)
        return self._start(qpos, qvel, puck)

    def _get_obs(self) -> np.ndarray:
        return np.concatenate(self._puck_obs_parts()).astype(np.float32)

    def _metrics(self) -> dict:
        d, near = self.distance(), self.tip_to_puck()
        # fixed weights, not the reward's: an intervener's signal should not move with them
        progress = d + NEAR_WEIGHT / DIST_WEIGHT * near
        return contact.contact_metrics(d, self.success_radius, {"tip_to_puck": near}, progress)

    def step(self, action):
        # the out-of-reach penalty is the return of staying stuck: see the module docstring
        return self._puck_step(action, (self.dist_weight, self.near_weight, self.ctrl_cost_weight))


# Samples-to-threshold line: eval mean final puck-goal distance below the success radius, which
# only a policy that succeeds on most episodes reaches. Chosen before any online run, from the
# calibration alone: random 0.13 m, the clone of 60 expert episodes 0.08-0.095 m (it does not
# clear it), the expert 0.002 m.
THRESHOLD = 0.05
# the contact preset: the sparse push and the contact tasks run it (measured there at UTD 2)
RECOMMENDED = {
    "utd": 2, "actor_objective": "sac_bc", "gamma": 0.97, "symmetric": True, "layer_norm": True,
    "interventions": True,
}  # fmt: skip
# the dense push's preset, what a plain `hilserl run --env pusher_push` runs: ten critic steps
# per sample (beat UTD 2 on training seeds 0-4, held on seeds 5-9), in bf16 on the eager update
# where the CPU has bf16 natively, else in float32 on the compiled update (docs/studies/push.md,
# "The push preset")
PUSH_RECOMMENDED = {**RECOMMENDED, "utd": 10, "update": "auto", "precision": "auto"}
# 20,000 online samples per arm. Validation: 50 episodes per evaluation, the checkpoint chosen by
# success (the metric breaking ties); test: 100 episodes per reported rate, so a 95 % interval on
# one seed's success is about +-0.1 (30 episodes gave +-0.17). The contact tasks share them.
BUDGETS = Budgets(hil_steps=20_000, scratch_steps=20_000, eval_interval=2_000, eval_episodes=50,
                  test_episodes=100)  # fmt: skip
SELECT = "success"
_PUSH = {
    "entry_point": "hilserl.tasks.pusher_push:PusherPushEnv",
    "max_episode_steps": MAX_EPISODE_STEPS,
    "expert": "scripted_expert.push:PushExpert",
    "threshold": THRESHOLD,
    "success_radius": SUCCESS_RADIUS,
    "metric": "distance",
    "progress": "progress_cost",  # the puck-goal distance alone is flat through the approach
    "obs_scale": OBS_SCALE,
    "budgets": BUDGETS,
    "select": SELECT,
    # `benchmarks/push_calibration.py`; `hilserl tasks --measure N` re-measures (tested)
    "calibration": {"random_final": 0.1298, "expert_final": 0.0021, "bc60_success": 0.31},
    # measured on seeds 0-2 (docs/studies/push.md); a plain `hilserl run --env` runs it
    "recommended": RECOMMENDED,  # the dense push's own is PUSH_RECOMMENDED (SPEC below)
    "default_preset": "recommended",
    "rewards": {
        "dense": {"reward_type": "dense", "terminate_on_success": False},
        "sparse": {"reward_type": "sparse", "terminate_on_success": True},
    },
    "success_termination": "terminate_on_success",
}  # fmt: skip
SPEC = TaskSpec(
    name="pusher_push",
    env_id=ENV_ID,
    kwargs={"reward_type": "dense"},
    description="push a puck onto a goal; dense reward (Gymnasium Pusher's terms)",
    tags=("medium", "dense", "contact"),
    **{**_PUSH, "recommended": PUSH_RECOMMENDED},
)
# HIL-SERL's setting: reward 1 on success, the episode ends there (as gym-hil's sim tasks)
SPARSE_SPEC = TaskSpec(
    name="pusher_push_sparse",
    env_id="hilserl/PusherPushSparse-v0",
    kwargs={"reward_type": "sparse", "terminate_on_success": True},
    description="pusher_push with sparse reward, terminating on success",
    tags=("hard", "sparse", "contact"),
    **_PUSH,
)
