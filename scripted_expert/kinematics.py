"""Closed-form kinematics of the 2-link arm and the joint PD law every scripted expert shares.

The elbow branch is a parameter, not a choice made per call: experts fix it (``elbow=+1``,
q1 >= 0) so their actions stay smooth in the observation, which is what makes them learnable by
behaviour cloning (picking the closest branch flips exactly where episodes start).
"""

from __future__ import annotations

import numpy as np

from hilserl.tasks.arm2link import ELBOW_LIMIT, LINK1, LINK2

__all__ = ["KD", "KP", "fk", "ik", "joint_angles", "joint_pd", "wrap_angle"]

# PD gains in action units (gear 200, armature 1): closed loop q'' = 200 kp e - (200 kd + 1) q',
# wn = sqrt(200 kp) ~ 14 rad/s and damping ratio ~ 0.9: settled by mid-episode on 200 reach seeds
# while saturating on only ~3% of steps (stiffer gains saturate more, which is harder to clone).
KP = 1.0
KD = 0.12


def joint_angles(obs: np.ndarray) -> np.ndarray:
    """Joint angles (..., 2) from an arm task's observation, which starts ``cos q, sin q``."""
    return np.arctan2(obs[..., 2:4], obs[..., 0:2])


def fk(q: np.ndarray) -> np.ndarray:
    """Fingertip position (..., 2) of joint angles (..., 2)."""
    q0, q01 = q[..., 0], q[..., 0] + q[..., 1]
    x = LINK1 * np.cos(q0) + LINK2 * np.cos(q01)
    y = LINK1 * np.sin(q0) + LINK2 * np.sin(q01)
    return np.stack([x, y], axis=-1)


def ik(target: np.ndarray, elbow: int = 1) -> np.ndarray:
    """Closed-form 2-link IK: joint angles (..., 2) placing the fingertip at ``target`` (..., 2).

    Law of cosines for the elbow, then the shoulder as the target's bearing minus the forearm's
    offset angle. Unreachable targets are clamped to the nearest reachable radius; the elbow angle
    is clamped to the hinge's range.
    """
    x, y = target[..., 0], target[..., 1]
    c = (x * x + y * y - LINK1**2 - LINK2**2) / (2 * LINK1 * LINK2)
    q1 = elbow * np.minimum(np.arccos(np.clip(c, -1.0, 1.0)), ELBOW_LIMIT)
    q0 = np.arctan2(y, x) - np.arctan2(LINK2 * np.sin(q1), LINK1 + LINK2 * np.cos(q1))
    return np.stack([q0, q1], axis=-1)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped into [-pi, pi)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def joint_pd(
    q_target: np.ndarray, q: np.ndarray, qd: np.ndarray, kp: float = KP, kd: float = KD
) -> np.ndarray:
    """Motor commands (..., 2) in [-1, 1], float32, driving joints ``q`` towards ``q_target``."""
    err = q_target - q
    # the shoulder turns freely, so take the short way round; the elbow is limited, so its
    # error is taken as is (wrapping it could drive the elbow through its stop)
    err[..., 0] = wrap_angle(err[..., 0])
    action = kp * err - kd * qd
    return np.clip(action, -1.0, 1.0).astype(np.float32)
