"""The analytic-IK expert: the offline stand-in for a human teleoperator.

It reads only the observation (so it works through any gymnasium wrapper), solves the 2-link
inverse kinematics in closed form for the target, and drives the joints there with a PD law whose
output is clipped to the action space.

Learnability is a design goal, not an afterthought: its transitions are the corrections a policy
is cloned from. The elbow branch is therefore **fixed** (``elbow=+1``: q1 >= 0). Picking the branch
closest to the current pose flips exactly where every episode starts (q1 near 0), which makes the
expert's action discontinuous in the observation; on Reacher-v5 that halves what behaviour cloning
recovers from 60 episodes (SPEC.md). With the branch fixed the only discontinuity left is the
shoulder error wrapping at +-pi, which few starts come near.
"""

from __future__ import annotations

import numpy as np

from hilserl.env import ELBOW_LIMIT, LINK1, LINK2

__all__ = ["ScriptedExpert", "ik", "joint_angles"]

# PD gains in action units (gear 200, armature 1): closed loop q'' = 200 kp e - (200 kd + 1) q',
# wn = sqrt(200 kp) ~ 14 rad/s and damping ratio ~ 0.9: settled by mid-episode on 200 seeds while
# saturating on only ~3% of steps (stiffer gains saturate more, which is harder to clone).
KP = 1.0
KD = 0.12


def joint_angles(obs: np.ndarray) -> np.ndarray:
    """Joint angles (..., 2) from the cos/sin part of an observation (..., 10)."""
    return np.arctan2(obs[..., 2:4], obs[..., 0:2])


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


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


class ScriptedExpert:
    """``act(obs) -> action`` for one observation (10,) or a batch (N, 10)."""

    def __init__(self, kp: float = KP, kd: float = KD, elbow: int = 1):
        if elbow not in (-1, 1):
            raise ValueError("elbow must be +1 or -1")
        self.kp, self.kd, self.elbow = float(kp), float(kd), elbow

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        q, qd, target = joint_angles(obs), obs[..., 6:8], obs[..., 4:6]
        err = ik(target, self.elbow) - q
        # the shoulder turns freely, so take the short way round; the elbow is limited, so its
        # error is taken as is (wrapping it could drive the elbow through its stop)
        err[..., 0] = _wrap(err[..., 0])
        action = self.kp * err - self.kd * qd
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    __call__ = act
