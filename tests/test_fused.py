"""The compiled update (``--update compiled``) against the eager reference: from the same state
and the same generator, one update of each agrees to float32 rounding in every tensor the update
writes; the compiled function is one graph; a real run completes on it. Compiling takes tens of
seconds a variant on a 2-core CPU, so those are slow tests (``pytest -m slow tests/test_fused.py``);
the same equivalence with the pure function run uncompiled, and the config checks, run in CI."""

import copy
import json
import os
import subprocess
import sys

import pytest
import torch

from hilserl.config import RunConfig
from hilserl.experiment import Dims, make_nets, make_replay, sac_config, torch_gen
from hilserl.experiment.snapshot import fingerprint
from hilserl.learners import fused
from hilserl.learners.fused_sac import FusedSAC
from hilserl.learners.sac import SAC
from hilserl.tasks.pusher_reach import SPEC

DIMS = Dims.of(SPEC)
B = 64  # a small batch: the same graph, shorter tests


def _learners(**kw):
    """An eager SAC after a few updates (Adam moments non-zero), and a FusedSAC holding its
    state (through state_dict: the format both paths share); a replay with corrections."""
    cfg = RunConfig(seed=0, batch_size=B, **kw).resolved(SPEC)
    actor, critic = make_nets(cfg, DIMS, "t")
    eager = SAC(actor, critic, copy.deepcopy(critic), sac_config(cfg), torch_gen(0, "t", "cpu"))
    g = torch.Generator().manual_seed(1)
    n = 600
    corr = {"obs": torch.randn(n, DIMS.obs_dim, generator=g),
            "action": torch.rand(n, DIMS.act_dim, generator=g) * 2 - 1,
            "reward": torch.rand(n, generator=g),
            "terminated": (torch.rand(n, generator=g) < 0.1).float(),
            "truncated": torch.zeros(n)}  # fmt: skip
    corr["next_obs"] = corr["obs"] + 0.01
    replay = make_replay(cfg, DIMS, "t", corr, 0)
    for k in range(4):
        eager.update(replay.sample(B), k % 2 == 1, replay.sample_corrections(B))
    a, c = make_nets(cfg, DIMS, "other")  # other weights: load_state_dict must set them all
    fast = FusedSAC(a, c, copy.deepcopy(c), sac_config(cfg), torch_gen(5, "t", "cpu"))
    fast.load_state_dict(copy.deepcopy(eager.state_dict()))
    return eager, fast, replay


def _tensors(sac) -> dict:
    out = {f"actor.{k}": v for k, v in sac.actor.state_dict().items()}
    out |= {f"critic.{k}": v for k, v in sac.critic.state_dict().items()}
    out |= {f"target.{k}": v for k, v in sac.critic_target.state_dict().items()}
    for name in ("actor_opt", "critic_opt"):
        opt = getattr(sac, name)
        out[f"{name}.m"], out[f"{name}.v"] = opt.m, opt.v
    out["log_alpha"] = sac.log_alpha.detach()
    if sac.alpha_opt is not None:
        st = sac.alpha_opt.state[sac.log_alpha]
        out["alpha.m"], out["alpha.v"] = st["exp_avg"], st["exp_avg_sq"]
    return {k: v.detach().clone() for k, v in out.items()}


def _assert_close(eager, fast, before, update_actor):
    e, f = _tensors(eager), _tensors(fast)
    for k, v in e.items():
        scale = max(v.abs().max().item(), 1e-6)
        assert (v - f[k]).abs().max().item() <= 2e-5 * scale + 1e-7, k
        # not an empty comparison: what the update writes has moved
        writes = k.startswith(("critic", "target")) or (update_actor and k.startswith("actor"))
        if writes and not k.endswith("obs_scale"):
            assert not torch.equal(v, before[k]), f"{k} did not move"
    assert eager.actor_opt.t == fast.actor_opt.t and eager.critic_opt.t == fast.critic_opt.t
    assert eager.actor_updates == fast.actor_updates
    assert torch.equal(eager.gen.get_state(), fast.gen.get_state()), "the noise drawn differs"


CASES = {
    "E2": dict(n_critics=2, auto_alpha=True),
    "E2-layernorm-sac_bc": dict(n_critics=2, layer_norm=True, actor_objective="sac_bc"),
    "E10-subset2-mean": dict(n_critics=10, target_subset=2, actor_q="mean", auto_alpha=True),
    "E10-subset2-layernorm-sac_bc": dict(
        n_critics=10, target_subset=2, layer_norm=True, actor_objective="sac_bc"
    ),
}


def _two_updates(case: str):
    """UTD 2 on both paths from one state: a critic-only update, then one with the actor (and
    the BC term's corrections); each compared tensor for tensor. Returns the fused learner."""
    eager, fast, replay = _learners(**CASES[case])
    for update_actor in (False, True):
        batch, corr = replay.sample(B), replay.sample_corrections(B)
        before = _tensors(eager)
        ie = eager.update(batch, update_actor, corr)
        jf = fast.update(batch, update_actor, corr)
        assert ie.keys() == jf.keys()
        for k in ie:
            assert torch.allclose(ie[k], jf[k], rtol=1e-5, atol=1e-6), k
        _assert_close(eager, fast, before, update_actor)
    return fast


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_a_compiled_update_is_the_eager_update(case):
    """UTD 2: a critic-only update, then one with the actor (and the BC term's corrections)."""
    fast = _two_updates(case)
    # the two paths keep the same state format: the fused learner's loads into an eager one
    back = _learners(**CASES[case])[0]
    back.load_state_dict(fast.state_dict())
    assert torch.equal(back.critic_opt.flat, fast.critic_opt.flat)


@pytest.mark.slow
def test_the_update_is_one_graph():
    eager, fast, replay = _learners(n_critics=10, target_subset=2, layer_norm=True)
    batch = replay.sample(B)
    spec = fast._spec(B, 0, True)
    eps1, perm, eps2 = fast._noise(batch.action.shape, True, torch.float32, batch.obs.device)
    args = (fast._state(), batch.obs, batch.action, batch.reward, batch.next_obs,
            batch.terminated, eps1, perm, eps2, None, None, fast._scalars(True, 0.0),
            fast.actor.obs_scale, fast.critic.obs_scale)  # fmt: skip
    with torch.no_grad():
        ex = torch._dynamo.explain(lambda *a: fused._step_(spec, *a))(*args)
    assert ex.graph_break_count == 0 and ex.graph_count == 1, ex.break_reasons


def test_the_flag_leaves_eager_runs_fingerprints_alone():
    cfg = RunConfig(seed=0).resolved(SPEC)
    import dataclasses

    assert fingerprint(dataclasses.replace(cfg, update="eager")) == fingerprint(cfg)
    assert fingerprint(dataclasses.replace(cfg, update="compiled")) != fingerprint(cfg)
    with pytest.raises(ValueError, match="--update compiled"):
        RunConfig(update="compiled", actor_objective="awac").validate()
    with pytest.raises(ValueError, match="--update"):
        RunConfig(update="jit").validate()


def test_compiled_without_a_cpp_compiler_is_one_line_before_anything_runs(tmp_path, monkeypatch):
    from torch._inductor import config as inductor

    nowhere = str(tmp_path / "no-such-g++")
    monkeypatch.setattr(inductor.cpp, "cxx", (None, nowhere))
    with pytest.raises(ValueError, match=r"needs a working C\+\+ compiler"):
        RunConfig(update="compiled").validate()
    RunConfig(update="eager").validate()  # the eager update needs none
    env = {**os.environ, "CXX": nowhere, "TORCHINDUCTOR_CACHE_DIR": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "hilserl.cli", "run", "--smoke", "--update", "compiled",
           "--quiet", "--out", str(tmp_path / "run")]  # fmt: skip
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.strip().count("\n") == 0 and "C++ compiler" in p.stderr
    assert not (tmp_path / "run").exists()  # refused before any work


@pytest.mark.slow
def test_a_reach_run_on_the_compiled_update_completes(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "hilserl.cli", "run", "--smoke", "--update", "compiled",
           "--no-parallel-arms", "--quiet", "--out", str(out)]  # fmt: skip
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-2000:]
    m = json.loads((out / "metrics.json").read_text())
    assert json.loads((out / "config.json").read_text())["update"] == "compiled"
    for arm in ("hil", "scratch"):
        assert len(m["curves"][arm]["steps"]) >= 1


@pytest.mark.parametrize("case", list(CASES))
def test_the_hand_written_update_is_the_eager_update_uncompiled(case, monkeypatch):
    """The same check with the pure function run as plain torch (no compile: seconds, so it runs
    in CI): the hand-written forward and backward, Adam and Polyak against autograd's."""
    import functools

    from hilserl.learners import fused_sac

    monkeypatch.setattr(fused_sac, "compiled", lambda spec: functools.partial(fused._step_, spec))
    _two_updates(case)
