"""Offscreen rollout video: a valid H.264 MP4 with the frames, size and content promised."""

from __future__ import annotations

import re
import subprocess

import imageio.v2 as imageio
import imageio_ffmpeg
import numpy as np
import pytest

from hilserl.tasks.pusher_reach import MAX_EPISODE_STEPS as EPISODE_STEPS
from hilserl.viewing.render import HOLD_S, render_rollouts
from scripted_expert import ScriptedExpert

SEEDS = [3, 11]
PANEL = 160
FPS = 50


class RandomPolicy:
    """Uniform actions from its own generator; one (10,) or a batch (N, 10)."""

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        return self.rng.uniform(-1, 1, size=np.shape(obs)[:-1] + (2,)).astype(np.float32)


class BrokenPolicy:
    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        raise RuntimeError("policy failed")


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    out = tmp_path_factory.mktemp("video") / "rollouts.mp4"
    policies = {"expert": ScriptedExpert(), "random": RandomPolicy()}
    result = render_rollouts(policies, SEEDS, out, width=PANEL, height=PANEL, fps=FPS)
    return out, result


def _ffmpeg(*args: str) -> subprocess.CompletedProcess:
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60)


def test_decodes_cleanly(video):
    out, _ = video
    proc = _ffmpeg("-v", "error", "-i", str(out), "-f", "null", "-")
    assert proc.returncode == 0
    assert proc.stderr.strip() == ""


def test_h264_yuv420p_side_by_side(video):
    out, result = video
    # `ffmpeg -i` with no output exits 1 but prints the stream description on stderr
    info = _ffmpeg("-i", str(out)).stderr
    stream = re.search(r"Video: (\w+).*?, (\w+)\(?.*?, (\d+)x(\d+)", info)
    assert stream is not None, info
    codec, pix_fmt, w, h = (
        stream.group(1),
        stream.group(2),
        int(stream.group(3)),
        int(stream.group(4)),
    )
    assert codec == "h264"
    assert pix_fmt == "yuv420p"
    assert (w, h) == (2 * PANEL, PANEL) == (result["width"], result["height"])


def test_frame_count_and_duration(video):
    out, result = video
    expected = len(SEEDS) * (EPISODE_STEPS + 1 + round(HOLD_S * FPS))
    assert result["frames"] == expected
    assert result["seconds"] == pytest.approx(expected / FPS)
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == expected
    assert secs == pytest.approx(expected / FPS, abs=1.5 / FPS)
    assert result["bytes"] == out.stat().st_size > 0
    assert result["render_fps"] > 0


def test_frames_show_motion_and_title_cards(video):
    out, _ = video
    with imageio.get_reader(out) as reader:
        # list(reader) would ask len(), which is inf for ffmpeg streams
        frames = np.stack(list(reader.iter_data())).astype(np.float32)
    assert frames.shape[1:] == (PANEL, 2 * PANEL, 3)
    assert frames.std(axis=(1, 2, 3)).min() > 10  # no blank frame
    episode = EPISODE_STEPS + 1
    # the arms move during an episode ...
    assert np.abs(frames[episode - 1] - frames[0]).mean() > 1.0
    # ... the title card is a frozen, dimmed frame held for hold_s
    hold = frames[episode : episode + round(HOLD_S * FPS)]
    assert np.abs(hold - hold[0]).max(axis=(1, 2, 3)).max() < 40  # codec noise only
    assert hold[0].mean() < 0.7 * frames[episode - 1].mean()
    # the second seed's episode starts from another target than the first seed's
    assert np.abs(frames[episode + len(hold)] - frames[0]).mean() > 0.5


def test_final_distances(video):
    _, result = video
    expert, random = result["final_distance"]["expert"], result["final_distance"]["random"]
    assert set(expert) == set(random) == set(SEEDS)
    assert all(expert[s] < 0.01 for s in SEEDS)
    assert all(result["success"]["expert"][s] for s in SEEDS)
    assert all(random[s] > expert[s] for s in SEEDS)


def test_replaces_atomically_and_keeps_old_file_on_failure(tmp_path):
    out = tmp_path / "one.mp4"
    small = dict(width=64, height=64, env_kwargs={"max_episode_steps": 5}, hold_s=0.1)
    first = render_rollouts({"expert": ScriptedExpert()}, [0], out, **small)
    assert first["frames"] == 6 + 5
    before = out.read_bytes()
    with pytest.raises(RuntimeError, match="policy failed"):
        render_rollouts({"broken": BrokenPolicy()}, [0], out, **small)
    assert out.read_bytes() == before
    render_rollouts({"random": RandomPolicy()}, [1, 2], out, **small)
    assert out.read_bytes() != before
    assert [p.name for p in tmp_path.iterdir()] == ["one.mp4"]  # no temp file left behind


def test_rejects_odd_sizes(tmp_path):
    with pytest.raises(ValueError, match="even"):
        render_rollouts({"expert": ScriptedExpert()}, [0], tmp_path / "x.mp4", width=161)


def test_the_readmes_osmesa_fallback_renders(tmp_path):
    """`MUJOCO_GL=osmesa`, docs/videos.md's fallback where EGL is missing (.ci/run installs it)."""
    import ctypes.util
    import os
    import sys

    if ctypes.util.find_library("OSMesa") is None:
        pytest.skip("libOSMesa is not installed (apt-get install libosmesa6)")
    out = tmp_path / "osmesa.mp4"
    env = dict(os.environ, MUJOCO_GL="osmesa")
    p = subprocess.run(
        [sys.executable, "-m", "hilserl.cli", "render", "--policy", "expert", "--episodes", "1",
         "--size", "96", "--out", str(out)],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == EPISODE_STEPS + 1 + round(HOLD_S * FPS)
