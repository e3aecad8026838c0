"""--chunk H (Q-chunking): chunk windows in the replay, chunks run open-loop, the chunk being run
kept across a snapshot, and checkpoints that rebuild the chunked actor."""

import subprocess
import sys

import numpy as np
import pytest
import torch

from hilserl.config import RunConfig
from hilserl.core.errors import Interrupted
from hilserl.core.evaluate import Evaluator
from hilserl.core.policies import TorchPolicy, actor_checkpoint, load_actor
from hilserl.experiment.hooks import Hooks
from hilserl.experiment.online import train_arm
from hilserl.learners.nets import Actor
from hilserl.learners.nstep import NStepStream, episodes_to_windows, window
from tests.primed_arm import primed_hil_arm
from tests.test_nstep import G, _episode


def test_a_chunk_window_holds_its_actions_in_order_and_the_h_step_target():
    steps = _episode(6, "trunc")
    row = window(steps[:3], G, chunk=3)
    assert np.array_equal(row[1], np.concatenate([s[1] for s in steps[:3]]))
    assert row[2] == pytest.approx(sum(G**i * steps[i][2] for i in range(3)))
    assert row[4] == pytest.approx(1 - G**2)  # the learners' r + G (1 - d) V is G^3 V(s_{t+3})


def test_a_chunk_cut_by_the_episode_end_repeats_its_last_action():
    steps = _episode(2, "term")
    row = window(steps, G, chunk=4)
    a0, a1 = steps[0][1], steps[1][1]
    assert np.array_equal(row[1], np.concatenate([a0, a1, a1, a1])) and row[4] == 1.0


def test_corrections_and_the_online_stream_give_the_same_chunk_rows():
    steps = _episode(7, "trunc") + _episode(4, "term", seed=1)
    keys = ("obs", "action", "reward", "next_obs", "terminated", "truncated")
    cols = {k: torch.as_tensor(np.asarray([s[j] for s in steps], np.float32))
            for j, k in enumerate(keys)}  # fmt: skip
    whole = episodes_to_windows(cols, 3, G, chunk=3)
    assert whole["action"].shape == (len(steps), 6)  # a row per step, each with 3 actions
    stream = NStepStream(3, G, chunk=3)
    rows = [w for s in steps for w, _ in stream.push(s, tag=None)]
    got = torch.as_tensor(np.asarray([r[1] for r in rows], np.float32))
    assert torch.equal(got, whole["action"])


class _Counting(Actor):
    calls = 0

    def deterministic(self, obs):
        type(self).calls += 1
        return super().deterministic(obs)


def test_a_chunk_runs_open_loop_and_reset_plans_afresh():
    actor = _Counting(4, 6, (16,), chunk=3)  # 3 steps of a 2-d action
    pol = TorchPolicy(actor)
    obs = np.random.default_rng(0).normal(size=(5, 4)).astype(np.float32)
    plan = actor.deterministic(torch.as_tensor(obs)).numpy().reshape(5, 3, 2)
    _Counting.calls = 0
    got = [pol.act(obs) for _ in range(4)]
    assert _Counting.calls == 2  # steps 0 and 3 plan; 1 and 2 run the chunk
    for t in range(3):
        assert np.array_equal(got[t], plan[:, t])  # the same chunk, whatever obs says now
    pol.reset()
    pol.act(obs[:1])
    assert _Counting.calls == 3
    assert pol.act(obs[0]).shape == (2,)  # one observation in, one action out


def test_evaluation_starts_every_episode_with_a_fresh_chunk():
    spec_env = "pusher_reach"
    actor = Actor(10, 3 * 2, (16,), chunk=3)
    ev = Evaluator(spec_env, [1, 2, 3])
    pol = TorchPolicy(actor)
    first = ev(pol)
    pol.act(np.zeros((3, 10), np.float32))  # leaves the policy mid-chunk
    again = ev(pol)
    assert np.array_equal(first.final_metric, again.final_metric)
    assert np.array_equal(first.returns, again.returns)
    ev.close()


def test_a_chunked_checkpoint_rebuilds_and_onnx_refuses_it(tmp_path):
    cfg = RunConfig(env_id="pusher_reach", hidden=[16], chunk=4).resolved()
    actor = Actor(10, 8, (16,), chunk=4)
    path = tmp_path / "a.pt"
    ck = actor_checkpoint(actor, cfg)
    assert (ck["act_dim"], ck["chunk"]) == (2, 4)  # the env's action size, and the chunk
    torch.save(ck, path)
    loaded = load_actor(path, expect_dims=(10, 2))
    obs = torch.randn(7, 10)
    assert loaded.chunk == 4 and torch.equal(loaded.deterministic(obs), actor.deterministic(obs))
    from hilserl.interop.onnx import to_onnx_bytes

    with pytest.raises(ValueError, match="chunk"):
        to_onnx_bytes(actor)


class _StopAfter(Hooks):
    def __init__(self, cfg, out, n: int):
        super().__init__(cfg, out)
        self.left = n

    def check_interrupt(self) -> None:
        self.left -= 1
        if self.left < 0:
            raise Interrupted("stopped by the test")


def test_a_chunked_arm_resumes_mid_chunk_as_if_never_stopped(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    whole = primed_hil_arm(tmp_path / "a", chunk=3)
    assert whole.arm.replay.act_dim == whole.dims.act_dim * 3
    train_arm(whole.arm, whole.evaluator, whole.hooks)

    cut = primed_hil_arm(tmp_path / "b", chunk=3)
    with pytest.raises(Interrupted):
        train_arm(cut.arm, cut.evaluator, _StopAfter(cut.cfg, tmp_path / "b", 150))
    snap = torch.load(cut.arm.state_path, weights_only=False)
    assert snap["step"] == 100 and snap["chunk"] is not None
    resumed = primed_hil_arm(tmp_path / "b", chunk=3, resume=True)
    train_arm(resumed.arm, resumed.evaluator, resumed.hooks)
    a, b = whole.arm.sac.state_dict(), resumed.arm.sac.state_dict()
    for k in ("actor", "critic"):
        assert all(torch.equal(v, b[k][n]) for n, v in a[k].items()), k


def test_chunk_runs_end_to_end_from_the_cli(tmp_path):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "hilserl.cli", "run", "--smoke", "--chunk", "3",
                        "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert p.returncode == 0, p.stderr
    for name in ("prior", "hil", "scratch"):
        actor = load_actor(out / f"{name}_actor.pt")
        assert actor.chunk == 3 and actor.act_dim == 3 * 2, name


@pytest.mark.parametrize("use", ["residual", "ibrl"])
def test_the_prior_s_chunks_serve_residual_rl_and_ibrl(tmp_path, use):
    p = primed_hil_arm(tmp_path, chunk=3, **{use: True})
    policy = p.arm.policy
    assert policy.chunk == 3 and policy.act_dim == 3 * p.dims.act_dim
    train_arm(p.arm, p.evaluator, p.hooks)
    path = tmp_path / "hil_final_actor.pt"
    torch.save(actor_checkpoint(policy, p.cfg), path)
    loaded = load_actor(path, expect_dims=(p.dims.obs_dim, p.dims.act_dim))
    assert type(loaded) is type(policy) and loaded.chunk == 3
    obs = torch.as_tensor(p.corr["obs"][:64])
    assert torch.equal(loaded.deterministic(obs), policy.deterministic(obs))
    run = TorchPolicy(loaded)
    assert run.act(obs.numpy()).shape == (64, p.dims.act_dim)
