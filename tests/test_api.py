"""hilserl.api: envs the project does not ship go through the whole pipeline.

A third-party point-mass env (``tests/thirdparty_env.py``, registered through ``make_task``'s
``entry_point``) with an expert written here runs end to end, serially, with the scratch arm in
a spawned process, and with an unpicklable (lambda) metric; gymnasium's own Reacher-v5 runs with
a 2-link inverse-kinematics expert written here; bad tasks fail early with one clear line.
"""

import json
import pickle
import subprocess

import gymnasium as gym
import numpy as np
import pytest

from hilserl.api import Budgets, TaskSpec, make_task, run
from hilserl.core.io import safe_torch_load
from tests import thirdparty_env as te

FILES = ("metrics.json", "config.json", "corrections.pt", "prior_actor.pt", "hil_actor.pt",
         "scratch_actor.pt", "curve.png")  # fmt: skip


def point_expert(obs):
    """Straight at the goal, at full speed until the last step."""
    return np.clip(obs[2:4] / te.SPEED, -1.0, 1.0)


def point_spec(**kw) -> TaskSpec:
    """The point-goal task (also ``hilserl run --env tests.test_api:point_spec``)."""
    kw = {"metric": "metric", "threshold": 0.05, "name": "point_goal"} | kw
    return make_task(te.ENV_ID, point_expert, entry_point=te.ENTRY_POINT,
                     max_episode_steps=te.HORIZON, **kw)  # fmt: skip


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("api") / "serial"
    return out, run(point_spec(), out, seed=0, smoke=True, quiet=True, parallel_arms=False)


def test_make_task_builds_a_checked_spec():
    task = point_spec()
    assert isinstance(task, TaskSpec) and task.radius_kwarg is None
    assert task.progress == "metric" and task.budgets == Budgets()
    assert gym.registry[te.ENV_ID].max_episode_steps == te.HORIZON
    obs = np.array([0.0, 0.0, 0.05, -1.0], dtype=np.float32)
    back = pickle.loads(pickle.dumps(task))  # by reference: a spawned arm rebuilds it
    assert np.allclose(back.make_expert().act(obs), [0.5, -1.0])
    assert make_task(te.ENV_ID, point_expert, metric="metric", threshold=0.05,
                     budgets={"hil_steps": 7}).budgets.hil_steps == 7  # fmt: skip


def test_run_end_to_end(serial):
    out, m = serial
    assert m["task"] == "point_goal" and m["env_id"] == te.ENV_ID
    assert m["arms"] == ["hil", "scratch"] and set(m["curves"]) == {"hil", "scratch"}
    for curve in m["curves"].values():
        assert curve["steps"][-1] == 200 and len(curve["metric"]) == len(curve["steps"])
    assert m["expert_eval_metric"] < 1e-6 < m["random_eval_metric"]
    assert all((out / f).is_file() for f in FILES)
    assert json.loads((out / "metrics.json").read_text())["task"] == "point_goal"
    corr = safe_torch_load(out / "corrections.pt")
    assert corr["obs"].shape == (4 * te.HORIZON, 4) and bool(corr["success"].all())


def test_parallel_arms_give_the_same_numbers(serial, tmp_path):
    m = run(point_spec(), tmp_path / "par", smoke=True, quiet=True, parallel_arms=True)
    assert m["curves"] == serial[1]["curves"]
    assert m["scratch_success_rate"] == serial[1]["scratch_success_rate"]


def test_an_unpicklable_metric_falls_back_to_one_process(serial, tmp_path):
    task = point_spec(metric=lambda info: info["metric"])
    with pytest.raises((pickle.PicklingError, AttributeError, TypeError)):
        pickle.dumps(task)
    m = run(task, tmp_path / "lambda", smoke=True, quiet=True, parallel_arms=True)
    assert m["curves"] == serial[1]["curves"]


def test_the_cli_takes_an_import_path(hilserl_cmd, tmp_path):
    out = tmp_path / "cli"
    cmd = [*hilserl_cmd, "run", "--env", "tests.test_api:point_spec", "--smoke", "--quiet",
           "--arms", "hil", "--out", str(out)]  # fmt: skip
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert json.loads((out / "metrics.json").read_text())["task"] == "point_goal"


# ---- gymnasium's Reacher-v5 -----------------------------------------------------------------
L1, L2 = 0.1, 0.11  # Reacher's links (m)


def reacher_expert(obs):
    """IK to the target (the elbow branch nearer the current posture), PD on the joint angles.
    Obs: cos q (2), sin q (2), target xy (2), qvel (2), fingertip - target xy (2)."""
    q = np.arctan2(obs[2:4], obs[0:2])
    x, y = obs[4:6]
    r = np.clip(np.hypot(x, y), L2 - L1 + 1e-3, L1 + L2 - 1e-3)
    c = np.clip((r * r - L1 * L1 - L2 * L2) / (2 * L1 * L2), -1.0, 1.0)
    errs = []
    for q1 in (np.arccos(c), -np.arccos(c)):
        q0 = np.arctan2(y, x) - np.arctan2(L2 * np.sin(q1), L1 + L2 * np.cos(q1))
        errs.append(np.array([np.angle(np.exp(1j * (q0 - q[0]))), q1 - q[1]]))
    err = min(errs, key=lambda e: np.abs(e).sum())
    return np.clip(2.0 * err - 0.2 * obs[6:8], -1.0, 1.0).astype(np.float32)


def reacher_distance(info):
    return -float(info["reward_dist"])  # Reacher reports -|fingertip - target|


def test_reacher_through_the_api(tmp_path):
    task = make_task("Reacher-v5", reacher_expert, metric=reacher_distance, threshold=0.02,
                     success_radius=0.01, name="reacher")  # fmt: skip
    m = run(task, tmp_path / "reacher", smoke=True, quiet=True, parallel_arms=False)
    corr = safe_torch_load(tmp_path / "reacher" / "corrections.pt")
    assert float(corr["final_metric"].mean()) < 0.02 and bool(corr["success"].all())
    assert m["task"] == "reacher" and m["expert_eval_metric"] < 0.02
    assert (tmp_path / "reacher" / "metrics.json").is_file()


# ---- bad tasks fail early, in one line -------------------------------------------------------
def one_line(excinfo) -> str:
    msg = str(excinfo.value)
    assert "\n" not in msg
    return msg


def test_bad_metric_key():
    with pytest.raises(ValueError) as e:
        point_spec(metric="distance")
    assert "'distance'" in one_line(e) and "metric" in one_line(e)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"env_id": "nobody/Nothing-v0"}, "not registered"),
        ({"env_id": "Pendulum-v1"}, "RescaleAction"),
        ({"expert": lambda obs: np.zeros(3)}, r"takes finite \(2,\)"),
        ({"success": "is_success"}, "success"),
        ({"env_id": "thirdparty/Broken-v0", "entry_point": "tests.nope:Env"}, "gym.make"),
    ],
)
def test_bad_tasks(kw, match):
    args = {"env_id": te.ENV_ID, "expert": point_expert} | kw
    if args["env_id"] == "Pendulum-v1":
        args["expert"] = lambda obs: np.zeros(1)
    with pytest.raises(ValueError, match=match) as e:
        make_task(args.pop("env_id"), args.pop("expert"), metric="metric", threshold=0.05, **args)
    one_line(e)


def test_a_failed_check_leaves_no_registration():
    env_id, kw = "thirdparty/PointGoalFixed-v0", {"metric": "metric", "threshold": 0.05}
    with pytest.raises(ValueError, match="time limit"):
        make_task(env_id, point_expert, entry_point=te.ENTRY_POINT, **kw)
    assert env_id not in gym.registry  # so the corrected call registers it afresh
    make_task(env_id, point_expert, entry_point=te.ENTRY_POINT, max_episode_steps=te.HORIZON, **kw)
    assert gym.registry[env_id].max_episode_steps == te.HORIZON


def test_unknown_run_flag():
    with pytest.raises(ValueError, match="smok"):
        run(point_spec(), "unused", smok=True)
