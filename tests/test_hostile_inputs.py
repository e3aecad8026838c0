"""Hostile input, round three (issue 26), table-driven: grade, the leaderboard, the classifier,
human replay and third-party envs. Each row is a command, the words its one error line must
hold, and it checks three things: exit status 2, one line on stderr with no traceback, and that
neither a finished run beside it nor the row's own --out folder changed (every input is checked
before anything is written). The commands run in this process (``hilserl.cli.main``) with every
warning shown, so a stray warning line counts against a row; signals and spawned processes run
as subprocesses below."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import signal
import subprocess
import sys
import time
import warnings
import zipfile
from pathlib import Path

import pytest
import torch

from hilserl import cli
from hilserl.config import RunConfig
from hilserl.core.io import atomic_write_json
from hilserl.interop.grade import append_leaderboard, grade, load_graded_policy, read_leaderboard

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args) -> tuple[int, str]:
    """``hilserl ARGS`` in this process: (exit status, stderr), every warning shown."""
    err = io.StringIO()
    quiet = contextlib.redirect_stdout(io.StringIO())
    with contextlib.redirect_stderr(err), quiet, warnings.catch_warnings():
        warnings.simplefilter("always")
        try:
            code = cli.main([str(a) for a in args])
        except SystemExit as e:  # argparse's own errors
            code = e.code
    return code, err.getvalue()


def one_line(code: int, err: str, needle: str, exit_code: int = 2) -> None:
    assert code == exit_code, (code, err)
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert needle in lines[0], lines[0]


def snapshot(folder: Path) -> dict:
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*")
            if p.is_file() and p.name != ".lock"}  # fmt: skip


@pytest.fixture(scope="module")
def fin(tmp_path_factory):
    """A finished smoke run on reach: nothing below may change it."""
    out = tmp_path_factory.mktemp("fin") / "run"
    code, err = run_cli("run", "--smoke", "--quiet", "--out", out)
    assert code == 0, err
    return out


def _resolved_config(out: Path, *flags) -> dict:
    """config.json as ``hilserl run FLAGS --out OUT`` writes it."""
    ns = cli.build_parser().parse_args(["run", *flags, "--out", str(out)])
    cfg = cli._config(RunConfig, ns).resolved()
    return dataclasses.asdict(cfg)


@pytest.fixture(scope="module")
def files(tmp_path_factory, fin):
    """The hostile files the rows point at (``{f}`` in a row)."""
    f = tmp_path_factory.mktemp("hostile")
    (f / "badimport_h26.py").write_text("raise RuntimeError('module blew up on import')\n")
    (f / "badsyntax_h26.py").write_text("def f(:\n    pass\n")
    (f / "exits_h26.py").write_text("import sys\nsys.exit(0)\n")
    sys.path.insert(0, str(f))
    with zipfile.ZipFile(f / "notsb3.zip", "w") as z:
        z.writestr("data", "not json")
    with zipfile.ZipFile(f / "othermodule.zip", "w") as z:
        z.writestr("data", json.dumps({"policy_class": {"__module__": "mylib.policies"}}))
    (f / "folder.onnx").mkdir()
    _leaderboards(f)
    _classifier_extras(f)
    _replays(f)
    other = f / "othertask"  # the finished run, its config saying another task
    other.mkdir()
    for p in fin.glob("*.pt"):
        (other / p.name).write_bytes(p.read_bytes())
    cfg = json.loads((fin / "config.json").read_text()) | {"env_id": "hilserl/PusherPush-v0"}
    atomic_write_json(other / "config.json", cfg)
    yield f
    sys.path.remove(str(f))


def _grade_row() -> dict:
    from hilserl import tasks

    spec = tasks.get("pusher_reach")
    g = grade(spec, load_graded_policy("expert", spec), 3, "expert")
    return {k: v for k, v in g.items() if k != "outcomes"}


def _leaderboards(f: Path) -> None:
    row = _grade_row()
    bad = {
        "missing": {k: v for k, v in row.items() if k != "success_rate"},
        "null": row | {"successes": None},
        "string": row | {"episodes": "3"},
        "bool": row | {"successes": True},
        "thirty_of_three": row | {"successes": 30, "success_rate": 10.0},
        "seeds": row | {"seeds": [0]},
        "ci": row | {"success_ci": [0.9, 0.1]},
        "unknown": row | {"extra": 1},
    }
    for name, r in bad.items():
        (f / f"lb_{name}.jsonl").write_text(json.dumps(row) + "\n" + json.dumps(r) + "\n")
    (f / "lb_nan.jsonl").write_text(json.dumps(row | {"success_rate": float("nan")}) + "\n")
    (f / "lb_merged.jsonl").write_text(json.dumps(row) + json.dumps(row) + "\n")
    (f / "lb_binary.jsonl").write_bytes(b"\xff\xfe\x00")


def _fake_run(d: Path, config: dict, files: dict) -> None:
    d.mkdir()
    atomic_write_json(d / "config.json", config)
    for name, obj in files.items():
        torch.save(obj, d / name)


def _classifier_extras(f: Path) -> None:
    conf = {"env_id": "hilserl/PusherPrecise-v0", "reward": "classifier", "seed": 0}
    obs, label = torch.zeros(3, 18), torch.tensor([True, False, True])
    variants = {
        "nan": {"obs": obs * float("nan"), "label": label},
        "label7": {"obs": obs, "label": torch.tensor([7.0, 0.0, 1.0])},
        "dims": {"obs": torch.zeros(3, 5), "label": label},
        "lengths": {"obs": obs, "label": label[:2]},
        "notdict": [obs, label],
    }
    for name, ck in variants.items():
        _fake_run(f / f"extra_{name}", conf, {"classifier_online.pt": ck})
    _fake_run(f / "extra_nofile", conf, {})
    _fake_run(f / "badcorr", conf, {"corrections.pt": {"obs": torch.zeros(3, 18)}})
    _fake_run(f / "extra_notclf", conf | {"reward": ""}, {"classifier_online.pt": variants["dims"]})


def _replays(f: Path) -> None:
    conf = {"env_id": "hilserl/PusherPush-v0", "seed": 0}
    n = 300
    human = {"takeover": torch.zeros(n, dtype=torch.bool), "target": torch.zeros(n, 2,
             dtype=torch.float64), "mark": torch.zeros(n, dtype=torch.int8)}  # fmt: skip
    variants = {
        "nomark": {k: v for k, v in human.items() if k != "mark"},
        "list": [1, 2, 3],
        "marks": human | {"mark": torch.full((n,), 9, dtype=torch.int8)},
        "short": {k: v[:10] for k, v in human.items()},
        "ok": human,
    }
    for name, h in variants.items():
        _fake_run(f / f"replay_{name}", conf, {"interventions.pt": {"human": h}})
    _fake_run(f / "replay_nohuman", conf, {"interventions.pt": {"is_intervention": 1}})
    _fake_run(f / "replay_task", conf | {"env_id": "hilserl/PusherReach-v0"},
              {"interventions.pt": {"human": human}})  # fmt: skip


GRADE = ["grade", "--env", "pusher_reach", "--episodes", "2", "--policy"]
HENV = "tests.hostile_envs"
HUMAN = ["run", "--env", "pusher_push", "--smoke", "--quiet", "--arms", "hil", "--interventions",
         "human", "--human-replay"]  # fmt: skip
CLF = ["run", "--env", "pusher_precise", "--reward", "classifier", "--smoke", "--quiet",
       "--classifier-extra"]  # fmt: skip
RENDER = ["render", "--policy", "expert", "--out", "{f}/x.mp4"]
NAN_GRADE = ["grade", "--env", f"{HENV}:nan_metric", "--policy", "expert"]
SWEEP = ["sweep", "--smoke", "--seeds", "0", "--out", "{f}/sw", "--lr"]
# (args, words of the one error line); {f}: the hostile files, {fin}: the finished run; a `run`
# row gets --out NEW, which must stay without a config.json or state/
CASES = [
    # T1: NaN metrics are the env's, named before any training; the leaderboard's schema
    (NAN_GRADE, "final metric is nan"),
    ([*NAN_GRADE, "--leaderboard", "{f}/new.jsonl"], "episode seed 4000000, step 9"),
    (["run", "--env", f"{HENV}:nan_metric"], "env hostile/NanMetric-v0, episode seed"),
    (["report", "--leaderboard", "{f}/lb_missing.jsonl"], "lb_missing.jsonl:2: a row that lacks"),
    (["report", "--leaderboard", "{f}/lb_null.jsonl"], "successes is null"),
    (["report", "--leaderboard", "{f}/lb_string.jsonl"], 'episodes is "3", not an integer'),
    (["report", "--leaderboard", "{f}/lb_bool.jsonl"], "successes is true"),
    (["report", "--leaderboard", "{f}/lb_thirty_of_three.jsonl"], "claims 30 successes of 3"),
    (["report", "--leaderboard", "{f}/lb_seeds.jsonl"], "seeds is [0]"),
    (["report", "--leaderboard", "{f}/lb_ci.jsonl"], "does not bracket"),
    (["report", "--leaderboard", "{f}/lb_unknown.jsonl"], "unknown keys extra"),
    (["report", "--leaderboard", "{f}/lb_nan.jsonl"], "NaN is not a number JSON allows"),
    (["report", "--leaderboard", "{f}/lb_merged.jsonl"], "lb_merged.jsonl:1: not a JSON line"),
    (["report", "--leaderboard", "{f}/lb_binary.jsonl"], "not a text file"),
    (["report", "--leaderboard", "{f}"], "no such leaderboard"),
    # T1: --classifier-extra checked before anything is written
    ([*CLF, "{f}/extra_nan"], "non-finite states"),
    ([*CLF, "{f}/extra_label7"], "labels other than 0 and 1"),
    ([*CLF, "{f}/extra_dims"], "the task's states are 18-d"),
    ([*CLF, "{f}/extra_lengths"], "labels of shape (2,)"),
    ([*CLF, "{f}/extra_notdict"], "not a hilserl classifier audit file"),
    ([*CLF, "{f}/extra_nofile"], "has no classifier_online.pt"),
    ([*CLF, "{f}/extra_notclf"], "is not a --reward classifier run"),
    ([*CLF, "{f}/nosuch"], "no such run folder"),
    ([*CLF, "{fin}"], "is a run on 'hilserl/PusherReach-v0', not on pusher_precise"),
    ([*CLF, "{new}"], "is this run's own --out folder"),
    ([*HUMAN, "{new}"], "is this run's own --out folder"),
    # T2: an episode that could grow without bound is refused up front
    (["run", "--env", f"{HENV}:endless"], "over the bound of 10,000"),
    (["grade", "--env", f"{HENV}:endless", "--policy", "expert"], "--episode-bound N"),
    (["run", "--env", f"{HENV}:fine", "--episode-bound", "0"], "--episode-bound must be"),
    # T3: user modules that raise or do not parse; foreign files
    ([*GRADE, "badimport_h26:f"], "cannot import 'badimport_h26' (RuntimeError: module blew"),
    ([*GRADE, "badsyntax_h26:f"], "SyntaxError"),
    ([*GRADE, "exits_h26:f"], "SystemExit"),
    (["grade", "--env", "badimport_h26:SPEC", "--policy", "expert"], "--env badimport_h26:SPEC"),
    (["grade", "--env", "badsyntax_h26:SPEC", "--policy", "expert"], "SyntaxError"),
    (["run", "--env", "badimport_h26:SPEC"], "cannot import 'badimport_h26'"),
    (["run", "--env", "badsyntax_h26:SPEC"], "cannot import 'badsyntax_h26'"),
    ([*GRADE, "{f}/notsb3.zip"], "not a Stable-Baselines3 model"),
    ([*GRADE, "{f}/othermodule.zip"], "not a Stable-Baselines3 model"),
    (["export", "--run", "{f}/othertask", "--out", "{f}/x.onnx"], "was trained on"),
    (["export-corrections", "--run", "{f}/badcorr", "--dataset-id", "a/b-v0"], "lacks action"),
    ([*HUMAN, "{f}/replay_nomark"], "lacks takeover, target, mark"),
    ([*HUMAN, "{f}/replay_list"], "lacks takeover, target, mark"),
    ([*HUMAN, "{f}/replay_marks"], "marks outside 0..3"),
    ([*HUMAN, "{f}/replay_nohuman"], "holds no recorded human session"),
    ([*HUMAN, "{f}/replay_short"], "records 10 online steps, this run takes 200"),
    ([*HUMAN, "{f}/nosuch"], "--human-replay"),
    (["grade", "--env", f"{HENV}:wrong_shape", "--policy", "expert"], "observation of shape (5,)"),
    (["run", "--env", f"{HENV}:wrong_shape"], "its space says (4,)"),
    (["run", "--env", f"{HENV}:step_raises"], "step 4: step raised RuntimeError"),
    (["grade", "--env", f"{HENV}:step_raises", "--policy", "expert"], "the simulator broke"),
    # T4: unclear, or accepted without a word
    ([*GRADE, "tests.hostile_policies:exiter"], "raised SystemExit"),
    ([*GRADE, "tests.hostile_policies:complex_action"], "complex-valued action"),
    ([*GRADE, "tests.hostile_policies:strings"], "non-numeric action"),
    ([*GRADE, "tests.hostile_policies:huge"], "non-finite action [inf, inf]"),
    ([*RENDER, "--env", f"{HENV}:fine"], "hostile/Fine-v0: no offscreen render"),
    ([*GRADE, ""], "--policy is empty"),
    ([*GRADE, "expert", "--json", "{f}"], "is a folder; give a file name"),
    ([*GRADE, "expert", "--leaderboard", "{f}"], "is a folder"),
    (["export", "--run", "{fin}", "--out", "{f}/folder.onnx"], "is a folder"),
    ([*HUMAN, "{f}/replay_task"], "is a run on 'hilserl/PusherReach-v0', not on pusher_push"),
    ([*HUMAN, "{f}/replay_ok", "--seed", "1"], "recorded on --seed 0, this run is --seed 1"),
    (["run", "--smoke", "--classifier-steps", "1000000000000"], "--classifier-steps must be"),
    (["run", "--corrections-from", "{f}/nosuch"], "no such dataset folder"),
    (["run", "--corrections-from", "nosuch/dataset-v0"], "never downloads"),
    (["run", "--env", f"{HENV}:nan_obs"], "the env returned a non-finite observation"),
    (["grade", "--env", f"{HENV}:nan_obs", "--policy", "expert"], "non-finite observation"),
    (["run", "--out-is-a-file"], "is a file, not a run folder"),
    (["render", "--policy", "expert,expert", "--out", "{f}/x.mp4"], "names a policy twice"),
    ([*SWEEP, "0.001", "0.001"], "--lr has duplicate values"),
]


@pytest.mark.parametrize("args,needle", CASES, ids=[" ".join(a)[:70] for a, _ in CASES])
def test_hostile_input_is_one_line_and_writes_nothing(fin, files, tmp_path, args, needle):
    before = snapshot(fin)
    new = tmp_path / "new"
    args = [a.format(f=files, fin=fin, new=new) for a in args]
    if args[0] == "run":
        if args[1:] == ["--out-is-a-file"]:
            args = ["run", "--smoke", "--out", str(fin / "config.json")]
        else:
            args += ["--out", str(new), "--quiet"]
    code, err = run_cli(*args)
    one_line(code, err, needle)
    assert snapshot(fin) == before
    assert not (new / "config.json").exists() and not (new / "state").exists()
    assert not (files / "new.jsonl").exists() and not (files / "sw").exists()


def test_a_headless_display_glfw_cannot_open_is_refused_before_anything(tmp_path, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":987")  # no X server there
    new = tmp_path / "new"
    code, err = run_cli(*HUMAN[:-1], "--out", new)
    one_line(code, err, "cannot open a window on display :987")
    assert not new.exists()


def _resumable(fin: Path, tmp_path: Path) -> Path:
    out = tmp_path / "r"
    out.mkdir()
    for p in fin.rglob("*"):
        if p.is_file() and p.name not in ("metrics.json", ".lock"):
            (out / p.relative_to(fin)).parent.mkdir(parents=True, exist_ok=True)
            (out / p.relative_to(fin)).write_bytes(p.read_bytes())
    return out


def test_nan_in_the_saved_prior_is_named(fin, tmp_path):
    out = _resumable(fin, tmp_path)
    snap = torch.load(out / "state" / "prior.pt", weights_only=True)
    next(iter(snap["actor"].values())).fill_(float("nan"))
    torch.save(snap, out / "state" / "prior.pt")
    code, err = run_cli("run", "--smoke", "--quiet", "--out", out, "--resume")
    one_line(code, err, "prior.pt: non-finite values in actor")


FLAGS = ["--env", "pusher_precise", "--reward", "classifier", "--smoke", "--quiet"]


@pytest.mark.parametrize("damage,needle", [
    (lambda ck: ck | {"fingerprint": "0" * 16}, "belongs to another run's settings"),
    (lambda ck: {k: v for k, v in ck.items() if k != "fingerprint"}, "fingerprint None"),
    (lambda ck: ck | {"info": {"data": {"positives": 1, "negatives": 2}}}, "lacks heldout"),
])  # fmt: skip
def test_a_foreign_or_damaged_classifier_is_refused_on_resume(tmp_path, damage, needle):
    from hilserl.experiment.snapshot import fingerprint
    from hilserl.learners.classifier import SuccessClassifier, classifier_checkpoint

    out = tmp_path / "r"
    out.mkdir()
    conf = _resolved_config(out, *FLAGS)
    atomic_write_json(out / "config.json", conf)
    info = {"heldout": {"precision": 1, "recall": 1, "fpr": 0},
            "data": {"positives": 1, "negatives": 2}}  # fmt: skip
    ck = classifier_checkpoint(SuccessClassifier(18, (8,)), 0.75, {"info": info})
    ck["fingerprint"] = fingerprint(RunConfig(**conf))
    torch.save(damage(ck), out / "classifier.pt")
    before = snapshot(out)
    code, err = run_cli("run", *FLAGS, "--out", out, "--resume")
    one_line(code, err, needle)
    assert snapshot(out) == before


def test_leaderboard_append_starts_a_line_and_refuses_bad_grades(tmp_path):
    row = _grade_row()
    path = tmp_path / "lb.jsonl"
    path.write_text(json.dumps(row))  # another program left the last line unfinished
    append_leaderboard(path, row)
    assert len(read_leaderboard(path)) == 2
    for bad in (row | {"mean_final_distance": float("nan")}, row | {"successes": 4}):
        with pytest.raises(ValueError, match="refusing to append"):
            append_leaderboard(path, bad)
    assert len(read_leaderboard(path)) == 2


def test_make_task_refuses_an_observation_unlike_its_space():
    from hilserl.api import make_task
    from tests import hostile_envs as he

    with pytest.raises(ValueError, match=r"observation of shape \(5,\)"):
        make_task("hostile/WrongShapeApi-v0", he.act, metric="metric", threshold=0.05,
                  entry_point="tests.hostile_envs:WrongShapeEnv", max_episode_steps=10)  # fmt: skip


def test_api_run_of_an_unknown_task_is_one_line():
    from hilserl.api import run

    with pytest.raises(ValueError, match="unknown task 'nosuch'") as e:
        run("nosuch", "unused", smoke=True)
    assert "\n" not in str(e.value)


GUARD = """import sys
sys.path.insert(0, {root!r})
from hilserl.core.system import unguarded_main_call
print(unguarded_main_call())
def f():
    return unguarded_main_call()
print(f())
if __name__ == "__main__":
    print(unguarded_main_call(), f())
"""


def test_a_script_without_a_main_guard_is_detected(tmp_path):
    """Such a script would run again in the spawned scratch arm: the arms then share a process."""
    script = tmp_path / "s.py"
    script.write_text(GUARD.format(root=str(ROOT)))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["True", "True", "False", "False"], out.stderr


def test_sigterm_stops_an_endless_episode_in_the_corrections(tmp_path):
    out = tmp_path / "endless"
    args = ["run", "--env", f"{HENV}:endless", "--episode-bound", "1000000000", "--quiet",
            "--out", str(out)]  # fmt: skip
    p = subprocess.Popen([sys.executable, "-m", "hilserl.cli", *args], cwd=ROOT,
                         stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.time() + 120
    while not (out / "config.json").exists() and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)  # well into the corrections' one endless episode
    t = time.time()
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=60)[1]
    assert time.time() - t < 20
    one_line(p.returncode, err, "interrupted; kept config.json", exit_code=130)
    assert not (out / "corrections.pt").exists()


def test_an_onnx_file_of_other_sizes_is_refused_naming_them(tmp_path, monkeypatch):
    """onnxruntime's own message is cut before the sizes: they are checked first, in ours."""
    import types

    from hilserl import tasks
    from hilserl.core.io import RunFileError

    class Arg:
        def __init__(self, shape):
            self.name, self.shape = "obs", shape

    class Session:
        def __init__(self, path, providers):
            pass

        def get_inputs(self):
            return [Arg(["batch", 7])]

        def get_outputs(self):
            return [Arg(["batch", 2])]

    monkeypatch.setitem(sys.modules, "onnxruntime", types.SimpleNamespace(InferenceSession=Session))
    path = tmp_path / "a.onnx"
    path.write_bytes(b"x")
    with pytest.raises(RunFileError, match="maps 7-d observations to 2-d actions; the task's"):
        load_graded_policy(str(path), tasks.get("pusher_reach"))


def test_force_removes_every_artefact_of_the_old_run(tmp_path):
    """A stale classifier.pt (or audit, or session) beside a new run would be read as its own."""
    from hilserl.experiment.snapshot import ARTEFACTS, clear_for_force

    for name in ("classifier.pt", "classifier_online.pt", "interventions.pt", "diagnostics.png"):
        assert name in ARTEFACTS
        (tmp_path / name).write_bytes(b"old")
    clear_for_force(tmp_path)
    assert not any(tmp_path.iterdir())


NO_GUARD = """import sys
sys.path.insert(0, {root!r})
from hilserl.api import run
from tests.test_api import point_spec
m = run(point_spec(), {out!r}, smoke=True, quiet=True, parallel_arms=True)
print("finished", m["task"])
"""


def test_api_run_from_a_script_without_a_main_guard_finishes(tmp_path):
    script = tmp_path / "s.py"
    script.write_text(NO_GUARD.format(root=str(ROOT), out=str(tmp_path / "run")))
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       timeout=600, cwd=tmp_path)  # fmt: skip
    assert p.returncode == 0 and "finished point_goal" in p.stdout, p.stderr
    assert "add the guard" in p.stdout and (tmp_path / "run" / "metrics.json").is_file()
