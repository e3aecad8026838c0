"""A real human in the loop: take over from the policy in a live MuJoCo window during online
training (``hilserl run --interventions human``), and replay a recorded session bit-identically.

The person is one more intervener behind the scripted stand-in's interface (``should_intervene``
once per online step, ``act``, ``observe``, ``reset``, ``state``/``load``), so their steps go
where scripted interventions go: both buffers, counted as online samples.

Controls (the window must have focus):

- **hold SPACE, or the left mouse button**: take over. With the mouse held, the fingertip follows
  the cursor; with SPACE, the arrow keys move its target (1 cm a step). Release: the policy
  drives again. The fingertip is driven through the task's IK and joint PD law, as the scripted
  expert drives it. A tap or click that ends between two steps still takes one step.
- **S** / **F**: mark the episode a success / a failure; it ends there (terminated), as gym-hil's
  wrappers do. On a sparse-reward task a success mark also gives reward 1.
- **R**: reset the episode (truncated: no terminal flag).
- **Esc, Q, or closing the window**: stop the run safely. Its state is saved at that step;
  ``hilserl run --out DIR --resume`` (same flags) continues, with the window again.

What each online step's input was -- taken over or not, the fingertip target, the key mark -- is
recorded with the run (``interventions.pt``), so ``--human-replay RUN`` re-runs the session
without a window, exactly: the same inputs through the same IK give the same actions, and
everything else in a run is already deterministic under its seed.
"""

from __future__ import annotations

import os

import numpy as np
import torch

from hilserl.viewing.window import Viewer
from scripted_expert.kinematics import KD, KP, ik, joint_angles, joint_pd

MARKS = ("none", "success", "failure", "reset")
ARROW_STEP = 0.01  # m the target moves per online step while an arrow key is held
CARROT = 0.05  # the fingertip chases a point at most this far ahead (m)
HUD_LABELS = (
    "driving", "step", "episode", "intervention rate", "latest eval", "",
    "hold SPACE/mouse: take over", "S/F: success/failure  R: reset  Esc: stop",
)  # fmt: skip


# opens (and closes) a hidden GLFW window: in a child, so a display that hangs or crashes GLFW
# costs the run nothing
_PROBE = (
    "import sys, warnings; warnings.simplefilter('ignore'); import glfw\n"
    "ok = glfw.init()\nif ok: glfw.window_hint(glfw.VISIBLE, 0)\n"
    "w = ok and glfw.create_window(64, 64, 'probe', None, None)\nsys.exit(0 if w else 3)"
)


def display_problem() -> str | None:
    """Why a window cannot open here, in one line, or None: checked by opening one."""
    import subprocess
    import sys

    shown = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if not shown:
        return ("--interventions human needs a display, and DISPLAY is unset (headless "
                "machine?): run it in a desktop session or under xvfb-run, or replay a recorded "
                "session with --human-replay RUN")  # fmt: skip
    try:
        p = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, timeout=30)
        ok = p.returncode == 0
    except subprocess.TimeoutExpired:
        ok = False
    if ok:
        return None
    return (f"--interventions human: cannot open a window on display {shown} (GLFW failed to "
            "start there: no X server, or no OpenGL?); check the display, or replay a recorded "
            "session with --human-replay RUN")  # fmt: skip


def check_recorded(rec, path) -> dict:
    """A recorded session (``interventions.pt``'s ``human``: an ``InputLog`` state), checked:
    takeover, target (N, 2) and mark, one row per online step, the marks in range."""
    from hilserl.core.io import RunFileError

    keys = ("takeover", "target", "mark")
    if not isinstance(rec, dict) or any(not torch.is_tensor(rec.get(k)) for k in keys):
        raise RunFileError(f"{path}: its recorded session lacks {', '.join(keys)} (as tensors)")
    n = rec["mark"].shape[0] if rec["mark"].ndim == 1 else -1
    if rec["takeover"].shape != (n,) or rec["target"].shape != (n, 2):
        raise RunFileError(f"{path}: its recorded session's columns differ in length")
    if not torch.isfinite(rec["target"].double()).all():
        raise RunFileError(f"{path}: its recorded session has non-finite targets")
    if n and not (int(rec["mark"].min()) >= 0 and int(rec["mark"].max()) < len(MARKS)):
        raise RunFileError(f"{path}: its recorded session has marks outside 0..{len(MARKS) - 1}")
    return rec


def teleop_action(env, target: np.ndarray) -> np.ndarray:
    """The motor command driving the arm's fingertip towards ``target`` (world xy): a carrot
    along the straight line, closed-form IK, the joint PD law. Reads the env, as a person
    watching it would."""
    u = env.unwrapped
    tip, q, qd = u.fingertip(), u.arm_q(), u.arm_qvel()
    step = np.asarray(target, np.float64) - tip
    n = float(np.linalg.norm(step))
    carrot = tip + step * min(1.0, CARROT / max(n, 1e-9))
    obs = np.concatenate([np.cos(q), np.sin(q)])  # joint_angles reads cos q, sin q
    return joint_pd(ik(carrot), joint_angles(obs), qd, KP, KD)


class InputLog:
    """One entry per online step: taken over, the fingertip target (xy), the key mark."""

    def __init__(self):
        self.takeover: list[bool] = []
        self.target: list[tuple[float, float]] = []
        self.mark: list[int] = []

    def __len__(self) -> int:
        return len(self.mark)

    def append(self, takeover: bool, target, mark: int) -> None:
        self.takeover.append(bool(takeover))
        self.target.append((float(target[0]), float(target[1])))
        self.mark.append(int(mark))

    def state(self) -> dict:
        return {
            "takeover": torch.as_tensor(self.takeover, dtype=torch.bool),
            "target": torch.as_tensor(np.asarray(self.target, np.float64).reshape(-1, 2)),
            "mark": torch.as_tensor(self.mark, dtype=torch.int8),
        }

    def load(self, s: dict) -> None:
        self.takeover = [bool(b) for b in s["takeover"].tolist()]
        self.target = [tuple(map(float, t)) for t in s["target"].tolist()]
        self.mark = [int(m) for m in s["mark"].tolist()]


class HumanIntervener:
    """The person (live, through a ``Viewer``) or their recorded inputs (``recorded``: an
    ``InputLog`` state) behind the intervener interface."""

    def __init__(self, env, speed: float = 1.0, recorded: dict | None = None, screenshot=None):
        self.env = env
        self.log = InputLog()
        self.replay: InputLog | None = None
        if recorded is not None:
            self.replay = InputLog()
            self.replay.load(recorded)
        self.viewer = Viewer(env, speed) if recorded is None else None
        self.target = np.zeros(2)
        self.driving = False
        self.pending_mark = 0
        self.closed = False
        self.screenshot_path = screenshot  # written once, at the first takeover

    # ---- the intervener interface --------------------------------------------------------
    def should_intervene(self) -> bool:
        i = len(self.log)
        if self.replay is not None:
            if i >= len(self.replay):
                raise ValueError(f"--human-replay: the recorded session ends after {i} steps")
            take, target, mark = self.replay.takeover[i], self.replay.target[i], self.replay.mark[i]
        else:
            take, target, mark = self._live()
            if self.closed:
                return False  # the step is not taken: nothing recorded for it
        self.log.append(take, target, mark)
        self.driving, self.target, self.pending_mark = take, np.asarray(target), mark
        return take

    def _live(self):
        v = self.viewer
        take = v.poll()
        if v.stop:
            self.closed = True
            return False, (0.0, 0.0), 0
        u = self.env.unwrapped
        tip = u.fingertip()
        if take and v.clicked:  # the mouse held, or clicked since the last step
            target = v.cursor_xy(u.fingertip_height())
        elif take:
            start = self.target if self.driving else tip
            target = start + ARROW_STEP * v.arrows()
        else:
            target = tip
        mark = v.marks.pop(0) if v.marks else 0
        return take, tuple(target), mark

    def act(self, obs: np.ndarray) -> np.ndarray:
        return teleop_action(self.env, self.target)

    def mark(self) -> int:
        m, self.pending_mark = self.pending_mark, 0
        return m

    def observe(self, progress: float, metric: float, was_expert: bool) -> None:
        pass  # the person judges for themselves

    def reset(self) -> None:
        self.driving = False

    def hud(self, step: int, budget: int, episode: int, iv_steps: int, last_eval: str) -> None:
        if self.viewer is None:
            return
        who = "YOU" if self.driving else "policy"
        rate = iv_steps / max(step, 1)
        left = "\n".join(HUD_LABELS)
        self.viewer.show_driver(who)
        right = f"{who}\n{step:,} / {budget:,}\n{episode}\n{rate:.2f}\n{last_eval}\n\n\n"
        self.viewer.draw(left, right)
        if self.driving and self.screenshot_path is not None:
            from PIL import Image

            Image.fromarray(self.viewer.screenshot()).save(self.screenshot_path)
            self.screenshot_path = None

    def state(self) -> dict:
        return {"log": self.log.state(), "driving": self.driving,
                "target": torch.as_tensor(self.target)}  # fmt: skip

    def load(self, s: dict) -> None:
        self.log.load(s["log"])
        self.driving, self.target = bool(s["driving"]), s["target"].numpy().astype(np.float64)

    def close(self) -> None:
        if self.viewer is not None:
            self.viewer.close()
            self.viewer = None
