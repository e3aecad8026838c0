"""The pusher_dial expert: plan a fingertip target on the bar's arc, then IK + joint PD.

Stateless, observation-only and batched, like the push expert. The bar must turn by the angle
error ``e = target - bar``; pushing its handle (0.045 m out) from the side opposite to the turn
does it. Each step, per row:

1. **push** when the fingertip is beside the handle on the pushing side: the waypoint is the
   contact point on the bar as it will be a few cm of arc further round (no further than the
   target), so the fingertip follows the arc the handle moves on; the lead shrinks while the
   fingertip is short of the bar, so it arrives gently (the soft contact lets it in by about
   its speed times the contact's time constant);
2. otherwise **approach** the pre-push point, a little off the handle on the pushing side;
3. **go round an end** of the bar when the straight path there would cross it: head for a
   point on a circle round the nearer end, stepping round it on the side away from the bar;
4. **route round the shoulder** when the path passes its near-singular centre (the push
   expert's rule);
5. **hold** once the bar is within 2 mm of arc of the target.

The fingertip then chases a carrot at most ``CARROT`` along the line to the waypoint, as the push
expert does.
"""

from __future__ import annotations

import numpy as np

from hilserl.tasks.pusher_dial import BAR_LENGTH, BAR_RADIUS, FINGERTIP_RADIUS, HANDLE
from scripted_expert.kinematics import KD, KP, ik, joint_angles, joint_pd
from scripted_expert.push import ROUTE_RADIUS, ROUTE_STEP, SHOULDER_CLEARANCE, _closest

__all__ = ["DialExpert"]

# pusher_dial's observation layout
_QVEL, _TIP, _PIVOT, _BAR, _ERR = slice(4, 6), slice(6, 8), slice(8, 10), slice(10, 12), (15, 16)

CONTACT = BAR_RADIUS + FINGERTIP_RADIUS  # centre distance at contact (m)
STANDOFF = 0.012  # pre-push point this far off the contact point (m)
PUSH_LEAD = 0.03  # push waypoint this much arc ahead of the contact point (m)
ALIGN_TOL = 0.012  # along-bar offset from the handle still counted as at it (m)
CLEARANCE = CONTACT + 0.008  # a path closer than this to the bar would clip it (m)
END_RADIUS = CONTACT + 0.02  # circle the fingertip goes round an end of the bar on (m)
END_STEP = 0.6  # angle stepped round that circle per waypoint (rad)
END_MIN_RADIUS, END_MAX_RADIUS = 0.07, 0.16  # a free end outside these is not gone round (m)
# a waypoint this close to straight across the shoulder is routed counter-clockwise round it: the
# shorter way flips sign there, and the fingertip chattered between the two on a tuning seed
OPPOSITE = 0.5  # (rad)
CARROT = 0.15  # the fingertip chases a point at most this far ahead (m)
SOFT_GAIN = 2.0  # lead lost per metre the fingertip is short of the bar
SOFT_LEAD = 0.005  # the least lead: what carries the fingertip into contact (m)
HOLD_TOL = 0.002  # bar's end this close (arc) to the target: stop and hold (m)


def _rows(a: np.ndarray) -> np.ndarray:
    return a[..., None]


def _polar(r, angle) -> np.ndarray:
    return np.stack([r * np.cos(angle), r * np.sin(angle)], axis=-1)


def _angle(v: np.ndarray) -> np.ndarray:
    return np.arctan2(v[..., 1], v[..., 0])


def _round_end(tip, end, bar_dir, wanted) -> np.ndarray:
    """A waypoint on the circle round ``end`` (the bar leaving it along ``bar_dir``), stepping
    from the fingertip towards ``wanted`` the way that does not cross the bar."""
    rel = tip - end
    here = _angle(rel)
    base = _angle(bar_dir)
    # angles measured from the bar in [0, 2 pi): the bar is at 0 = 2 pi, so their difference
    # turns round the free side of the end, never through the bar
    a_here = (here - base) % (2 * np.pi)
    a_want = (_angle(wanted - end) - base) % (2 * np.pi)
    delta = a_want - a_here
    dist = np.linalg.norm(rel, axis=-1)
    tangent = np.arccos(np.clip(END_RADIUS / np.maximum(dist, 1e-9), 0.0, 1.0))
    turn = np.sign(delta) * np.minimum(np.abs(delta), tangent + END_STEP)
    return end + _polar(np.full_like(here, END_RADIUS), here + turn)


def round_shoulder(tip: np.ndarray, waypoint: np.ndarray) -> np.ndarray:
    """The push expert's step round the shoulder (its bearing, ``ROUTE_STEP`` at a time), going
    counter-clockwise when the waypoint is nearly opposite (within ``OPPOSITE``)."""
    here = _angle(tip)
    delta = (_angle(waypoint) - here + np.pi) % (2 * np.pi) - np.pi
    way = np.where(np.abs(delta) > np.pi - OPPOSITE, 1.0, np.sign(delta))
    turn = way * np.minimum(np.abs(delta), ROUTE_STEP)
    r = np.maximum(np.maximum(np.linalg.norm(tip, axis=-1), np.linalg.norm(waypoint, axis=-1)),
                   ROUTE_RADIUS)  # fmt: skip
    return _polar(r, here + turn)


class DialExpert:
    """``act(obs) -> action`` for one observation (21,) or a batch (N, 21)."""

    def __init__(self, kp: float = KP, kd: float = KD, elbow: int = 1):
        if elbow not in (-1, 1):
            raise ValueError("elbow must be +1 or -1")
        self.kp, self.kd, self.elbow = float(kp), float(kd), elbow

    def waypoint(self, tip, pivot, bar, err) -> np.ndarray:
        """Where the fingertip heads next (rules 1-5 of the module docstring). ``bar``: the bar's
        unit direction; ``err``: the angle error target - bar (rad)."""
        e = bar
        n = np.stack([-e[..., 1], e[..., 0]], axis=-1)
        theta = _angle(e)
        turn = np.where(err >= 0, 1.0, -1.0)  # +1: the bar must turn counter-clockwise
        side = -turn  # the fingertip pushes from this side (along n)
        rel = tip - pivot
        u, v = np.sum(rel * e, -1), np.sum(rel * n, -1)
        beside = (side * v > 0.6 * CONTACT) & (np.abs(u - HANDLE) < ALIGN_TOL)
        gap = np.maximum(side * v - CONTACT, 0.0)
        lead = np.maximum(PUSH_LEAD - SOFT_GAIN * gap, SOFT_LEAD)
        ahead = theta + turn * np.minimum(lead, np.abs(err) * HANDLE) / HANDLE
        e2 = _polar(np.ones_like(ahead), ahead)
        n2 = np.stack([-e2[..., 1], e2[..., 0]], axis=-1)
        push = pivot + HANDLE * e2 + _rows(side * CONTACT) * n2
        pre = pivot + HANDLE * e + _rows(side * (CONTACT + STANDOFF)) * n
        # does the straight path to the pre-push point cross the bar or pass close to an end?
        v_pre = side * (CONTACT + STANDOFF)
        crosses_line = v * side < 0
        u_cross = u + (HANDLE - u) * v / np.where(crosses_line, v - v_pre, 1.0)
        crosses = crosses_line & (u_cross > 0.0) & (u_cross < BAR_LENGTH)
        tip_end = pivot + BAR_LENGTH * e
        near_pivot, near_end = _closest(pivot, tip, pre)[0], _closest(tip_end, tip, pre)[0]
        blocked = crosses | (np.minimum(near_pivot, near_end) < CLEARANCE)
        free_end = np.where(crosses, u_cross > BAR_LENGTH / 2, near_end < near_pivot)
        # never round a free end near the shoulder's centre or the reach's rim: the circle there
        # leaves the workspace the IK handles well (the pivot's circle never does)
        r_end = np.linalg.norm(tip_end, axis=-1)
        free_end &= (r_end > END_MIN_RADIUS) & (r_end < END_MAX_RADIUS)
        end = np.where(_rows(free_end), tip_end, pivot)
        away = np.where(_rows(free_end), -e, e)  # the bar leaves the chosen end this way
        around = _round_end(tip, end, away, pre)
        approach = np.where(_rows(blocked), around, pre)
        gap0, s = _closest(np.zeros_like(tip), tip, approach)
        passes = (gap0 < SHOULDER_CLEARANCE) & (s > 0.0) & (s < 1.0)
        approach = np.where(_rows(passes), round_shoulder(tip, approach), approach)
        way = np.where(_rows(beside), push, approach)
        return np.where(_rows(np.abs(err) * BAR_LENGTH < HOLD_TOL), tip, way)

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        tip = obs[..., _TIP]
        err = np.arctan2(obs[..., _ERR[0]], obs[..., _ERR[1]])
        step = self.waypoint(tip, obs[..., _PIVOT], obs[..., _BAR], err) - tip
        scale = np.minimum(1.0, CARROT / np.maximum(np.linalg.norm(step, axis=-1), 1e-9))
        q_target = ik(tip + step * _rows(scale), self.elbow)
        return joint_pd(q_target, joint_angles(obs), obs[..., _QVEL], self.kp, self.kd)

    __call__ = act
