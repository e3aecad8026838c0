"""The pusher_push expert: plan a fingertip target from the observation, then IK + joint PD.

Stateless and observation-only, like the reach expert, and batched: every rule below is a
vectorised choice per row. Each step it picks a waypoint for the fingertip:

1. **push** when the fingertip is behind the puck on the puck -> goal line: the waypoint is the
   contact point moved a few cm along the line (no farther than the goal). The line is recomputed
   every step, so a puck that drifts off it re-centres. The lead shrinks while the fingertip is
   still short of the puck, so it arrives gently: MuJoCo's soft contact lets a fingertip in at
   roughly its speed times the contact's time constant (worst penetration 1.8 mm -> 1.0 mm).
2. otherwise **approach** the pre-push point, a little behind the contact point on that line;
3. **orbit** the puck when the straight path there would clip it: head for a point on a circle
   around the puck, tangent from afar and stepping round it once close;
4. **route round the shoulder** when the straight path passes through its hole or near-singular
   rim: there the fixed-elbow IK turns a small fingertip move into a large shoulder swing.

The fingertip then chases a carrot at most ``CARROT`` along the straight line to the waypoint:
long transits stay near the line the checks assumed, and the fingertip arrives at the puck no
faster than a push (without it: 0.995 success and 2.7 mm worst penetration, not 1.000 and
1.0 mm).

Measured on 400 tuning seeds (9,000,000+; the tests and the calibration use others): without
the orbit 0.77 success at 0.05 m, with everything 1.00. The SPEC's prototype needed all four
rules (a straight-line version reached 52 %); here the re-routing never changed an outcome on
those seeds, and is kept for the paths it exists for.
"""

from __future__ import annotations

import numpy as np

from hilserl.tasks.pusher_push import FINGERTIP_RADIUS, PUCK_RADIUS
from scripted_expert.kinematics import KD, KP, ik, joint_angles, joint_pd, wrap_angle

__all__ = ["PushExpert"]

# pusher_push's observation layout
_QVEL, _TIP, _PUCK, _GOAL = slice(4, 6), slice(6, 8), slice(8, 10), slice(12, 14)

CONTACT = PUCK_RADIUS + FINGERTIP_RADIUS  # centre distance at contact (m)
STANDOFF = 0.015  # pre-push point this far behind the contact point (m)
PUSH_LEAD = 0.03  # push waypoint this far ahead of the contact point (m)
ALIGN_TOL = 0.012  # lateral offset from the line still counted as behind the puck (m)
CLEARANCE = CONTACT + 0.008  # a path closer than this to the puck's centre would clip it (m)
ORBIT_RADIUS = CONTACT + 0.02  # circle the fingertip travels round the puck on (m)
ORBIT_STEP = 0.5  # angle stepped round the orbit per waypoint (rad)
# A straight path through the shoulder's hole (the elbow's 3.0 rad stop leaves r < 0.018 m
# unreachable) or its near-singular rim is re-routed round it. Only those: re-routing every path
# within 0.06 m (radius 0.09) cost 0.025 of success at 0.02 m on 400 tuning seeds: slow detours.
SHOULDER_CLEARANCE = 0.03  # (m)
ROUTE_RADIUS = 0.05  # radius the re-routed path keeps at least (m)
ROUTE_STEP = 0.6  # bearing stepped round the shoulder per waypoint (rad)
CARROT = 0.15  # the fingertip chases a point at most this far ahead (m)
SOFT_GAIN = 2.0  # lead lost per metre the fingertip is short of the contact point
SOFT_LEAD = 0.005  # the least lead: what carries the fingertip into contact (m)
HOLD_TOL = 0.002  # puck this close to the goal: stop and hold (m)


def _rows(a: np.ndarray) -> np.ndarray:
    return a[..., None]


def _norm(v: np.ndarray) -> np.ndarray:
    return np.linalg.norm(v, axis=-1)


def _polar(r: np.ndarray, angle: np.ndarray) -> np.ndarray:
    return np.stack([r * np.cos(angle), r * np.sin(angle)], axis=-1)


def _closest(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from points ``p`` to segments ``a -> b`` (all (..., 2)), and where along the
    segment (0 at ``a``, 1 at ``b``) the closest point lies."""
    ab = b - a
    s = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0.0, 1.0)
    return _norm(a + _rows(s) * ab - p), s


def _orbit(tip: np.ndarray, puck: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """A waypoint on the orbit circle, round the puck from the fingertip towards ``wanted``."""
    rel = tip - puck
    here = np.arctan2(rel[..., 1], rel[..., 0])
    delta = wrap_angle(np.arctan2(wanted[..., 1], wanted[..., 0]) - here)
    # from afar, the tangent point (the straight line to it grazes the circle), then a step on
    tangent = np.arccos(np.clip(ORBIT_RADIUS / np.maximum(_norm(rel), 1e-9), 0.0, 1.0))
    turn = np.sign(delta) * np.minimum(np.abs(delta), tangent + ORBIT_STEP)
    return puck + _polar(np.full_like(here, ORBIT_RADIUS), here + turn)


def _round_shoulder(tip: np.ndarray, waypoint: np.ndarray) -> np.ndarray:
    """A waypoint stepping round the shoulder from the fingertip's bearing to the waypoint's."""
    here = np.arctan2(tip[..., 1], tip[..., 0])
    delta = wrap_angle(np.arctan2(waypoint[..., 1], waypoint[..., 0]) - here)
    turn = np.sign(delta) * np.minimum(np.abs(delta), ROUTE_STEP)
    r = np.maximum(np.maximum(_norm(tip), _norm(waypoint)), ROUTE_RADIUS)
    return _polar(r, here + turn)


def push_plan(tip, puck, line):
    """Rules 1-3 along ``line`` (the puck's way to its target): ``(|line|, behind, push point,
    approach point)``: behind the puck and aligned, push; else approach the pre-push point,
    orbiting the puck where the straight path would clip it."""
    dist = _norm(line)
    u = line / _rows(np.maximum(dist, 1e-9))
    rel = tip - puck
    along = np.sum(rel * u, -1)
    n = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    lateral = np.sum(rel * n, -1)
    behind = (along < -0.6 * CONTACT) & (np.abs(lateral) < ALIGN_TOL)
    gap = np.maximum(-along - CONTACT, 0.0)
    lead = np.maximum(PUSH_LEAD - SOFT_GAIN * gap, SOFT_LEAD)
    push = puck + _rows(np.minimum(lead, dist) - CONTACT) * u
    pre = puck - (CONTACT + STANDOFF) * u
    clips = _closest(puck, tip, pre)[0] < CLEARANCE
    approach = np.where(_rows(clips), _orbit(tip, puck, pre - puck), pre)
    return dist, behind, push, approach


class PushExpert:
    """``act(obs) -> action`` for one observation (18,) or a batch (N, 18)."""

    def __init__(self, kp: float = KP, kd: float = KD, elbow: int = 1):
        if elbow not in (-1, 1):
            raise ValueError("elbow must be +1 or -1")
        self.kp, self.kd, self.elbow = float(kp), float(kd), elbow

    def waypoint(self, tip: np.ndarray, puck: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Where the fingertip heads next (rules 1-4 of the module docstring)."""
        dist, behind, push, approach = push_plan(tip, puck, goal - puck)
        # only a path that passes the shoulder is re-routed, not one that ends near it (a
        # pre-push point can be close in); pushes keep their line (>= 0.05 m off by the layout)
        gap, s = _closest(np.zeros_like(tip), tip, approach)
        passes = (gap < SHOULDER_CLEARANCE) & (s > 0.0) & (s < 1.0)
        approach = np.where(_rows(passes), _round_shoulder(tip, approach), approach)
        way = np.where(_rows(behind), push, approach)
        return np.where(_rows(dist < HOLD_TOL), tip, way)

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        tip = obs[..., _TIP]
        step = self.waypoint(tip, obs[..., _PUCK], obs[..., _GOAL]) - tip
        carrot = tip + step * _rows(np.minimum(1.0, CARROT / np.maximum(_norm(step), 1e-9)))
        q_target = ik(carrot, self.elbow)
        return joint_pd(q_target, joint_angles(obs), obs[..., _QVEL], self.kp, self.kd)

    __call__ = act
