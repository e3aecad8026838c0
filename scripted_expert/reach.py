"""The pusher_reach expert: closed-form IK for the target, then the joint PD law.

It reads only the observation (so it works through any gymnasium wrapper). Its elbow branch is
**fixed** (``elbow=+1``: q1 >= 0): picking the branch closest to the current pose flips exactly
where every episode starts (q1 near 0), which makes the expert's action discontinuous in the
observation; on Reacher-v5 that halves what behaviour cloning recovers from 60 episodes.
With the branch fixed the only discontinuity left is the shoulder error wrapping at
+-pi, which few starts come near.
"""

from __future__ import annotations

import numpy as np

from scripted_expert.kinematics import KD, KP, ik, joint_angles, joint_pd

__all__ = ["ReachExpert"]

# pusher_reach's observation layout: cos q (0:2), sin q (2:4), target (4:6), qvel (6:8), ...
_TARGET, _QVEL = slice(4, 6), slice(6, 8)


class ReachExpert:
    """``act(obs) -> action`` for one observation (10,) or a batch (N, 10)."""

    def __init__(self, kp: float = KP, kd: float = KD, elbow: int = 1):
        if elbow not in (-1, 1):
            raise ValueError("elbow must be +1 or -1")
        self.kp, self.kd, self.elbow = float(kp), float(kd), elbow

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        q_target = ik(obs[..., _TARGET], self.elbow)
        return joint_pd(q_target, joint_angles(obs), obs[..., _QVEL], self.kp, self.kd)

    __call__ = act
