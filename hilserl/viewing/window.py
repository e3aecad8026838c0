"""The live window of ``hilserl run --interventions human``: the task's scene from its fixed top
camera, a status overlay, and the person's keys and mouse (see ``hilserl.viewing.human``)."""

from __future__ import annotations

import os
import time
import warnings

import numpy as np

WINDOW = 560  # px


class Viewer:
    """A GLFW window on the task's scene (its fixed top camera): keys and mouse in, the scene
    and a status overlay out, paced to ``speed`` x real time (0: as fast as it goes)."""

    def __init__(self, env, speed: float = 1.0, title: str = "hilserl: human in the loop"):
        import glfw
        import mujoco

        self.glfw, self.mj = glfw, mujoco
        with warnings.catch_warnings(record=True) as seen:  # GLFW's reasons, for the one line
            warnings.simplefilter("always", glfw.GLFWError)
            ok = glfw.init()
            self.win = glfw.create_window(WINDOW, WINDOW, title, None, None) if ok else None
        why = "; ".join(str(w.message) for w in seen if issubclass(w.category, glfw.GLFWError))
        where = f"DISPLAY={os.environ.get('DISPLAY', '')!r}"
        if not ok:  # OSError: the CLI's one-line error, not a traceback
            raise OSError(f"cannot open a window on {where}: GLFW failed to initialise ({why})")
        if not self.win:
            glfw.terminate()
            raise OSError(f"cannot open a window on {where} (no OpenGL on this display?) ({why})")
        glfw.make_context_current(self.win)
        glfw.swap_interval(0)
        u = env.unwrapped
        self.model, self.data = u.model, u.data
        self.ctx = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_100)
        self.scene = mujoco.MjvScene(self.model, maxgeom=1000)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.cam, self.opt = mujoco.MjvCamera(), mujoco.MjvOption()
        cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "top")
        if cam_id < 0:
            raise RuntimeError("the task's model has no 'top' camera to drive from")
        self.cam.type, self.cam.fixedcamid, self.cam_id = (
            mujoco.mjtCamera.mjCAMERA_FIXED,
            cam_id,
            cam_id,
        )
        self.dt = float(u.dt) / speed if speed > 0 else 0.0
        self.keys: set[int] = set()  # held
        self.mouse = False
        self.marks: list[int] = []  # pressed since the last poll
        # a takeover pressed and released between two polls (a slow step, an evaluation) still
        # takes one step: held state alone would lose it
        self.tapped = self.clicked = False
        self.title, self.driver = title, ""
        self.stop = False
        self.last = time.perf_counter()
        glfw.set_key_callback(self.win, self._on_key)
        glfw.set_mouse_button_callback(self.win, self._on_mouse)

    def _on_key(self, win, key, scancode, action, mods) -> None:
        g = self.glfw
        if action == g.PRESS:
            self.keys.add(key)
            self.tapped = self.tapped or key == g.KEY_SPACE
            marks = {g.KEY_S: 1, g.KEY_F: 2, g.KEY_R: 3}
            if key in marks:
                self.marks.append(marks[key])
            if key in (g.KEY_ESCAPE, g.KEY_Q):
                self.stop = True
        elif action == g.RELEASE:
            self.keys.discard(key)

    def _on_mouse(self, win, button, action, mods) -> None:
        if button == self.glfw.MOUSE_BUTTON_LEFT:
            self.mouse = action == self.glfw.PRESS
            self.clicked = self.clicked or self.mouse

    def poll(self) -> bool:
        """Handle pending events; whether the person holds, or pressed since the last poll, the
        takeover (space or the left mouse button)."""
        self.tapped = self.clicked = False
        self.glfw.poll_events()
        self.stop = self.stop or bool(self.glfw.window_should_close(self.win))
        self.clicked = self.clicked or self.mouse
        return self.clicked or self.tapped or self.glfw.KEY_SPACE in self.keys

    def show_driver(self, who: str) -> None:
        """Who drives, in the window's title too (a taskbar shows it; a test can wait on it)."""
        if who != self.driver:
            self.driver = who
            self.glfw.set_window_title(self.win, f"{self.title}: {who} driving")

    def arrows(self) -> np.ndarray:
        g = self.glfw
        held = lambda k: float(k in self.keys)  # noqa: E731
        return np.array([held(g.KEY_RIGHT) - held(g.KEY_LEFT), held(g.KEY_UP) - held(g.KEY_DOWN)])

    def cursor_xy(self, z: float) -> np.ndarray:
        """The point on the plane at height ``z`` under the mouse cursor (world xy)."""
        g = self.glfw
        x, y = g.get_cursor_pos(self.win)
        w, h = g.get_window_size(self.win)
        fovy = np.deg2rad(self.model.cam_fovy[self.cam_id])
        half = np.tan(fovy / 2)
        # the camera looks down its -z axis, x right, y up; pixels grow right and down
        ray_cam = np.array([(2 * x / w - 1) * half * w / h, (1 - 2 * y / h) * half, -1.0])
        rot = self.data.cam_xmat[self.cam_id].reshape(3, 3)
        ray, origin = rot @ ray_cam, self.data.cam_xpos[self.cam_id]
        s = (z - origin[2]) / ray[2] if abs(ray[2]) > 1e-9 else 0.0
        return (origin + s * ray)[:2]

    def draw(self, left: str, right: str) -> None:
        mj, g = self.mj, self.glfw
        w, h = g.get_framebuffer_size(self.win)
        vp = mj.MjrRect(0, 0, w, h)
        mj.mjv_updateScene(self.model, self.data, self.opt, None, self.cam,
                           mj.mjtCatBit.mjCAT_ALL, self.scene)  # fmt: skip
        mj.mjr_render(vp, self.scene, self.ctx)
        mj.mjr_overlay(mj.mjtFont.mjFONT_NORMAL, mj.mjtGridPos.mjGRID_TOPLEFT, vp, left, right,
                       self.ctx)  # fmt: skip
        g.swap_buffers(self.win)
        wait = self.dt - (time.perf_counter() - self.last)
        if wait > 0:
            time.sleep(wait)
        self.last = time.perf_counter()

    def screenshot(self) -> np.ndarray:
        w, h = self.glfw.get_framebuffer_size(self.win)
        rgb = np.zeros((h, w, 3), np.uint8)
        self.mj.mjr_readPixels(rgb, None, self.mj.MjrRect(0, 0, w, h), self.ctx)
        return rgb[::-1]

    def close(self) -> None:
        self.ctx.free()
        self.glfw.destroy_window(self.win)
        self.glfw.terminate()
