"""Offscreen video of policy rollouts: one H.264 MP4, policies side by side.

Each policy gets its own env of the task (any suite task, or a MuJoCo-based third-party env),
reset with the same seed as the others (so every panel faces the same layout), and acts
deterministically. Frames come from ``mujoco.Renderer`` on the
fixed ``top`` camera with shadows and reflections switched off (MuJoCo's scene enables both by
default, and neither shows anything on this flat, shadowless scene). Text is drawn with Pillow's
bundled default font, so no system fonts are needed.

Per seed the video holds up to ``max_episode_steps + 1`` frames (the reset state, then one per
control step, at ``fps`` = 50 that is real time) and then ``round(hold_s * fps)`` frames of a
title card: the last frame dimmed, with the seed, the final distance and success or failure per
panel.

Headless rendering: importing ``hilserl`` sets ``MUJOCO_GL=egl`` on a Linux machine without a
display. Where EGL is unavailable (no GPU driver, no libEGL), run with ``MUJOCO_GL=osmesa``
(Mesa's software rasteriser; needs libosmesa) -- slower, but it needs nothing but the CPU.

The MP4 is written with imageio's ffmpeg plugin and the ffmpeg binary that imageio-ffmpeg bundles,
as ``yuv420p`` (the pixel format every player decodes), to a temporary file in the target folder
that replaces ``out`` only once complete.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any, Protocol

import imageio.v2 as imageio
import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from hilserl.core.envguard import offscreen_env
from hilserl.core.evaluate import begin_episode
from hilserl.core.io import atomic_child_path
from hilserl.tasks import TaskSpec, get

__all__ = ["HOLD_S", "Policy", "render_rollouts"]

HOLD_S = 0.5  # title-card freeze after each episode (s)
# x264 constant rate factor: visually clean on flat colours, ~25 kB per 320 px panel-episode
CRF = 20
_DIM = 0.35  # brightness of the frozen frame behind the title card
_PANEL_BG = (0, 0, 0, 150)  # translucent box behind overlay text
_GOOD = (120, 235, 140)
_BAD = (255, 150, 130)
_WHITE = (255, 255, 255)


class Policy(Protocol):
    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray: ...


@lru_cache(maxsize=8)
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    # Pillow >= 10.1 embeds a scalable font (Aileron), so no system font is needed; it has no
    # em dash glyph (it draws a box), so the text here keeps to Latin-1
    return ImageFont.load_default(size=size)


def _make_renderer(env, width: int, height: int) -> mujoco.Renderer:
    import hilserl

    hilserl.require_gl()
    model = getattr(env.unwrapped, "model", None)
    if not isinstance(model, mujoco.MjModel):
        raise ValueError(f"cannot render {env.spec.id if env.spec else env}: not a MuJoCo env")
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as e:  # no GL context (bad DISPLAY), framebuffer too large, ...
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise OSError(
            f"cannot render at {width}x{height}: {first[:160]} (headless? MUJOCO_GL=egl)"
        ) from None
    # mjv_updateScene leaves scene.flags alone, so setting them once holds for every frame
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    return renderer


def _text_block(
    draw: ImageDraw.ImageDraw,
    xy: tuple[int, int],
    lines: Sequence[tuple[str, tuple[int, int, int]]],
    font: Any,
    pad: int,
) -> None:
    """Lines of text at ``xy`` (top-left) over one translucent box."""
    x, y = xy
    step = font.size + pad
    width = max(draw.textlength(text, font=font) for text, _ in lines)
    draw.rectangle((x, y, x + width + 2 * pad, y + len(lines) * step + pad), fill=_PANEL_BG)
    for i, (text, colour) in enumerate(lines):
        draw.text((x + pad, y + pad + i * step), text, font=font, fill=colour)


def _overlay(
    pixels: np.ndarray,
    name: str,
    seed: int,
    t: int,
    steps: int,
    dist: float,
    radius: float,
    extra: Sequence[tuple[str, tuple[int, int, int]]] = (),
) -> np.ndarray:
    """Panel label, the live task metric (e.g. distance), ``extra`` lines and the step counter."""
    img = Image.fromarray(pixels)
    draw = ImageDraw.Draw(img, "RGBA")  # RGBA mode blends the translucent boxes
    size = max(10, img.height // 20)
    font, pad = _font(size), max(2, size // 4)
    colour = _GOOD if dist < radius else _WHITE
    head = [(name, _WHITE), (f"d = {dist:.3f} m", colour), *extra]
    _text_block(draw, (pad, pad), head, font, pad)
    footer = [(f"seed {seed}  step {t}/{steps}", _WHITE)]
    _text_block(draw, (pad, img.height - 2 * pad - size - pad), footer, font, pad)
    return np.asarray(img)


def _title_card(pixels: np.ndarray, name: str, seed: int, dist: float, success: bool) -> np.ndarray:
    """The episode's last frame, dimmed, with its outcome centred over it."""
    img = Image.fromarray((pixels * _DIM).astype(np.uint8))
    draw = ImageDraw.Draw(img)
    outcome = "success" if success else "fail"
    lines = [
        (name, _WHITE),
        (f"seed {seed}", _WHITE),
        (f"final distance {dist:.3f} m", _WHITE),
        (outcome, _GOOD if success else _BAD),
    ]
    size = max(10, img.height // 18)
    while (
        size > 8 and max(draw.textlength(s, font=_font(size)) for s, _ in lines) > 0.92 * img.width
    ):
        size -= 1  # a long policy name shrinks the card's text rather than being clipped
    font, step = _font(size), int(size * 1.4)
    y = (img.height - step * len(lines)) // 2
    for i, (line, colour) in enumerate(lines):
        x = (img.width - draw.textlength(line, font=font)) / 2
        draw.text((x, y + i * step), line, font=font, fill=colour)
    return np.asarray(img)


def _side_by_side(panels: Sequence[np.ndarray]) -> np.ndarray:
    frame = np.concatenate(panels, axis=1)
    w = panels[0].shape[1]
    for i in range(1, len(panels)):
        frame[:, i * w] = 0  # a 1 px divider inside the panel keeps the width n * w
    return frame


class _Panel:
    """One policy on its own env and renderer: the state of one column of the video."""

    def __init__(self, name: str, policy: Policy, spec: TaskSpec, env, width: int, height: int,
                 classifier=None):  # fmt: skip
        self.name, self.policy, self.spec, self.env = name, policy, spec, env
        self.classifier = classifier  # (SuccessClassifier, tau) or None
        self.renderer = _make_renderer(env, width, height)
        camera = getattr(env.unwrapped, "camera_name", None)
        self.camera = camera if camera is not None else -1  # -1: MuJoCo's free camera
        self.act_shape = env.action_space.shape
        self.steps = env.spec.max_episode_steps or spec.max_episode_steps or 0
        self.radius = getattr(env.unwrapped, "success_radius", spec.success_radius)
        self.render_seconds, self.renders = 0.0, 0

    def _read(self, info: dict) -> tuple[float, bool]:
        try:
            return self.spec.read_metric(info), self.spec.read_success(info, self.radius)
        except KeyError:  # a third-party env's reset info may not carry the metric
            return float("nan"), False

    def reset(self, seed: int) -> None:
        self.seed, self.t = seed, 0
        self.obs, info = self.env.reset(seed=seed)
        begin_episode(self.policy)
        self.dist, self.success = self._read(info)
        self.done = False

    def step(self) -> None:
        if self.done:
            return  # a finished panel keeps showing its last state
        action = self.policy.act(self.obs, deterministic=True)
        action = np.asarray(action, dtype=np.float32).reshape(self.act_shape)
        self.obs, _, terminated, truncated, info = self.env.step(action)
        self.dist, self.success = self._read(info)
        self.done = bool(terminated or truncated)
        self.t += 1

    def snapshot(self) -> np.ndarray:
        t0 = time.perf_counter()
        self.renderer.update_scene(self.env.unwrapped.data, camera=self.camera)
        self.pixels = self.renderer.render()
        self.render_seconds += time.perf_counter() - t0
        self.renders += 1
        return self.pixels

    def _claims(self) -> list[tuple[str, tuple[int, int, int]]]:
        """The classifier's output on the current state beside the true success."""
        if self.classifier is None:
            return []
        clf, tau = self.classifier
        p = float(clf.prob(self.obs))
        said = p > tau
        agree = said == self.success
        return [
            (f"classifier p = {p:.2f}: {'success' if said else 'no'}", _GOOD if agree else _BAD),
            (f"true: {'success' if self.success else 'no'}", _WHITE),
        ]

    def live(self) -> np.ndarray:
        return _overlay(
            self.snapshot(), self.name, self.seed, self.t, self.steps, self.dist, self.radius,
            self._claims(),
        )  # fmt: skip

    def card(self) -> np.ndarray:
        return _title_card(self.pixels, self.name, self.seed, self.dist, self.success)

    def close(self) -> None:
        self.renderer.close()
        self.env.close()


def _close_quietly(writer) -> None:
    with contextlib.suppress(Exception):
        writer.close()


def _h264_writer(path, fps: int, crf: int):
    return imageio.get_writer(
        path,
        format="FFMPEG",
        mode="I",
        fps=fps,
        codec="libx264",
        quality=None,  # rate set by -crf below instead of imageio's 0-10 scale
        pixelformat="yuv420p",
        macro_block_size=2,  # sizes are validated even, so ffmpeg never rescales
        ffmpeg_log_level="error",
        output_params=["-crf", str(crf), "-movflags", "+faststart"],
    )


def _episode(writer, panels: list[_Panel], seed: int, hold_frames: int) -> int:
    """One seed's episode in every panel, side by side, then its title card held; returns the
    live frames written."""
    for panel in panels:
        panel.reset(seed)
    n = 0
    while True:
        writer.append_data(_side_by_side([panel.live() for panel in panels]))
        n += 1
        if all(panel.done for panel in panels):
            break
        for panel in panels:
            panel.step()
    card = _side_by_side([panel.card() for panel in panels])
    for _ in range(hold_frames):
        writer.append_data(card)
    return n


def render_rollouts(
    policies: Mapping[str, Policy],
    seeds: Sequence[int],
    out: str | os.PathLike,
    width: int = 320,
    height: int = 320,
    fps: int = 50,
    env_kwargs: Mapping[str, Any] | None = None,
    hold_s: float = HOLD_S,
    crf: int = CRF,
    spec: TaskSpec | str = "pusher_reach",
    classifier=None,
) -> dict[str, Any]:
    """Roll out every policy on every seed and write one MP4 with the policies side by side.

    ``width`` and ``height`` are one panel's size and must be even (yuv420p subsamples chroma 2x2).
    ``spec`` is the task; ``env_kwargs`` go to each of its envs. ``classifier``, a
    ``(SuccessClassifier, tau)`` pair, adds its live verdict beside the true success to every
    panel (green where they agree, red where not). An existing ``out`` is replaced; whether
    that is allowed is the caller's decision.

    Returns ``path``, ``frames`` written, ``seconds`` of video, ``width``/``height`` of the video,
    ``render_fps`` (rendered video frames -- title-card repeats not counted -- per wall-clock
    second, simulation, drawing and encoding included), ``mujoco_fps`` (panel renders per second
    spent in MuJoCo's renderer alone), ``bytes`` of the file, and
    ``final_distance`` / ``success`` as ``{policy: {seed: value}}``.
    """
    if not policies:
        raise ValueError("need at least one policy")
    if len(seeds) == 0:
        raise ValueError("need at least one seed")
    if width < 2 or height < 2 or width % 2 or height % 2:
        raise ValueError(f"panel width and height must be even and >= 2, got {width}x{height}")
    if fps <= 0 or hold_s < 0:
        raise ValueError("fps must be > 0 and hold_s >= 0")
    spec = get(spec)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    # the env sizes its model's offscreen framebuffer to width x height
    kwargs = {**(env_kwargs or {}), "render_mode": "rgb_array", "width": width, "height": height}
    hold_frames = round(hold_s * fps)
    final_distance: dict[str, dict[int, float]] = {name: {} for name in policies}
    success: dict[str, dict[int, bool]] = {name: {} for name in policies}
    panels: list[_Panel] = []
    frames = rendered = 0
    try:
        for name, policy in policies.items():
            env = offscreen_env(spec, kwargs)
            panels.append(_Panel(name, policy, spec, env, width, height, classifier))
        # ffmpeg's temp file in a hidden folder beside ``out``: replaces it when complete
        with atomic_child_path(out, suffix=".mp4") as tmp, contextlib.ExitStack() as stop:
            start = time.perf_counter()  # the clock covers rollouts, drawing and encoding
            writer = _h264_writer(tmp, fps, crf)
            # imageio's __exit__ skips close() on an exception and leaves ffmpeg running; close it
            # before the temp file is removed (a no-op after success), or ffmpeg writes it anew
            stop.callback(_close_quietly, writer)
            for seed in map(int, seeds):
                n = _episode(writer, panels, seed, hold_frames)
                frames, rendered = frames + n + hold_frames, rendered + n
                for panel in panels:
                    final_distance[panel.name][seed] = panel.dist
                    success[panel.name][seed] = panel.success
            writer.close()  # ffmpeg finishes the file here; its errors surface
            wall = time.perf_counter() - start
    finally:
        for panel in panels:
            panel.close()
    render_seconds = sum(panel.render_seconds for panel in panels)
    return {
        "path": str(out),
        "frames": frames,
        "seconds": frames / fps,
        "width": width * len(panels),
        "height": height,
        "render_fps": rendered / wall,
        "mujoco_fps": sum(panel.renders for panel in panels) / render_seconds,
        "bytes": out.stat().st_size,
        "final_distance": final_distance,
        "success": success,
    }
