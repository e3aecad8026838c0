"""--extend: a finished run carried on to larger budgets is the run made to them from the start."""

import json
import subprocess
import sys

import pytest
import torch

from hilserl.api import run
from hilserl.config import RunConfig
from hilserl.core.io import RunFileError, atomic_write_json
from hilserl.experiment.extend import prepare

# push with live interventions: the corrections region grows with the budget too
PUSH = dict(corr_episodes=4, prior_steps=100, eval_interval=200, eval_episodes=3, test_episodes=3,
            interventions=True, learning_starts=100, batch_size=64, utd=2, quiet=True)  # fmt: skip


def _weights(path):
    ck = torch.load(path, weights_only=False)
    return ck.pop("state_dict"), ck


def _same_actor(a, b):
    (wa, meta_a), (wb, meta_b) = _weights(a), _weights(b)
    same = wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
    return same and meta_a == meta_b


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("extend")
    straight = run("pusher_push", root / "straight", hil_steps=800, scratch_steps=600,
                   save_at=[400], **PUSH)  # fmt: skip
    short = run("pusher_push", root / "ext", hil_steps=400, scratch_steps=400, **PUSH)
    longer = run("pusher_push", root / "ext", hil_steps=800, scratch_steps=600, extend=True, **PUSH)
    return root, straight, short, longer


def test_an_extended_run_has_the_straight_runs_numbers_and_actors(runs):
    root, straight, short, longer = runs
    a, b = dict(straight), dict(longer)
    a.pop("wall_clock"), b.pop("wall_clock")
    assert a == b
    assert b["curves"]["hil"]["steps"][-1] == 800 and b["curves"]["scratch"]["steps"][-1] == 600
    for name in ("hil_actor.pt", "hil_final_actor.pt", "scratch_final_actor.pt",
                 "budget/hil_step400_final.pt", "budget/hil_step400_best.pt"):  # fmt: skip
        assert _same_actor(root / "straight" / name, root / "ext" / name), name


def test_the_old_end_is_kept_in_budget(runs):
    root, _, short, _ = runs
    kept = json.loads((root / "ext" / "budget" / "metrics_hil400_scratch400.json").read_text())
    assert kept == json.loads(json.dumps(short))
    final, meta = _weights(root / "ext" / "budget" / "scratch_step400_final.pt")
    assert meta["budget"] == 400 and meta["online_step"] == 400


def _finished(tmp_path, **changes):
    """A folder that looks like a finished reach run of 400 online steps per arm."""
    cfg = RunConfig(hil_steps=400, scratch_steps=400, eval_interval=100, out=str(tmp_path))
    cfg = cfg.resolved()
    atomic_write_json(tmp_path / "config.json", cfg.__dict__)
    atomic_write_json(tmp_path / "metrics.json", {"done": True})
    import dataclasses

    return dataclasses.replace(cfg, extend=True, **changes)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"hil_steps": 800, "lr": 1e-3}, "changes only --hil-steps and --scratch-steps"),
        ({"hil_steps": 200}, "cannot shorten a run: --hil-steps 200 < its 400"),
        ({}, "already ran to these budgets"),
        ({"hil_steps": 800, "force": True}, "drop --force"),
    ],
)
def test_extend_refuses_what_is_not_the_same_run_longer(tmp_path, changes, message):
    cfg = _finished(tmp_path, **changes)
    with pytest.raises(ValueError, match=message):
        prepare(cfg, tmp_path)
    assert (tmp_path / "metrics.json").is_file()  # nothing of the finished run is touched


def test_extend_refuses_an_end_off_the_evaluation_grid_and_an_empty_folder(tmp_path):
    cfg = _finished(tmp_path / "a", hil_steps=800)
    cfg_dict = json.loads((tmp_path / "a" / "config.json").read_text())
    atomic_write_json(tmp_path / "a" / "config.json", {**cfg_dict, "hil_steps": 450})
    with pytest.raises(ValueError, match="--hil-steps 450 is not a multiple of --eval-interval"):
        prepare(cfg, tmp_path / "a")
    (tmp_path / "b").mkdir()
    with pytest.raises(RunFileError, match="nothing to extend"):
        prepare(RunConfig(extend=True).resolved(), tmp_path / "b")


def test_extend_refuses_state_of_another_run(tmp_path):
    cfg = _finished(tmp_path, hil_steps=800)
    (tmp_path / "state").mkdir()
    torch.save({"fingerprint": "0123456789abcdef", "step": 400}, tmp_path / "state" / "hil.pt")
    with pytest.raises(RunFileError, match="belongs to another run's settings"):
        prepare(cfg, tmp_path)


# reach, as small as a real run goes
SMALL = ["--corr-episodes", "4", "--prior-steps", "100", "--scratch-steps", "200",
         "--eval-interval", "100", "--eval-episodes", "3", "--test-episodes", "3",
         "--learning-starts", "50", "--batch-size", "64", "--quiet"]  # fmt: skip


def _cli(*args):
    cmd = [sys.executable, "-m", "hilserl.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def test_sweep_extends_finished_seeds_starts_new_ones_then_skips_them(tmp_path):
    out = tmp_path / "sw"
    p = _cli("sweep", "--seeds", "0", "--hil-steps", "200", *SMALL, "--out", str(out))
    assert p.returncode == 0, p.stderr
    p = _cli("sweep", "--seeds", "0", "1", "--hil-steps", "400", *SMALL, "--out", str(out),
             "--extend")  # fmt: skip
    assert p.returncode == 0, p.stderr
    for seed in (0, 1):
        m = json.loads((out / f"seed{seed}" / "metrics.json").read_text())
        assert m["curves"]["hil"]["steps"][-1] == 400
    assert (out / "seed0" / "budget" / "hil_step200_final.pt").is_file()
    assert not (out / "seed1" / "budget").exists()  # seed 1 ran from the start
    p = _cli("sweep", "--seeds", "0", "1", "--hil-steps", "400", *SMALL, "--out", str(out),
             "--extend")  # fmt: skip
    assert p.returncode == 0 and "2 already finished, 0 to run" in p.stdout, p.stdout + p.stderr
    p = _cli("run", "--seed", "0", "--hil-steps", "400", "--lr", "0.001", *SMALL,
             "--out", str(out / "seed0"), "--extend")  # fmt: skip
    assert p.returncode == 2 and "differs in: lr" in p.stderr and "Traceback" not in p.stderr


def _as_050(out):
    """Rewrite a run folder as hilserl 0.5.0 left it: --precision auto stored unresolved, and
    hashed unresolved in every state file's fingerprint."""
    import hashlib

    from hilserl.experiment.snapshot import computed, config_from_json

    cfg_json = json.loads((out / "config.json").read_text())
    numbers = computed(config_from_json(cfg_json).resolved()) | {"precision": "auto"}
    blob = json.dumps(numbers, sort_keys=True, default=str).encode()
    stamp = hashlib.sha256(blob).hexdigest()[:16]
    atomic_write_json(out / "config.json", {**cfg_json, "precision": "auto"})
    for path in (*out.glob("*.pt"), *(out / "state").glob("*.pt")):
        snap = torch.load(path, weights_only=False)
        if isinstance(snap, dict) and "fingerprint" in snap:
            torch.save({**snap, "fingerprint": stamp}, path)


def test_a_050_run_with_precision_auto_still_resumes_and_extends(tmp_path):
    """0.5.1 stored --precision auto resolved, and so hashed it resolved: a 0.5.0 run's state
    files were refused as another run's, by --resume and --extend alike."""
    small = dict(corr_episodes=4, prior_steps=100, eval_interval=100, eval_episodes=3,
                 test_episodes=3, learning_starts=50, batch_size=64, arms="hil", quiet=True,
                 precision="auto")  # fmt: skip
    first = run("pusher_reach", tmp_path / "r", hil_steps=200, **small)
    _as_050(tmp_path / "r")
    (tmp_path / "r" / "metrics.json").unlink()  # as if interrupted after its last snapshot
    again = run("pusher_reach", tmp_path / "r", hil_steps=200, resume=True, **small)
    first.pop("wall_clock"), again.pop("wall_clock")
    assert again == first
    _as_050(tmp_path / "r")
    longer = run("pusher_reach", tmp_path / "r", hil_steps=300, extend=True, **small)
    assert longer["curves"]["hil"]["steps"][-1] == 300


def test_a_stopped_extend_is_named_to_a_resume_with_the_old_flags(tmp_path, monkeypatch):
    """Killed before config.json was rewritten, the folder's state files are the longer run's:
    a --resume with the old flags used to be told to --force, which throws the run away."""
    import hilserl.experiment.extend as extend

    small = dict(corr_episodes=4, prior_steps=100, eval_interval=100, eval_episodes=3,
                 test_episodes=3, learning_starts=50, batch_size=64, arms="hil",
                 quiet=True)  # fmt: skip
    out = tmp_path / "r"
    first = run("pusher_reach", out, hil_steps=200, **small)
    real = extend.atomic_write_json

    def killed_at_config(path, data):
        if path.name == "config.json":
            raise KeyboardInterrupt
        real(path, data)

    monkeypatch.setattr(extend, "atomic_write_json", killed_at_config)
    with pytest.raises(KeyboardInterrupt):
        run("pusher_reach", out, hil_steps=300, extend=True, **small)
    monkeypatch.setattr(extend, "atomic_write_json", real)
    assert not (out / "metrics.json").exists() and (out / "extending.json").is_file()
    with pytest.raises(RunFileError, match="part way through an --extend to --hil-steps 300"):
        run("pusher_reach", out, hil_steps=200, resume=True, **small)
    with pytest.raises(RunFileError, match="--extend to --hil-steps 300 was stopped part way"):
        run("pusher_reach", out, hil_steps=400, extend=True, **small)
    longer = run("pusher_reach", out, hil_steps=300, extend=True, **small)
    assert longer["curves"]["hil"]["steps"][-1] == 300 and not (out / "extending.json").exists()
    kept = json.loads((out / "budget" / "metrics_hil200.json").read_text())
    assert kept == json.loads(json.dumps(first))
