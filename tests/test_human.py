"""A real human in the loop (issue: the live viewer), with a real window: the viewer runs under
Xvfb and real key and mouse events are injected with xdotool. Skips, saying why, where either
is missing (`.ci/run` installs both)."""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from hilserl import tasks
from hilserl.cli import EXIT_INTERRUPTED, _interventions_shorthand
from hilserl.viewing.human import InputLog, teleop_action

NEEDS_X = pytest.mark.skipif(
    not (shutil.which("Xvfb") and shutil.which("xdotool")),
    reason="needs Xvfb and xdotool (apt-get install xvfb xdotool)",
)
WINDOW_TITLE = "human in the loop"


def test_teleop_drives_the_fingertip_to_its_target():
    env = tasks.get("pusher_push").make_env()
    env.reset(seed=0)
    target = np.array([0.05, 0.15])
    d0 = np.linalg.norm(env.unwrapped.fingertip() - target)
    for _ in range(40):
        env.step(teleop_action(env, target))
    assert np.linalg.norm(env.unwrapped.fingertip() - target) < min(0.01, d0 / 5)


def test_input_log_round_trip_and_shorthand():
    log = InputLog()
    log.append(True, (0.1, -0.2), 1)
    log.append(False, (0.0, 0.0), 0)
    back = InputLog()
    back.load(log.state())
    assert (back.takeover, back.target, back.mark) == (log.takeover, log.target, log.mark)
    assert _interventions_shorthand(["run", "--interventions", "human", "--smoke"]) == [
        "run", "--interventions", "--intervener", "human", "--smoke"]  # fmt: skip
    assert _interventions_shorthand(["run", "--interventions", "--smoke"])[2] == "--smoke"


def _cli(*args, env=None, timeout=180):
    cmd = [sys.executable, "-m", "hilserl.cli", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)


def test_headless_says_so_in_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    p = _cli("run", "--env", "pusher_push", "--smoke", "--arms", "hil", "--interventions",
             "human", "--out", tmp_path / "r", env=env)  # fmt: skip
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and "needs a display" in lines[0]
    assert not (tmp_path / "r").exists()


VIEWER_ON_A_DEAD_DISPLAY = """
from hilserl import tasks
from hilserl.viewing.human import Viewer
try:
    Viewer(tasks.get("pusher_push").make_env())
except OSError as e:
    print("OSError:", e)
"""


def test_a_window_that_cannot_be_opened_is_an_oserror_naming_the_display():
    """The viewer's own failure (the display went away after the CLI's check) is an OSError, so
    the CLI prints it as one line; it was a RuntimeError traceback."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "WAYLAND_DISPLAY")}
    env["DISPLAY"] = ":987"  # no server there
    p = subprocess.run([sys.executable, "-c", VIEWER_ON_A_DEAD_DISPLAY], env=env,
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert p.stdout.startswith("OSError: cannot open a window on DISPLAY=':987'"), p.stderr
    assert "Failed to open display" in p.stdout and "GLFWError" not in p.stderr


@pytest.fixture(scope="module")
def display():
    if not (shutil.which("Xvfb") and shutil.which("xdotool")):
        pytest.skip("needs Xvfb and xdotool (apt-get install xvfb xdotool)")
    r, w = os.pipe()  # Xvfb picks a free display number and writes it here
    xvfb = subprocess.Popen(
        # -noreset: without it the server resets each time its last client (an xdotool poll)
        # leaves, and a run connecting then fails with "X11: Failed to open display"
        ["Xvfb", "-displayfd", str(w), "-screen", "0", "800x700x24", "-nolisten", "tcp",
         "-noreset"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, pass_fds=(w,),
    )  # fmt: skip
    os.close(w)
    with os.fdopen(r) as f:
        num = f.readline().strip()
    if not num:
        pytest.skip("Xvfb did not start")
    env = os.environ | {"DISPLAY": f":{num}"}
    env.pop("MUJOCO_GL", None)  # the window is GLFW's; hilserl leaves MUJOCO_GL alone on a display
    for _ in range(50):
        if subprocess.run(["xdotool", "getmouselocation"], env=env,
                          capture_output=True).returncode == 0:  # fmt: skip
            break
        time.sleep(0.1)
    yield env
    xvfb.terminate()
    xvfb.wait(timeout=10)


class Operator:
    """xdotool on the viewer's window, as a person's hands."""

    def __init__(self, env, proc: subprocess.Popen | None = None):
        self.env = env
        self.win = None
        deadline = time.time() + 300  # the run trains its prior first (slow beside a 2nd worker)
        while time.time() < deadline:
            if proc is not None and proc.poll() is not None:  # the run ended without a window
                raise AssertionError(f"the run exited {proc.returncode} before its viewer "
                                     f"appeared:\n{proc.stderr.read()}")  # fmt: skip
            p = subprocess.run(["xdotool", "search", "--name", WINDOW_TITLE], env=env,
                               capture_output=True, text=True)  # fmt: skip
            if p.stdout.strip():
                self.win = p.stdout.split()[0]
                break
            time.sleep(0.1)
        assert self.win, "the viewer window never appeared"

    def do(self, *args: str) -> None:
        subprocess.run(["xdotool", *args], env=self.env, check=True)

    def key(self, action: str, key: str) -> None:
        self.do(action, "--window", self.win, key)

    def wait_for(self, driver: str, timeout: float = 120.0) -> None:
        """Until the window's title says ``driver`` is driving."""
        deadline = time.time() + timeout
        while time.time() < deadline:
            p = subprocess.run(["xdotool", "getwindowname", self.win], env=self.env,
                               capture_output=True, text=True)  # fmt: skip
            if p.stdout.strip().endswith(f": {driver} driving"):
                return
            time.sleep(0.05)
        raise AssertionError(f"the title never said {driver!r} drives (last: {p.stdout!r})")


def _session(env, out: Path, script, *extra):
    args = ["run", "--env", "pusher_push", "--smoke", "--arms", "hil", "--quiet",
            "--interventions", "human", "--out", out, *extra]  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-m", "hilserl.cli", *map(str, args)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    script(Operator(env, proc))
    stdout, stderr = proc.communicate(timeout=180)
    return proc.returncode, stderr


def _drive(op: Operator) -> None:
    """Each takeover and hand-back waits until the run shows it (the window's title names the
    driver), so a slow step or an evaluation between two polls cannot merge or drop one."""
    op.key("keydown", "space")  # take over with the keyboard, steer right
    op.key("keydown", "Right")
    op.wait_for("YOU")
    time.sleep(0.3)
    op.key("keyup", "Right")
    op.key("keyup", "space")  # hand back
    op.wait_for("policy")
    op.do("mousemove", "--window", op.win, "200", "300")  # take over with the mouse
    op.do("mousedown", "--window", op.win, "1")
    op.wait_for("YOU")
    time.sleep(0.3)
    op.do("mouseup", "--window", op.win, "1")
    op.wait_for("policy")
    op.key("key", "s")  # mark the episode a success


@pytest.fixture(scope="module")
def session(display, tmp_path_factory):
    out = tmp_path_factory.mktemp("human") / "live"
    rc, stderr = _session(display, out, _drive)
    assert rc == 0, stderr
    return out


def _online_rows(run: Path, n_online: int) -> torch.Tensor:
    rp = torch.load(run / "state" / "hil.pt", weights_only=True)["replay"]
    return rp["data"][rp["data"].shape[0] - n_online :][: int(rp["n_online"])]


@NEEDS_X
def test_takeover_handback_and_marks_reach_the_stored_transitions(session):
    rec = torch.load(session / "interventions.pt", weights_only=True)
    m = json.loads((session / "metrics.json").read_text())
    iv, human = rec["is_intervention"], rec["human"]
    assert len(iv) == m["hil_steps"] == len(human["takeover"])
    assert 0 < int(iv.sum()) == m["interventions"] < len(iv)  # took over, then handed back
    assert torch.equal(iv, human["takeover"])
    starts = int(((iv[1:].int() - iv[:-1].int()) == 1).sum()) + int(iv[0])
    assert starts >= 2  # the keyboard takeover and the mouse one
    assert torch.isfinite(rec["action"][iv]).all() and torch.isnan(rec["action"][~iv]).all()
    marked = (human["mark"] == 1).nonzero().flatten().tolist()
    assert len(marked) == 1
    rows = _online_rows(session, m["hil_steps"])
    terminated = rows[:, -2]
    assert terminated[marked[0]] == 1.0  # the success mark ended that episode
    # the operator's actions are the stored actions of those steps (both buffers)
    o, a = 18, 2
    assert torch.equal(rows[iv][:, o : o + a], rec["action"][iv])
    assert (session / "viewer.png").stat().st_size > 0  # the screenshot, at the first takeover


@NEEDS_X
def test_a_recorded_session_replays_bit_identically(session, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}  # no window needed to replay
    p = _cli("run", "--env", "pusher_push", "--smoke", "--arms", "hil", "--quiet",
             "--interventions", "human", "--human-replay", session, "--out", tmp_path / "re",
             env=env)  # fmt: skip
    assert p.returncode == 0, p.stderr
    a = torch.load(session / "state" / "hil.pt", weights_only=True)
    b = torch.load(tmp_path / "re" / "state" / "hil.pt", weights_only=True)
    assert torch.equal(a["replay"]["data"], b["replay"]["data"])
    for k, v in a["sac"]["actor"].items():
        assert torch.equal(v, b["sac"]["actor"][k])
    ma = json.loads((session / "metrics.json").read_text())
    mb = json.loads((tmp_path / "re" / "metrics.json").read_text())
    assert {k: v for k, v in ma.items() if k != "wall_clock"} == {
        k: v for k, v in mb.items() if k != "wall_clock"}  # fmt: skip


@NEEDS_X
def test_closing_the_window_stops_safely_and_the_run_resumes(display, tmp_path):
    out = tmp_path / "closed"

    def close_early(op: Operator) -> None:
        op.key("keydown", "space")
        op.wait_for("YOU")  # the takeover has taken a step (an evaluation may hold the first)
        op.key("keyup", "space")
        op.key("key", "Escape")

    rc, stderr = _session(display, out, close_early)
    assert rc == EXIT_INTERRUPTED and "--resume" in stderr and "Traceback" not in stderr
    assert not (out / "metrics.json").exists() and (out / "state" / "hil.pt").is_file()
    snap = torch.load(out / "state" / "hil.pt", weights_only=True)
    kept = int(snap["step"])
    assert 0 < kept < 200 and len(snap["intervener"]["log"]["mark"]) == kept
    took = snap["iv_log"]["is_intervention"]
    assert int(took.sum()) > 0  # the takeover before the close is kept
    rc, stderr = _session(display, out, lambda op: None, "--resume")
    assert rc == 0, stderr
    rec = torch.load(out / "interventions.pt", weights_only=True)
    assert len(rec["is_intervention"]) == 200 and torch.equal(rec["is_intervention"][:kept], took)


VIEWER_TAP = """
import subprocess, sys, time
from hilserl import tasks
from hilserl.viewing.human import Viewer
v = Viewer(tasks.get("pusher_push").make_env())
v.poll()
win = subprocess.run(["xdotool", "search", "--name", "human in the loop"], capture_output=True,
                     text=True).stdout.split()[0]
for args in (["key", "--window", win, "space"], ["click", "--window", win, "1"]):
    subprocess.run(["xdotool", *args], check=True)  # pressed and released before the next poll
    time.sleep(0.5)
    took, clicked = v.poll(), v.clicked
    print(took, clicked, v.poll(), flush=True)
v.close()
"""


def test_a_takeover_pressed_and_released_between_two_steps_is_not_lost(display):
    """A slow step (an evaluation, a screenshot) can hold the next poll back; a tap of space or a
    click in between still takes one step, and only one."""
    p = subprocess.run([sys.executable, "-c", VIEWER_TAP], env=display, capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    assert p.stdout.splitlines() == ["True False False", "True True False"], p.stderr
