"""Nothing lost, nothing trusted blindly: bad files, arbitrary input, interruption and resume."""

import json
import os
import pickle
import signal
import subprocess
import sys
import time
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hilserl import cli
from hilserl.config import RunConfig
from hilserl.core.io import RunFileError, atomic_child_path, atomic_write_json
from hilserl.core.policies import load_actor, load_policy

# a small real run: ~10 s, long enough to be killed half-way
SMALL = ["--corr-episodes", "4", "--prior-steps", "200", "--hil-steps", "600",
         "--scratch-steps", "600", "--eval-interval", "100", "--eval-episodes", "5",
         "--test-episodes", "5", "--learning-starts", "50", "--batch-size", "64",
         "--quiet"]  # fmt: skip


# ---- the env under arbitrary actions ---------------------------------------------------------
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.one_of(
        st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=0, max_size=4),
        st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=2),
    )
)
def test_env_accepts_valid_and_rejects_bad_actions_with_value_error(values):
    env = gym.make("hilserl/PusherReach-v0").unwrapped
    env.reset(seed=0)
    a = np.array(values, dtype=np.float64)
    valid = a.shape == (2,) and np.isfinite(a).all()
    if valid:
        obs, r, term, trunc, info = env.step(a)
        assert np.isfinite(obs).all() and np.isfinite(r) and not term
        assert abs(info["reward_ctrl"]) <= 0.2 + 1e-9  # clipped to the box before the cost
    else:
        with pytest.raises(ValueError, match="action"):
            env.step(a)


# ---- the CLI under arbitrary flag values -----------------------------------------------------
NUMERIC_FLAGS = ["seed", "corr-episodes", "prior-steps", "hil-steps", "scratch-steps",
                 "eval-interval", "eval-episodes", "threshold", "success-radius", "lr", "gamma",
                 "tau", "alpha", "utd", "n-critics", "batch-size", "learning-starts",
                 "eval-seed-start", "torch-threads"]  # fmt: skip


@settings(max_examples=120, deadline=None)
@given(
    flag=st.sampled_from(NUMERIC_FLAGS),
    value=st.one_of(
        st.integers(-(10**12), 10**12).map(str),
        st.floats(allow_nan=True, allow_infinity=True).map(str),
        st.text(max_size=8),
    ),
)
def test_cli_run_with_arbitrary_flag_values_validates_or_errors_cleanly(flag, value):
    import contextlib
    import io

    import hilserl.experiment as experiment

    ran = []

    def fake_run(cfg, **kw):  # everything up to training: parse, resolve, validate
        c = cfg.resolved()
        c.validate()
        ran.append(c)
        raise SystemExit(0)

    buf = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stderr(buf):
        mp.setattr(experiment, "run", fake_run)
        try:
            code = cli.main(["run", f"--{flag}={value}", "--quiet"])
        except SystemExit as e:
            code = e.code
    err = buf.getvalue()
    assert code in (0, 2)
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in err
    else:  # it validated: exactly one resolved config, holding the value given on the flag
        assert len(ran) == 1
        field = flag.replace("-", "_")
        got = getattr(ran[0], field)
        assert str(got) == str(value) or float(got) == pytest.approx(float(value)), (field, got)


# ---- untrusted checkpoint files --------------------------------------------------------------
class Evil:
    """A pickle that would write ``marker`` if it were ever unpickled."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"echo pwned > {self.marker}",))


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("r") / "run"
    subprocess.run(
        [sys.executable, "-m", "hilserl.cli", "run", "--smoke", "--out", str(out), "--quiet"],
        check=True,
        capture_output=True,
    )
    return out


def test_truncated_checkpoint_is_a_clear_error(finished_run, tmp_path):
    bad = tmp_path / "run"
    bad.mkdir()
    (bad / "config.json").write_bytes((finished_run / "config.json").read_bytes())
    data = (finished_run / "hil_actor.pt").read_bytes()
    (bad / "hil_actor.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(RunFileError, match="not a valid hilserl checkpoint"):
        load_policy("hil", bad)


def test_foreign_pickle_is_refused_and_never_executed(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pt"
    torch.save({"format": "hilserl-actor-v1", "x": Evil(marker)}, path)
    with pytest.raises(RunFileError):
        load_actor(path)
    raw = tmp_path / "raw.pt"
    raw.write_bytes(pickle.dumps(Evil(marker)))
    with pytest.raises(RunFileError):
        load_actor(raw)
    assert not marker.exists()
    pickle.loads(raw.read_bytes())  # the payload is real: unpickled it does write the marker
    assert marker.exists()


def test_wrong_shapes_and_wrong_env_are_refused(finished_run, tmp_path):
    ck = torch.load(finished_run / "hil_actor.pt", weights_only=True)
    ck2 = dict(ck, hidden=[32, 32])
    torch.save(ck2, tmp_path / "shapes.pt")
    with pytest.raises(RunFileError, match="do not match"):
        load_actor(tmp_path / "shapes.pt")
    torch.save(dict(ck, env_id="Reacher-v5"), tmp_path / "env.pt")
    with pytest.raises(RunFileError, match="Reacher-v5"):
        load_actor(tmp_path / "env.pt", expect_env_id="hilserl/PusherReach-v0")
    torch.save({"format": "something-else"}, tmp_path / "foreign.pt")
    with pytest.raises(RunFileError, match="not a hilserl actor"):
        load_actor(tmp_path / "foreign.pt")
    nan = dict(ck, state_dict={k: v * float("nan") for k, v in ck["state_dict"].items()})
    torch.save(nan, tmp_path / "nan.pt")
    with pytest.raises(RunFileError, match="non-finite"):
        load_actor(tmp_path / "nan.pt")


def test_random_bytes_and_zip_garbage(tmp_path):
    (tmp_path / "rand.pt").write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(RunFileError):
        load_actor(tmp_path / "rand.pt")
    with zipfile.ZipFile(tmp_path / "zip.pt", "w") as z:
        z.writestr("archive/data.pkl", b"garbage")
    with pytest.raises(RunFileError):
        load_actor(tmp_path / "zip.pt")


def test_render_cli_on_bad_run_dirs_is_one_line(finished_run, tmp_path, hilserl_cmd):
    not_run = tmp_path / "empty"
    not_run.mkdir()
    for run_dir, needle in [(not_run, "not a run directory"), (tmp_path / "nope", "not found")]:
        p = subprocess.run(
            [
                *hilserl_cmd,
                "render",
                "--run",
                str(run_dir),
                "--policy",
                "hil",
                "--out",
                str(tmp_path / "v.mp4"),
            ],
            capture_output=True,
            text=True,
        )
        assert p.returncode == 2 and needle in p.stderr and "Traceback" not in p.stderr
        assert len(p.stderr.strip().splitlines()) == 1


def test_unwritable_output_folder_is_one_line(hilserl_cmd, tmp_path):
    if os.geteuid() == 0:
        target = "/proc/hilserl-cannot-write-here"  # root ignores permission bits; /proc does not
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        target = str(ro / "run")
    p = subprocess.run(
        [*hilserl_cmd, "run", "--smoke", "--out", target, "--quiet"], capture_output=True, text=True
    )
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_atomic_json_never_leaves_a_partial_file(tmp_path):
    path = tmp_path / "m.json"
    atomic_write_json(path, {"a": 1})
    with pytest.raises(ValueError):
        atomic_write_json(path, {"bad": float("nan")})  # fails while serialising
    assert json.loads(path.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]


def test_a_child_writer_that_starts_late_cannot_leave_a_temp_file(tmp_path):
    """ffmpeg, spawned as the render is interrupted, may open its output after the parent gave
    up: the temp file's folder is gone by then, so nothing is created beside the target."""
    out = tmp_path / "v.mp4"
    with pytest.raises(KeyboardInterrupt), atomic_child_path(out, suffix=".mp4") as tmp:
        tmp.write_bytes(b"half a video")
        raise KeyboardInterrupt
    with pytest.raises(FileNotFoundError):
        tmp.write_bytes(b"the late child")  # open(O_CREAT) in a folder that no longer exists
    assert list(tmp_path.iterdir()) == []
    with atomic_child_path(out, suffix=".mp4") as tmp:
        tmp.write_bytes(b"a video")
    assert out.read_bytes() == b"a video" and [p.name for p in tmp_path.iterdir()] == ["v.mp4"]


def test_config_rejects_overlapping_eval_and_training_seeds():
    with pytest.raises(ValueError, match="overlap"):
        RunConfig(seed=0, eval_seed_start=1_000_010).validate()
    with pytest.raises(ValueError, match="overlap"):
        RunConfig(seed=0, test_seed_start=3_000_010).validate()
    RunConfig(seed=5, eval_seed_start=7_000_000).validate()


def test_stop_pool_leaves_no_manager_thread_for_the_exit_hook():
    """A pool stopped mid-job must not leave its manager thread running: at exit Python <= 3.11
    writes to that thread's wakeup pipe while the thread closes it, and the race prints a
    traceback ("OSError: [Errno 9] Bad file descriptor") under a run's one-line message. The
    manager outlived the old stop_pool about two times in five; three pools make it show."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from hilserl.core.system import stop_pool, worker_init

    for _ in range(3):
        pool = ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn"),
                                   initializer=worker_init, initargs=(os.getpid(),))  # fmt: skip
        pool.submit(time.sleep, 60)
        time.sleep(0.3)
        manager = pool._executor_manager_thread
        stop_pool(pool, grace_s=10)
        assert not manager.is_alive()


# ---- kill mid-way, then resume ---------------------------------------------------------------
def test_sigterm_keeps_finished_artefacts_and_resume_matches_uninterrupted(tmp_path, hilserl_cmd):
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    subprocess.run(
        [*hilserl_cmd, "run", *SMALL, "--out", str(ref)], check=True, capture_output=True
    )
    proc = subprocess.Popen(
        [*hilserl_cmd, "run", *SMALL, "--out", str(cut)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    # both arms (two processes) have written a snapshot: the cut lands mid-run on either one
    while not all((cut / "state" / f"{arm}.pt").exists() for arm in ("hil", "scratch")):
        assert proc.poll() is None and time.time() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted; kept" in err and "--resume" in err and "Traceback" not in err
    assert not (cut / "metrics.json").exists()
    for name in ("config.json", "corrections.pt", "prior_actor.pt"):
        assert (cut / name).is_file()
    # each arm's last snapshot survives intact and loads
    for arm in ("hil", "scratch"):
        torch.load(cut / "state" / f"{arm}.pt", weights_only=True)

    p = subprocess.run(
        [*hilserl_cmd, "run", *SMALL, "--out", str(cut), "--resume"], capture_output=True, text=True
    )
    assert p.returncode == 0, p.stderr
    a = json.loads((ref / "metrics.json").read_text())
    b = json.loads((cut / "metrics.json").read_text())
    a.pop("wall_clock"), b.pop("wall_clock")
    assert a == b


def test_resume_refuses_changed_settings_and_missing_runs(tmp_path, hilserl_cmd):
    p = subprocess.run(
        [*hilserl_cmd, "run", "--smoke", "--out", str(tmp_path / "none"), "--resume"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and "nothing to resume" in p.stderr
    out = tmp_path / "r"
    out.mkdir()
    atomic_write_json(
        out / "config.json", {**RunConfig(smoke=True).resolved().__dict__, "seed": 99}
    )
    p = subprocess.run(
        [*hilserl_cmd, "run", "--smoke", "--out", str(out), "--resume"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and "differ" in p.stderr and "seed" in p.stderr
