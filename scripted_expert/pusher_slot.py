"""The pusher_slot expert: the push expert's plan with the wall in it, then IK + joint PD.

Stateless, observation-only and batched, like the push expert. Per row, each step:

1. **pick the leg**: while the puck is not yet well past the wall, its subgoal is the exit point
   ``X``, on the slot's axis 6 cm beyond the wall's line (the puck starts in a cone before the
   slot, so the straight push to ``X`` threads it through with 1 cm to spare a side); once the
   puck is past, the subgoal is the goal;
2. **push** the puck towards the subgoal as the push expert does (approach the pre-push point
   behind it, orbit it when the straight path would clip it, push along the recomputed line);
3. **go through the slot**: a fingertip path that would cross the wall's line outside the slot
   is replaced by a staging point before the slot, on the fingertip's side, and from there by
   the one on the other side, so the fingertip never presses on the wall;
4. **route round the shoulder** when the path passes its near-singular centre, as the push
   expert does, but always on the fingertip's side of the wall (the wall runs through the
   shoulder, so the shorter way round can be the blocked one).

The fingertip then chases a carrot at most ``CARROT`` along the line to the waypoint.
"""

from __future__ import annotations

import numpy as np

from hilserl.tasks.pusher_slot import (
    FINGERTIP_RADIUS,
    PUCK_RADIUS,
    SLOT_WIDTH,
    WALL_HALF_THICKNESS,
)
from scripted_expert.kinematics import KD, KP, ik, joint_angles, joint_pd
from scripted_expert.push import (
    CARROT,
    HOLD_TOL,
    ROUTE_RADIUS,
    ROUTE_STEP,
    SHOULDER_CLEARANCE,
    _closest,
    push_plan,
)

__all__ = ["SlotExpert"]

# pusher_slot's observation layout
_QVEL, _TIP, _PUCK, _GOAL = slice(4, 6), slice(6, 8), slice(8, 10), slice(12, 14)
_SLOT, _NORMAL = slice(18, 20), slice(20, 22)

EXIT = 0.06  # the exit point's distance past the wall's line (m): the puck's edge 2.8 cm clear
NEAR_SLOT = 0.03  # (m)
PAST = 0.05  # the puck is past the wall once this far beyond its line (m)
STAGE = 0.035  # staging points this far either side of the slot's centre (m)
# a fingertip path may cross the wall's line this far from the slot's centre: the sphere clears
# the slot's edges by 6 mm
CORRIDOR = SLOT_WIDTH / 2 - FINGERTIP_RADIUS - 0.006
# the fingertip counts as in the slot's mouth, and goes straight on through (m)
MOUTH = STAGE + WALL_HALF_THICKNESS


def _rows(a: np.ndarray) -> np.ndarray:
    return a[..., None]


def _norm(v: np.ndarray) -> np.ndarray:
    return np.linalg.norm(v, axis=-1)


def _polar(r, angle) -> np.ndarray:
    return np.stack([r * np.cos(angle), r * np.sin(angle)], axis=-1)


def _dot(a, b) -> np.ndarray:
    return np.sum(a * b, -1)


def through_slot(tip, way, slot, normal) -> np.ndarray:
    """Rule 3: the waypoint, or a staging point when the path would cross the wall."""
    along = slot / _rows(_norm(slot))
    s_tip, s_way = _dot(tip - slot, normal), _dot(way - slot, normal)
    l_tip, l_way = _dot(tip - slot, along), _dot(way - slot, along)
    crosses = np.sign(s_tip) != np.sign(s_way)
    frac = s_tip / np.where(crosses, s_tip - s_way, 1.0)
    blocked = crosses & (np.abs(l_tip + frac * (l_way - l_tip)) > CORRIDOR)
    side = np.where(s_tip < 0, -1.0, 1.0)
    in_mouth = (np.abs(l_tip) < CORRIDOR) & (np.abs(s_tip) < MOUTH)
    stage = slot + _rows(np.where(in_mouth, -side, side) * STAGE) * normal
    return np.where(_rows(blocked), stage, way)


def round_shoulder(tip, way, slot) -> np.ndarray:
    """Rule 4: a step round the shoulder that keeps to the fingertip's side of the wall."""
    wall = np.arctan2(slot[..., 1], slot[..., 0])
    a_tip = (np.arctan2(tip[..., 1], tip[..., 0]) - wall) % (2 * np.pi)
    a_way = (np.arctan2(way[..., 1], way[..., 0]) - wall) % (2 * np.pi)
    # not wrapped: on one side of the wall both lie in (0, pi) or both in (pi, 2 pi), so the
    # step never crosses the wall's bearing (0) nor its inner segment's (pi)
    delta = a_way - a_tip
    turn = np.sign(delta) * np.minimum(np.abs(delta), ROUTE_STEP)
    r = np.maximum(np.maximum(_norm(tip), _norm(way)), ROUTE_RADIUS)
    return _polar(r, np.arctan2(tip[..., 1], tip[..., 0]) + turn)


class SlotExpert:
    """``act(obs) -> action`` for one observation (22,) or a batch (N, 22)."""

    def __init__(self, kp: float = KP, kd: float = KD, elbow: int = 1):
        if elbow not in (-1, 1):
            raise ValueError("elbow must be +1 or -1")
        self.kp, self.kd, self.elbow = float(kp), float(kd), elbow

    def waypoint(self, tip, puck, goal, slot, normal) -> np.ndarray:
        along_wall = slot / _rows(_norm(slot))
        s_puck, l_puck = _dot(puck - slot, normal), _dot(puck - slot, along_wall)
        # past the wall: well beyond its line, or beyond its far face and beside it (not in the
        # slot's mouth; a puck pushed along the wall towards its goal can drift back under PAST)
        beside = (s_puck > PUCK_RADIUS + WALL_HALF_THICKNESS) & (np.abs(l_puck) > SLOT_WIDTH / 2)
        past = (s_puck > PAST) | beside
        # the exit point on the line from the puck through the slot's centre, which stays put
        # while the puck travels that line; the slope is frozen near the slot, where it is 0/0
        slope = np.clip(l_puck / np.maximum(-s_puck, NEAR_SLOT), -0.6, 0.6)
        exit_point = slot + EXIT * (normal - _rows(slope) * along_wall)
        target = np.where(_rows(past), goal, exit_point)
        dist, behind, push, approach = push_plan(tip, puck, target - puck)
        approach = through_slot(tip, approach, slot, normal)
        gap, s = _closest(np.zeros_like(tip), tip, approach)
        passes = (gap < SHOULDER_CLEARANCE) & (s > 0.0) & (s < 1.0)
        approach = np.where(_rows(passes), round_shoulder(tip, approach, slot), approach)
        way = np.where(_rows(behind), push, approach)
        hold = past & (dist < HOLD_TOL)
        return np.where(_rows(hold), tip, way)

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        tip = obs[..., _TIP]
        way = self.waypoint(tip, obs[..., _PUCK], obs[..., _GOAL], obs[..., _SLOT],
                            obs[..., _NORMAL])  # fmt: skip
        step = way - tip
        carrot = tip + step * _rows(np.minimum(1.0, CARROT / np.maximum(_norm(step), 1e-9)))
        q_target = ik(carrot, self.elbow)
        return joint_pd(q_target, joint_angles(obs), obs[..., _QVEL], self.kp, self.kd)

    __call__ = act
