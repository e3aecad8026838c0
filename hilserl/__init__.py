"""hilserl: a MuJoCo benchmark suite for HIL-SERL-style RL post-training.

Importing the package registers the suite's gymnasium envs (``hilserl/PusherReach-v0``,
``hilserl/PusherPush-v0``, ...; ``hilserl tasks`` lists them).
"""

import os
import sys

# Headless Linux has no display for GLFW; MuJoCo renders offscreen through EGL (Mesa) instead.
# Set before anything imports mujoco's GL layer; a user's own MUJOCO_GL (e.g. osmesa) wins.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")


def _gl_problem() -> str | None:
    """Why MUJOCO_GL cannot render here, in one line, or None. ``import mujoco`` loads the GL
    back end at once, so a bad one would break every command, rendering or not."""
    import ctypes.util

    gl = os.environ.get("MUJOCO_GL", "").strip().lower()
    linux = sys.platform.startswith("linux")
    if gl in ("", "disable", "disabled", "off", "false", "0") or not linux:
        return None
    libs = {"egl": ("EGL", "libegl1"), "osmesa": ("OSMesa", "libosmesa6")}
    if gl in libs:
        lib, package = libs[gl]
        if ctypes.util.find_library(lib) is None:
            return f"MUJOCO_GL={gl} but lib{lib} is not installed (apt-get install {package})"
        return None
    if gl in ("glfw", "glx", "enable", "enabled", "on", "true", "1"):
        if not os.environ.get("DISPLAY"):
            return f"MUJOCO_GL={gl} needs a display; use MUJOCO_GL=egl to render headless"
        return None
    return f"MUJOCO_GL={gl} is not a MuJoCo GL back end (egl, osmesa, glfw, glx)"


GL_PROBLEM = _gl_problem()
_GL = os.environ.get("MUJOCO_GL", "").strip().lower()
if GL_PROBLEM is None and _GL in ("egl", "osmesa"):
    # PyOpenGL must use the same platform; a value inherited from another process (mujoco sets
    # it when it loads EGL) would make an OSMesa child fail to load its back end
    os.environ["PYOPENGL_PLATFORM"] = _GL
if GL_PROBLEM is not None:  # every other command still works; rendering says why it cannot
    os.environ["MUJOCO_GL"] = "disable"


def require_gl() -> None:
    """Raise a one-line error where a command is about to render and cannot."""
    if GL_PROBLEM is not None:
        raise OSError(f"cannot render: {GL_PROBLEM}")


from hilserl import tasks  # noqa: E402  (collects and registers the suite)
from hilserl.tasks import Budgets, TaskSpec  # noqa: E402

__version__ = "0.5.1"
__all__ = ["GL_PROBLEM", "Budgets", "TaskSpec", "__version__", "require_gl", "tasks"]
