"""hilserl: a MuJoCo benchmark suite for HIL-SERL-style RL post-training.

Importing the package registers the gymnasium env ``hilserl/PusherReach-v0``.
"""

import os
import sys

# Headless Linux has no display for GLFW; MuJoCo renders offscreen through EGL (Mesa) instead.
# Set before anything imports mujoco's GL layer; a user's own MUJOCO_GL (e.g. osmesa) wins.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402

from hilserl.env import ENV_ID, PusherReachEnv  # noqa: E402

__version__ = "0.1.0"
__all__ = ["ENV_ID", "PusherReachEnv", "__version__"]

if ENV_ID not in gym.registry:
    # the env truncates its own fixed-length episodes, so no TimeLimit wrapper is added
    gym.register(id=ENV_ID, entry_point="hilserl.env:PusherReachEnv")
