"""The pusher_track expert: the push expert aimed where the goal will be, then IK + joint PD.

Stateless, observation-only and batched. pusher_track's goal circles the shoulder; the expert
replaces the goal in the observation by where it will be once the puck can get there (the goal
plus its velocity times a lead of ``LEAD`` seconds and ``PER_METRE`` seconds per metre the puck
still has to go: a straight-line extrapolation of the circle) and acts as the push expert does on
push's 18 components (``scripted_expert.push`` documents its rules). Once the puck is there the
goal is still moving, so the lead point moves on ahead of it and the expert keeps pushing it
along: a stop-and-go push that keeps the puck within a few centimetres of the goal.

On 400 tuning layouts (9,000,000+) it succeeds 0.9975; the push expert aiming at the goal's
present position succeeds 0.9075 there, and with a fixed lead of 0.3 s (no term per metre)
0.975.
"""

from __future__ import annotations

import numpy as np

from scripted_expert.push import PushExpert

__all__ = ["LEAD", "PER_METRE", "TrackExpert"]

LEAD = 0.2  # (s)
PER_METRE = 4.0  # (s/m): the expert pushes the puck at about 0.25 m/s
_GOAL, _GOAL_TO_PUCK, _GOAL_VELOCITY = slice(12, 14), slice(16, 18), slice(18, 20)


class TrackExpert(PushExpert):
    """``act(obs) -> action`` for one observation (20,) or a batch (N, 20)."""

    def __init__(self, lead: float = LEAD, per_metre: float = PER_METRE, **kwargs):
        super().__init__(**kwargs)
        self.lead, self.per_metre = float(lead), float(per_metre)

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        obs = np.array(obs, dtype=np.float64)  # a copy: the goal is overwritten below
        dist = np.linalg.norm(obs[..., _GOAL_TO_PUCK], axis=-1, keepdims=True)
        obs[..., _GOAL] += (self.lead + self.per_metre * dist) * obs[..., _GOAL_VELOCITY]
        return super().act(obs[..., :18], deterministic)

    __call__ = act
