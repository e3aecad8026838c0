"""Hostile input, table-driven: each row is a command, the exit it must give, the words its one
error line must hold, and a check that nothing finished changed. Then the run-folder and sweep
guarantees: one run per folder, locks, fingerprinted state, comparable pooling."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from hilserl.experiment.snapshot import locked

CLI = [sys.executable, "-m", "hilserl.cli"]


def cli(*args, timeout=300):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def one_line_error(p, exit_code: int, needle: str) -> None:
    assert p.returncode == exit_code, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert needle in lines[0], lines[0]


def snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in folder.rglob("*") if p.is_file() and p.name != ".lock"}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished smoke run whose files every bad command below must leave untouched."""
    out = tmp_path_factory.mktemp("fin") / "run"
    p = cli("run", "--smoke", "--quiet", "--out", out)
    assert p.returncode == 0, p.stderr
    return out


CASES = [
    (["run", "--awac-max-weight", "-1"], "--awac-max-weight must be"),
    (["run", "--bc-weight", "-1"], "--bc-weight must be"),
    (["run", "--bc-decay-steps", "0"], "--bc-decay-steps must be"),
    (["run", "--log-std-init", "1e9"], "--log-std-init must be"),
    (["run", "--eval-seed-start", "-1"], "--eval-seed-start must be"),
    (["run", "--test-seed-start", "-5"], "--test-seed-start must be"),
    (["run", "--seed", "1000000000000"], "--seed must be"),
    (["run", "--hidden", "100000000"], "--hidden"),
    (["run", "--actor-hidden", "0"], "--actor-hidden needs"),
    (["run", "--scratch-set", "hidden=0"], "--scratch-set hidden needs"),
    (["run", "--scratch-set", "actor_hidden=0,8"], "--scratch-set actor_hidden needs"),
    (["run", "--n-critics", "10000000"], "--n-critics must be"),
    (["run", "--batch-size", "1000000000000"], "--batch-size must be"),
    (["run", "--batch-size", str(2**62)], "--batch-size must be"),
    (["run", "--hil-steps", "100000000000"], "--hil-steps must be"),
    (["run", "--scratch-steps", "100000000000"], "--scratch-steps must be"),
    (["run", "--utd", "1000000000"], "--utd must be"),
    (["run", "--hidden", *["4096"] * 8, "--n-critics", "64"], "this run needs about"),
    (["run", "--torch-threads", "100000"], "--torch-threads must be"),
    (["run", "--activation", "sparkle"], "--activation: invalid choice"),
    (["run", "--device", "cuda:abc"], "--device must be"),
    (["run", "--arms", ""], "--arms must name"),
    (["run", "--env", "Reacher-v5"], "unknown task"),
    (["run", "--env", "nosuchmodule:SPEC"], "cannot import"),
    (["render", "--seed", "-1", "--policy", "expert", "--out", "x.mp4"], "--seed must be"),
    (["render", "--episodes", "100000000", "--policy", "expert", "--out", "x.mp4"], "--episodes"),
    (["sweep", "--out", "a", "b", "--smoke"], "unrecognized arguments"),
]
if not torch.cuda.is_available():
    CASES.append((["run", "--device", "cuda"], "no CUDA device"))


@pytest.mark.parametrize("args,needle", CASES, ids=[" ".join(a)[:60] for a, _ in CASES])
def test_bad_input_is_one_line_exit_2_and_changes_nothing(finished, tmp_path, args, needle):
    before = snapshot(finished)
    args = [str(tmp_path / a) if a == "x.mp4" else a for a in args]
    extra = ["--out", str(finished), "--quiet"] if args[0] == "run" else []
    p = cli(*args, *extra, timeout=120)
    one_line_error(p, 2, needle)
    assert snapshot(finished) == before
    assert not (tmp_path / "x.mp4").exists()


def test_interrupted_force_leaves_an_unfinished_folder_that_resumes(finished, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(finished, out)
    args = ["run", "--smoke", "--quiet", "--out", out, "--force", "--hil-steps", "150"]
    proc = subprocess.Popen([*CLI, *map(str, args)], stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60  # until the new run has replaced the old one's prior

    def replaced() -> bool:  # the new config written and the new run's prior saved
        try:
            new = json.loads((out / "config.json").read_text())["hil_steps"] == 150
        except (OSError, ValueError, KeyError):
            return False
        return new and (out / "state" / "prior.pt").exists()

    while time.time() < deadline and not replaced():
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # never a mix: the old run's metrics and actors are gone, the new config is there
    assert not (out / "metrics.json").exists()
    assert not (out / "hil_actor.pt").exists()
    assert json.loads((out / "config.json").read_text())["hil_steps"] == 150
    p = cli(*args[:-3], "--hil-steps", "150", "--resume")
    assert p.returncode == 0, p.stderr
    assert json.loads((out / "metrics.json").read_text())["hil_steps"] == 150


def test_a_locked_run_folder_is_refused(finished):
    before = snapshot(finished)
    with locked(finished):
        p = cli("run", "--smoke", "--quiet", "--out", finished, "--force")
    one_line_error(p, 2, "another hilserl run is using")
    assert snapshot(finished) == before


def test_resume_into_a_hybrid_is_refused(finished, tmp_path):
    out = tmp_path / "r"
    shutil.copytree(finished, out)
    (out / "metrics.json").unlink()
    cfg = json.loads((out / "config.json").read_text())
    (out / "config.json").write_text("{}")
    one_line_error(cli("run", "--smoke", "--quiet", "--out", out, "--resume"), 2, "differ")
    # a config that matches but state written under other settings: the fingerprint says so
    (out / "config.json").write_text(json.dumps(cfg))
    state = torch.load(out / "state" / "hil.pt", weights_only=True)
    state["fingerprint"] = "0" * 16
    torch.save(state, out / "state" / "hil.pt")
    one_line_error(cli("run", "--smoke", "--quiet", "--out", out, "--resume"), 2, "fingerprint")


def test_sweep_refuses_a_finished_folder_with_other_flags_and_force_redoes_it(tmp_path):
    out = tmp_path / "sw"
    assert cli("sweep", "--seeds", "5", "--out", out, "--smoke", "--quiet").returncode == 0
    first = (out / "seed5" / "metrics.json").read_bytes()
    p = cli("sweep", "--seeds", "5", "--out", out, "--smoke", "--quiet", "--lr", "1e-3")
    one_line_error(p, 2, "other settings")
    assert (out / "seed5" / "metrics.json").read_bytes() == first
    p = cli("sweep", "--seeds", "5", "--out", out, "--smoke", "--quiet", "--lr", "1e-3", "--force")
    assert p.returncode == 0, p.stderr
    assert json.loads((out / "seed5" / "config.json").read_text())["lr"] == 1e-3


def test_sweep_refuses_a_swept_value_that_smoke_clamps(tmp_path):
    out = tmp_path / "s"
    p = cli("sweep", "--seeds", "5", "--out", out, "--smoke", "--hil-steps", "150", "900")
    one_line_error(p, 2, "clamped by --smoke")


def test_report_refuses_to_pool_unlike_runs_and_nan(finished, tmp_path):
    a, b = tmp_path / "runs" / "a", tmp_path / "runs" / "b"
    for d in (a, b):
        shutil.copytree(finished, d)
    m = json.loads((b / "metrics.json").read_text())
    (b / "metrics.json").write_text(json.dumps(m | {"seed": 1, "n_pooled": 7}))
    one_line_error(cli("report", tmp_path / "runs"), 2, "differ in n_pooled")
    (b / "metrics.json").write_text(json.dumps(m | {"seed": 1}))
    text = (
        (a / "metrics.json")
        .read_text()
        .replace(
            f'"hil_best_metric": {json.loads((a / "metrics.json").read_text())["hil_best_metric"]}',
            '"hil_best_metric": NaN',
        )
    )
    (a / "metrics.json").write_text(text)
    one_line_error(cli("report", tmp_path / "runs"), 2, "hil_best_metric")


def test_every_numeric_run_flag_declares_a_domain():
    import dataclasses
    import typing

    from hilserl.config import RunConfig

    hints = typing.get_type_hints(RunConfig)
    for f in dataclasses.fields(RunConfig):
        kind = hints[f.name]
        args = typing.get_args(kind) or (kind,)
        if any(a in (int, float) for a in args) and f.name not in ():
            assert "domain" in f.metadata, f.name


def test_no_process_left_after_sigkill_of_a_run(tmp_path):
    """A run's scratch worker exits when its parent is SIGKILLed."""
    out = tmp_path / "k"
    cmd = [*CLI, "run", "--smoke", "--quiet", "--out", str(out), "--scratch-steps", "3000",
           "--eval-interval", "100"]  # fmt: skip
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    _wait_for(out / "state" / "scratch.pt", timeout=60)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    # the worker stops at its next step, then exits within its grace
    assert _no_process_in_session(proc.pid, timeout=30), "a worker outlived its parent"


def _sweep_proc(out: Path) -> subprocess.Popen:
    cmd = [*CLI, "sweep", "--seeds", "5", "6", "--workers", "2", "--out", str(out), "--smoke",
           "--quiet", "--scratch-steps", "2000", "--eval-interval", "100"]  # fmt: skip
    return subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _wait_for(path: Path, timeout: float = 90) -> None:
    deadline = time.time() + timeout
    while not path.exists() and time.time() < deadline:
        time.sleep(0.1)
    assert path.exists(), f"{path} never appeared"


def _no_process_in_session(sid: int, timeout: float = 40) -> bool:
    deadline = time.time() + timeout
    while time.time() < deadline:
        alive = subprocess.run(["pgrep", "-s", str(sid)], capture_output=True, text=True)
        if not alive.stdout.strip():
            return True
        time.sleep(0.5)
    return False


def test_sigkill_of_a_sweep_leaves_no_live_worker(tmp_path):
    proc = _sweep_proc(tmp_path / "sw")
    _wait_for(tmp_path / "sw" / "seed5" / "state" / "hil.pt")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert _no_process_in_session(proc.pid), "a sweep worker outlived its parent"


@pytest.mark.parametrize("attempt", [0])  # more timings under -m slow, below
def test_sigint_to_a_sweeps_group_never_deadlocks(tmp_path, attempt):
    proc = _sweep_proc(tmp_path / "sw")
    _wait_for(tmp_path / "sw" / "seed5" / "state" / "prior.pt")
    time.sleep(0.3 * attempt)  # land the signal at different points
    os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("sweep did not exit within 60 s of SIGINT to its group")
    assert proc.returncode == 130, proc.stderr.read()
    assert _no_process_in_session(proc.pid)


@pytest.mark.slow
@pytest.mark.parametrize("attempt", range(12))
def test_sigint_to_a_sweeps_group_never_deadlocks_many_times(tmp_path, attempt):
    test_sigint_to_a_sweeps_group_never_deadlocks(tmp_path, attempt % 6)


def _unfinished_copy(finished: Path, dst: Path) -> Path:
    shutil.copytree(finished, dst)
    (dst / "metrics.json").unlink()
    return dst


@pytest.mark.parametrize(
    "file,damage,needle",
    [
        ("state/hil.pt", lambda s: s.pop("sac"), "is damaged"),
        ("state/hil.pt", lambda s: s["sac"]["actor"].__setitem__(
            "mean.weight", s["sac"]["actor"]["mean.weight"] * float("nan")), "non-finite"),
        ("state/prior.pt", lambda s: s.pop("critic"), "is damaged"),
        ("corrections.pt", lambda s: s.pop("episode_return"), "lacks episode_return"),
    ],
    ids=["state-missing-key", "state-nan-weights", "prior-missing-key", "corrections-no-return"],
)  # fmt: skip
def test_damaged_run_files_are_one_line_naming_the_file(finished, tmp_path, file, damage, needle):
    out = _unfinished_copy(finished, tmp_path / "r")
    snap = torch.load(out / file, weights_only=True)
    damage(snap)
    torch.save(snap, out / file)
    p = cli("run", "--smoke", "--quiet", "--out", out, "--resume")
    one_line_error(p, 2, needle)
    assert file.split("/")[-1] in p.stderr


def test_a_failing_video_keeps_the_results(tmp_path):
    out = tmp_path / "v"
    env = dict(os.environ, MUJOCO_GL="bogus")
    p = subprocess.run([*CLI, "run", "--smoke", "--quiet", "--out", str(out), "--video"],
                       capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
    one_line_error(p, 2, "cannot render")
    assert (out / "metrics.json").is_file() and not (out / "video.mp4").exists()


def test_piping_into_head_keeps_training(tmp_path):
    out = tmp_path / "p"
    cmd = f"{sys.executable} -m hilserl.cli run --smoke --quiet --out {out} | head -1"
    p = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True,
                       timeout=300)  # fmt: skip
    assert "Traceback" not in p.stderr and "Broken pipe" not in p.stderr, p.stderr
    assert p.returncode == 0 and len(p.stdout.splitlines()) == 1
    assert (out / "metrics.json").is_file()


def test_sigterm_to_render_leaves_no_temp_file(tmp_path):
    out = tmp_path / "v.mp4"
    proc = subprocess.Popen(
        [*CLI, "render", "--policy", "expert", "--episodes", "200", "--out", str(out)],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 60
    while not list(tmp_path.glob(".v.mp4.*")) and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    assert proc.returncode == 130, proc.stderr.read()
    assert list(tmp_path.iterdir()) == []
