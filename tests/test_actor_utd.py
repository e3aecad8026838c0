"""--actor-utd: the actor steps on the last N of each env step's --utd batches; the BC term's
decay keeps counting env steps; N larger than --utd is refused."""

import copy
import subprocess
import sys
from pathlib import Path

import pytest

from hilserl.config import RunConfig, seed_sets
from hilserl.core.evaluate import Evaluator
from hilserl.experiment import Dims, collect_corrections, make_arm, make_nets, train_arm
from hilserl.experiment.hooks import Hooks
from hilserl.experiment.snapshot import computed, fingerprint


def _run(tmp_path: Path, actor_utd: int):
    cfg = RunConfig(
        seed=0, corr_episodes=2, hil_steps=120, eval_interval=60, eval_episodes=2, batch_size=32,
        hidden=[32, 32], utd=3, actor_utd=actor_utd, actor_objective="sac_bc", bc_decay_steps=200,
        quiet=True, out=str(tmp_path),
    )  # fmt: skip
    spec = cfg.task()
    cfg = cfg.resolved(spec)
    dims = Dims.of(spec)
    corr = collect_corrections(spec, seed_sets(cfg)["corrections"])
    actor, critic = make_nets(cfg, dims, "t")
    prior = (actor, critic, copy.deepcopy(critic))
    arm = make_arm("hil", cfg, spec, dims, prior, corr, state_path=tmp_path / "s.pt")
    train_arm(arm, Evaluator(spec, seed_sets(cfg)["validation"]), Hooks(cfg, tmp_path))
    return arm


def test_actor_steps_per_env_step_and_the_bc_clock(tmp_path):
    one, two = _run(tmp_path / "a", 1), _run(tmp_path / "b", 2)
    updating = 120 - one.learning_starts
    assert updating > 0 and two.learning_starts == one.learning_starts
    assert one.sac.actor_updates == updating
    assert two.sac.actor_updates == 2 * updating
    # the anchor fades with env steps, not with actor steps: both runs are at the same weight
    assert two.sac._bc_weight() == pytest.approx(one.sac._bc_weight())
    assert 0 < one.sac._bc_weight() < 1
    # the extra actor steps change the actor
    w1, w2 = one.sac.actor.state_dict(), two.sac.actor.state_dict()
    assert any(not bool((w1[k] == w2[k]).all()) for k in w1)


def test_more_actor_steps_than_critic_steps_is_refused(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "hilserl.cli", "run", "--env", "pusher_reach", "--smoke",
         "--utd", "2", "--actor-utd", "3", "--out", str(tmp_path / "r")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode != 0
    assert "--actor-utd must be at most --utd" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_the_default_leaves_the_fingerprint_as_it_was():
    base = RunConfig(env_id="pusher_push").resolved()
    assert base.actor_utd == 1 and "actor_utd" not in computed(base)
    assert fingerprint(RunConfig(env_id="pusher_push", actor_utd=2).resolved()) != fingerprint(base)
