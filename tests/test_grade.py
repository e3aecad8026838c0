"""`hilserl grade`, `hilserl export` and the leaderboard: any policy on a task's test seeds."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomllib
import torch

import hilserl
from hilserl import tasks
from hilserl.config import RunConfig, seed_sets
from hilserl.core.io import RunFileError
from hilserl.core.policies import actor_checkpoint
from hilserl.interop.grade import grade, grading_seeds, load_graded_policy
from hilserl.learners.nets import Actor

ROOT = Path(__file__).resolve().parents[1]
REACH = tasks.get("pusher_reach")


def cli(*args, env=None):
    return subprocess.run(
        [sys.executable, "-m", "hilserl.cli", *map(str, args)],
        capture_output=True, text=True, cwd=ROOT, env=env, timeout=300,
    )  # fmt: skip


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """An actor checkpoint for reach (an untrained actor: any policy will do)."""
    path = tmp_path_factory.mktemp("ck") / "actor.pt"
    actor = Actor(10, 2, (32, 32), gen=torch.Generator().manual_seed(3), obs_scale=REACH.obs_scale)
    with torch.no_grad():
        actor.log_std.bias.fill_(-3.0)
    torch.save(actor_checkpoint(actor, RunConfig(hidden=[32, 32], activation="relu")), path)
    return path


def test_grading_is_deterministic_and_on_the_test_seeds_only(monkeypatch):
    import hilserl.interop.grade as grade_mod

    used = []

    class Spy(grade_mod.Evaluator):
        def __init__(self, spec, seeds, *a, **kw):
            used.extend(seeds)
            super().__init__(spec, seeds, *a, **kw)

    monkeypatch.setattr(grade_mod, "Evaluator", Spy)
    a = grade(REACH, load_graded_policy("random", REACH), 8, "random")
    b = grade(REACH, load_graded_policy("random", REACH), 8, "random")
    assert a == b and a["episodes"] == 8 and len(a["outcomes"]) == 8
    assert used == list(grading_seeds(REACH, 8)) * 2
    for seed in range(10):  # never a training, corrections or validation seed of any run
        s = seed_sets(RunConfig(seed=seed).resolved())
        for name in ("training", "corrections", "validation"):
            assert not set(used) & set(s[name]), name
    assert set(used) <= set(s["test"])  # the seeds every run reports its success on


def test_a_checkpoint_its_callable_and_its_onnx_export_give_the_same_outcomes(
    checkpoint, tmp_path, monkeypatch
):
    pytest.importorskip("onnxruntime")
    from hilserl.core.policies import load_actor
    from hilserl.interop.onnx import export_actor, task_observations

    onnx = tmp_path / "actor.onnx"
    diff = export_actor(load_actor(checkpoint), onnx, task_observations(REACH, 1_000))
    assert diff <= 1e-5
    monkeypatch.setenv("HILSERL_TEST_ACTOR", str(checkpoint))
    refs = (str(checkpoint), "tests.graded_policies:from_checkpoint", str(onnx))
    grades = [grade(REACH, load_graded_policy(ref, REACH), 10, ref) for ref in refs]
    ck, fn, ox = ([o["success"] for o in g["outcomes"]] for g in grades)
    assert ck == fn == ox
    # a batch of 10, one observation at a time, onnxruntime: matmuls that round differently
    d = [[o["final_distance"] for o in g["outcomes"]] for g in grades]
    assert np.allclose(d[0], d[1], atol=1e-6) and np.allclose(d[0], d[2], atol=1e-6)


@pytest.mark.parametrize(
    "policy, needle",
    [
        ("tests.graded_policies:nan_at_step_2",
         "episode seed 4000000, at step 2: the policy returned a non-finite"),
        ("tests.graded_policies:wrong_shape",
         "episode seed 4000000 (and the others in lockstep), at step 0: the policy returned "
         "actions of shape (3, 3)"),
        ("tests.graded_policies:raises",
         "episode seed 4000000, at step 0: tests.graded_policies:raises raised RuntimeError"),
        ("tests.graded_policies:nothing", "cannot import it"),
        ("no/such/run", "give a run directory"),
        ("missing.pt", "not found"),
    ],
)  # fmt: skip
def test_a_broken_policy_is_one_line_naming_episode_and_step(policy, needle):
    p = cli("grade", "--env", "pusher_reach", "--policy", policy, "--episodes", 3)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], p.stderr


def test_grade_cli_against_json_and_leaderboard(checkpoint, tmp_path):
    lb, out = tmp_path / "lb.jsonl", tmp_path / "g.json"
    p = cli("grade", "--env", "pusher_reach", "--policy", "expert", "--against", "random",
            "--episodes", 10, "--json", out, "--leaderboard", lb)  # fmt: skip
    assert p.returncode == 0, p.stderr
    g = json.loads(out.read_text())
    assert g["hilserl_version"] == hilserl.__version__ and g["env_id"] == REACH.env_id
    assert g["seeds"] == [4_000_000, 4_000_009] and g["successes"] == 10
    assert g["comparison"]["excludes_zero"] and g["comparison"]["diff_ci"][0] > 0
    for ref, name in ((checkpoint, "untrained"), ("tests.graded_policies:still", "still")):
        assert cli("grade", "--policy", ref, "--episodes", 10, "--name", name,
                   "--leaderboard", lb).returncode == 0  # fmt: skip
    rows = [json.loads(ln) for ln in lb.read_text().splitlines()]
    assert [r["policy"] for r in rows] == ["expert", "untrained", "still"]
    table = cli("report", "--leaderboard", lb).stdout
    order = [ln.split()[1] for ln in table.splitlines() if ln[:1].isdigit()]
    assert order[0] == "expert" and set(order) == {"expert", "untrained", "still"}
    lb.write_text(lb.read_text() + "{not json\n")
    p = cli("report", "--leaderboard", lb)
    assert p.returncode == 2 and "not a JSON line" in p.stderr and "Traceback" not in p.stderr


def test_grade_an_sb3_model(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    env = REACH.make_env()
    model = sb3.SAC("MlpPolicy", env, learning_starts=50, seed=0, verbose=0)
    model.learn(120)
    model.save(tmp_path / "sac.zip")
    g = grade(REACH, load_graded_policy(str(tmp_path / "sac.zip"), REACH), 5, "sb3")
    assert g["episodes"] == 5 and all(np.isfinite(o["final_distance"]) for o in g["outcomes"])
    (tmp_path / "bad.zip").write_bytes(b"PK not really")
    with pytest.raises(RunFileError, match="not a Stable-Baselines3 model"):
        load_graded_policy(str(tmp_path / "bad.zip"), REACH)


def test_an_actor_is_matched_to_its_task_however_the_run_spelled_it(tmp_path):
    """A run made with --env pusher_push records that name; export asks for the env id."""
    from hilserl.core.policies import load_actor

    cfg = RunConfig(env_id="pusher_push", hidden=[16]).resolved()
    env = tasks.get("pusher_push").make_env()
    dims = env.observation_space.shape[0], env.action_space.shape[0]
    env.close()
    path = tmp_path / "hil_actor.pt"
    torch.save(actor_checkpoint(Actor(*dims, (16,)), cfg), path)
    for ref in ("pusher_push", "hilserl/PusherPush-v0"):
        assert load_actor(path, expect_env_id=ref).obs_dim == dims[0]
    with pytest.raises(RunFileError, match="was trained on 'pusher_push'"):
        load_actor(path, expect_env_id="hilserl/PusherReach-v0")


def test_export_cli_refuses_overwrite_and_checks_the_run(tmp_path):
    pytest.importorskip("onnxruntime")
    p = cli("export", "--run", tmp_path / "none", "--out", tmp_path / "a.onnx")
    assert p.returncode == 2 and "not found" in p.stderr
    (tmp_path / "a.onnx").write_bytes(b"x")
    p = cli("export", "--run", tmp_path, "--out", tmp_path / "a.onnx")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


def test_package_versions_agree():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["project"]["version"] == hilserl.__version__
