"""pusher_precise: the 2-link arm must push a puck onto a goal and leave it within 2 cm of it.

pusher_push's task, held to the precision of a placement rather than a push: the success radius
is 0.02 m (the puck's own radius) instead of the field's usual 0.05 m. The env is
``PusherPushEnv`` over its own model, ``assets/pusher_precise.xml`` (push's, integrated with
Euler so that the test of no motion before contact is exact); layout, observation (18), action,
reward terms, ``info`` keys and the out-of-reach ending are push's, documented in
``hilserl.tasks.pusher_push``. Because this task shares that code, a change to push's dynamics or
reward bumps this task's ``-vN`` as well as push's.

What makes it hard: the last centimetres. Getting the puck near the goal is push; stopping it
on the goal takes a slow, well-aimed final approach. An imitation of the expert that is good
enough to push is not good enough to place: a clone of 60 expert episodes succeeds 0.31 on
pusher_push at 0.05 m and 0.08 here (see ``SPEC.calibration``); random play 0.0125.

``info["distance"]`` is the graded metric and success is ``distance < success_radius``;
``info["progress_cost"]`` is push's progress signal for the intervener.
"""

from __future__ import annotations

import os

from hilserl.tasks.contact import contact_spec

# push's MAX_EPISODE_STEPS and OBS_SCALE are this task's too (contact_spec reads them here)
from hilserl.tasks.pusher_push import MAX_EPISODE_STEPS, OBS_SCALE, PusherPushEnv  # noqa: F401

__all__ = ["ENV_ID", "SPEC", "SUCCESS_RADIUS", "PusherPreciseEnv"]

ENV_ID = "hilserl/PusherPrecise-v0"
# the puck's own radius: the puck's centre must end on the goal's footprint of a puck
SUCCESS_RADIUS = 0.02


class PusherPreciseEnv(PusherPushEnv):
    """pusher_push over ``assets/pusher_precise.xml`` with a 0.02 m success radius; every other
    keyword argument is ``PusherPushEnv``'s."""

    def __init__(
        self,
        model_path: str | os.PathLike | None = None,
        success_radius: float = SUCCESS_RADIUS,
        **kwargs,
    ):
        if model_path is None:
            from hilserl.tasks.arm2link import asset_path

            model_path = asset_path("pusher_precise.xml")
        super().__init__(model_path=model_path, success_radius=success_radius, **kwargs)


THRESHOLD = SUCCESS_RADIUS  # samples-to-threshold: eval mean final distance below the radius
# progress: push's (the distance alone is flat through the approach). Calibration: `python -m
# hilserl.tasks.calibration pusher_precise --bc` (hilserl.tasks.calibration.measure with its
# defaults): expert and uniform random on 400 fresh layouts each (seeds 6,000,000+, 6,500,000+),
# the clone of 60 expert episodes the mean of training seeds 0-2 (0.10, 0.05, 0.10) on 100
# layouts (4,000,000+); the expert's median time to success is 52 steps. Measured with mujoco
# 4.0.1 and torch 2.13 (CPU, one thread) before any online run.
SPEC = contact_spec(
    PusherPreciseEnv, "scripted_expert.pusher_precise:PreciseExpert",
    description="push a puck onto a goal to within 2 cm (the puck's radius); dense reward",
    calibration={"expert_success": 1.0, "expert_final": 0.00242, "random_success": 0.0125,
                 "random_final": 0.1295, "bc60_success": 0.0833}, tags=("hard", "dense", "contact"),
)  # fmt: skip
