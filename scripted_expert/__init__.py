"""Scripted experts: the offline stand-ins for a human teleoperator, one per task.

Each reads only the observation (so it works through any gymnasium wrapper), plans a fingertip
target, solves the 2-link IK in closed form with a fixed elbow branch, and drives the joints
there with a PD law clipped to the action space (``kinematics``). ``act(obs, deterministic)``
takes one observation or a batch, like the learned policies, so evaluation treats them alike.
"""

from scripted_expert.kinematics import ik, joint_angles
from scripted_expert.push import PushExpert
from scripted_expert.reach import ReachExpert

# the name the reach expert had before there was more than one task
ScriptedExpert = ReachExpert

__all__ = ["PushExpert", "ReachExpert", "ScriptedExpert", "ik", "joint_angles"]
