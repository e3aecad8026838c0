"""Networks, replay and losses: small hand-checkable cases."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.distributions import Normal, TransformedDistribution
from torch.distributions.transforms import TanhTransform

from hilserl.learners.awac import awac_actor_loss
from hilserl.learners.nets import Actor, EnsembleCritic, polyak_, squashed_log_prob
from hilserl.learners.replay import Batch, Replay
from hilserl.learners.sac import SAC, SACConfig, bc_loss
from hilserl.learners.td import critic_loss, td_target


def gen(seed=0):
    return torch.Generator().manual_seed(seed)


def test_squashed_log_prob_matches_torch_tanh_transformed_normal():
    g = gen()
    mean = torch.randn(1000, 2, generator=g) * 2
    log_std = torch.randn(1000, 2, generator=g).clamp(-3, 1)
    eps = torch.randn(1000, 2, generator=g)
    pre = mean + log_std.exp() * eps
    ours = squashed_log_prob(pre, eps, log_std)
    ref = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform()])
    a = torch.tanh(pre).clamp(-1 + 1e-6, 1 - 1e-6)
    ok = a.abs() < 0.999  # the reference's atanh is unstable near the bounds; ours is not
    ok = ok.all(-1)
    assert torch.allclose(ours[ok], ref.log_prob(a).sum(-1)[ok], atol=2e-3)
    assert torch.isfinite(
        squashed_log_prob(torch.full((1, 2), 30.0), torch.zeros(1, 2), torch.zeros(1, 2))
    ).all()


def test_squashed_log_prob_integrates_to_one_monte_carlo():
    # E_{a~uniform[-1,1]^2}[pi(a)] * 4 = 1 for a proper density on the box
    actor = Actor(3, 2, (16,), log_std_init=-0.5, gen=gen())
    obs = torch.zeros(1, 3)
    mean, log_std = actor.dist_params(obs)
    a = torch.rand(400_000, 2, generator=gen(1)) * 2 - 1
    a = a.clamp(-0.999999, 0.999999)
    pre = torch.atanh(a)
    eps = (pre - mean) / log_std.exp()
    dens = squashed_log_prob(pre, eps, log_std.expand_as(pre)).exp()
    assert (dens.mean() * 4).item() == pytest.approx(1.0, abs=0.03)


def test_actor_outputs_and_small_initial_std():
    actor = Actor(10, 2, (32, 32), log_std_init=-3.0, gen=gen())
    obs = torch.randn(64, 10, generator=gen(2))
    a, logp, det = actor(obs, gen(3))
    assert a.shape == det.shape == (64, 2) and logp.shape == (64,)
    assert (a.abs() < 1).all() and (det.abs() < 1).all()
    _, log_std = actor.dist_params(obs)
    assert log_std.exp().max() < 0.06  # near-deterministic at start
    assert torch.allclose(actor.deterministic(obs), det)


def test_same_generator_seed_same_networks():
    a1, a2 = Actor(10, 2, gen=gen(5)), Actor(10, 2, gen=gen(5))
    c1, c2 = EnsembleCritic(10, 2, gen=gen(5)), EnsembleCritic(10, 2, gen=gen(5))
    for x, y in zip(
        list(a1.parameters()) + list(c1.parameters()),
        list(a2.parameters()) + list(c2.parameters()),
        strict=True,
    ):
        assert torch.equal(x, y)


def test_ensemble_members_are_independent_mlps():
    c = EnsembleCritic(4, 2, n=3, hidden=(8,), layer_norm=True, gen=gen())
    obs, act = torch.randn(5, 4), torch.randn(5, 2)
    q = c(obs, act)
    assert q.shape == (3, 5)
    assert not torch.allclose(q[0], q[1])
    # member 1 by hand: linear -> layernorm -> relu -> linear
    w0, b0 = c.net[0].weight[1], c.net[0].bias[1]
    w1, b1 = c.net[3].weight[1], c.net[3].bias[1]
    h = torch.relu(torch.nn.functional.layer_norm(torch.cat([obs, act], 1) @ w0 + b0, (8,)))
    assert torch.allclose(q[1], (h @ w1 + b1).squeeze(-1), atol=1e-6)


def test_polyak():
    a, b = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    before = copy.deepcopy(a)
    polyak_(a, b, 0.1)
    for p, p0, s in zip(a.parameters(), before.parameters(), b.parameters(), strict=True):
        assert torch.allclose(p, 0.9 * p0 + 0.1 * s)


def batch(n=8, terminated=0.0, truncated=0.0, seed=0):
    g = gen(seed)
    return Batch(
        torch.randn(n, 10, generator=g),
        torch.rand(n, 2, generator=g) * 2 - 1,
        torch.randn(n, generator=g),
        torch.randn(n, 10, generator=g),
        torch.full((n,), terminated),
        torch.full((n,), truncated),
    )


def test_td_target_bootstraps_through_timeouts_not_terminations():
    actor, critic = Actor(10, 2, gen=gen()), EnsembleCritic(10, 2, gen=gen(1))
    b_term = batch(terminated=1.0)
    assert torch.allclose(td_target(actor, critic, b_term, 0.99, gen()), b_term.reward)
    b_trunc = batch(truncated=1.0)
    g1, g2 = gen(7), gen(7)
    y = td_target(actor, critic, b_trunc, 0.99, g1, alpha=0.1)
    a, logp, _ = actor(b_trunc.next_obs, g2)
    v = critic(b_trunc.next_obs, a).min(0).values - 0.1 * logp
    assert torch.allclose(y, b_trunc.reward + 0.99 * v, atol=1e-6)


def test_critic_loss_is_sum_of_member_mses():
    critic = EnsembleCritic(10, 2, n=2, gen=gen())
    b = batch()
    y = torch.randn(8)
    q = critic(b.obs, b.action)
    manual = ((q[0] - y) ** 2).mean() + ((q[1] - y) ** 2).mean()
    assert torch.allclose(critic_loss(critic, b, y)[0], manual)


def test_awac_weights_are_exp_advantage_over_beta_clipped():
    actor, critic = Actor(10, 2, gen=gen()), EnsembleCritic(10, 2, gen=gen(1))
    b = batch(n=64)
    _, w = awac_actor_loss(actor, critic, b, beta=0.01, max_weight=3.0)
    det = actor.deterministic(b.obs)
    adv = critic(b.obs, b.action).min(0).values - critic(b.obs, det).min(0).values
    assert torch.allclose(w, torch.exp(adv.detach() / 0.01).clamp(max=3.0), rtol=1e-5)
    assert w.max() <= 3.0


def test_bc_loss_zero_on_own_actions():
    actor = Actor(10, 2, gen=gen())
    b = batch()
    b = b._replace(action=actor.deterministic(b.obs))
    assert bc_loss(actor, b).item() == pytest.approx(0.0, abs=1e-10)


def fill(replay, n, value):
    for i in range(n):
        v = value + i
        replay.add(torch.full((10,), float(v)), torch.zeros(2), v, torch.zeros(10), 0.0, 1.0)


def test_corrections_survive_a_full_wrap_of_the_online_region():
    rp = Replay(10, 2, corr_capacity=5, online_capacity=7, seed=0)
    rp.add_corrections(
        torch.full((5, 10), -1.0),
        torch.zeros(5, 2),
        torch.full((5,), -1.0),
        torch.zeros(5, 10),
        torch.zeros(5),
    )
    fill(rp, 7 * 3 + 2, 100)  # three full wraps and a bit
    assert rp.n_corr == 5 and rp.n_online == 7 and len(rp) == 12
    corr = rp.corrections()
    assert (corr.reward == -1).all()
    online = rp.data[5:, 10 + 2]  # reward column of the ring: only the newest 7 remain
    assert sorted(online.tolist()) == list(range(100 + 16, 100 + 23))


def test_terminated_and_truncated_stored_apart():
    rp = Replay(10, 2, 0, 4, seed=0)
    rp.add(torch.zeros(10), torch.zeros(2), 1.0, torch.zeros(10), True, False)
    rp.add(torch.zeros(10), torch.zeros(2), 2.0, torch.zeros(10), False, True)
    b = rp.split(rp.data[:2])
    assert b.terminated.tolist() == [1.0, 0.0] and b.truncated.tolist() == [0.0, 1.0]


def test_symmetric_sampling_is_half_and_half():
    rp = Replay(10, 2, corr_capacity=100, online_capacity=1000, seed=0)
    rp.add_corrections(
        torch.zeros(100, 10),
        torch.zeros(100, 2),
        torch.full((100,), -1.0),
        torch.zeros(100, 10),
        torch.zeros(100),
    )
    fill(rp, 1000, 0)
    idx = rp.sample_indices(256, corr_fraction=0.5)
    assert (idx < 100).sum() == 128 and (idx >= 100).sum() == 128
    uniform = rp.sample_indices(20_000)
    frac = (uniform < 100).float().mean().item()
    assert frac == pytest.approx(100 / 1100, abs=0.01)  # uniform: corrections are ~9% only


def test_sampling_reproducible_from_the_buffer_generator():
    def make():
        rp = Replay(10, 2, 0, 50, seed=3)
        fill(rp, 50, 0)
        return rp

    assert torch.equal(make().sample_indices(32), make().sample_indices(32))
    rp = make()
    state = rp.state_dict()
    first = rp.sample_indices(32)
    rp.load_state_dict(state)
    assert torch.equal(rp.sample_indices(32), first)


def test_sac_update_fits_a_fixed_batch_and_auto_alpha_moves():
    actor, critic = (
        Actor(10, 2, (64, 64), gen=gen()),
        EnsembleCritic(10, 2, hidden=(64, 64), gen=gen(1)),
    )
    sac = SAC(actor, critic, copy.deepcopy(critic), SACConfig(auto_alpha=True, alpha=0.1), gen(2))
    b = batch(n=128, terminated=1.0)  # targets are the rewards: a plain regression
    first = sac.update(b)["losses/critic"].item()
    for _ in range(300):
        info = sac.update(b)
    assert info["losses/critic"].item() < 0.2 * first
    assert not math.isclose(sac.alpha.item(), 0.1)


@pytest.mark.parametrize("log_std, rises", [(-3.0, True), (0.0, False)])
def test_auto_alpha_moves_towards_the_target_entropy(log_std, rises):
    # log-std -3: entropy far below the target -|A| = -2, so alpha must rise; log-std 0 (a
    # near-uniform squashed Gaussian): entropy above the target, so alpha must fall
    actor = Actor(10, 2, (64, 64), log_std_init=log_std, gen=gen())
    critic = EnsembleCritic(10, 2, hidden=(64, 64), gen=gen(1))
    sac = SAC(actor, critic, copy.deepcopy(critic), SACConfig(auto_alpha=True, alpha=0.1), gen(2))
    for _ in range(5):
        sac.update(batch(n=128))
    assert (sac.alpha.item() > 0.1) == rises, sac.alpha.item()


def test_flat_adam_matches_torch_adam_and_survives_module_zero_grad():
    from hilserl.learners.optim import FlatAdam

    def model():
        torch.manual_seed(0)
        return torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.Tanh(), torch.nn.Linear(8, 1))

    x = torch.randn(64, 4, generator=gen(3))
    y = torch.randn(64, 1, generator=gen(4))
    a, b = model(), model()
    opt_a, opt_b = FlatAdam(a.parameters(), lr=1e-2), torch.optim.Adam(b.parameters(), lr=1e-2)
    for step in range(20):
        for net, opt in ((a, opt_a), (b, opt_b)):
            if step % 2:
                net.zero_grad()  # sets .grad to None: FlatAdam must not silently stop learning
            else:
                opt.zero_grad()
            torch.nn.functional.mse_loss(net(x), y).backward()
            opt.step()
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.allclose(pa, pb, atol=1e-5), (pa - pb).abs().max()


def test_every_random_draw_is_made_on_its_generators_device(monkeypatch):
    """The CUDA path, checked on CPU: each draw names the device its generator lives on (a CUDA
    generator cannot fill a CPU tensor; `randperm` without `device=` crashed with
    --target-subset on CUDA)."""
    import hilserl.learners.awac as awac_mod
    from hilserl.learners.replay import Replay

    seen = []
    for name in ("randperm", "randint", "randn"):
        real = getattr(torch, name)

        def spy(*a, _real=real, _name=name, **kw):
            g = kw.get("generator")
            if g is not None:
                seen.append(_name)
                assert kw.get("device") is not None and torch.device(kw["device"]) == g.device
            return _real(*a, **kw)

        monkeypatch.setattr(torch, name, spy)
    actor = Actor(4, 2, (8,), gen=gen())
    critic = EnsembleCritic(4, 2, 4, (8,), gen=gen())
    rp = Replay(4, 2, 16, 16, seed=0)
    z = torch.zeros(16)
    x = torch.randn(16, 4)
    rp.add_corrections(x, torch.zeros(16, 2), z, x, z, z)
    for i in range(16):
        rp.add(x[i].numpy(), np.zeros(2, np.float32), 0.0, x[i].numpy(), False, False)
    b = rp.sample(8, 0.5)
    rp.sample(8)
    rp.sample_corrections(8)
    awac_mod.td_target(actor, critic, b, 0.99, gen(), 0.01, subset=2)
    assert {"randperm", "randint", "randn"} <= set(seen)


def utd_replay():
    rp = Replay(10, 2, corr_capacity=40, online_capacity=60, seed=7)
    g = gen(8)
    x = torch.randn(40, 10, generator=g)
    rp.add_corrections(x, torch.rand(40, 2, generator=g), torch.randn(40, generator=g), -x,
                       torch.zeros(40), torch.zeros(40))  # fmt: skip
    fill(rp, 60, 100)
    return rp


@pytest.mark.parametrize("frac, corrections", [(0.5, 1), (0.5, 2), (None, 0)])
def test_sample_utd_draws_what_k_samples_and_its_corrections_batches_would(frac, corrections):
    a, b = utd_replay(), utd_replay()
    for _ in range(2):  # the buffer is reused from call to call
        want = [a.sample(16, frac) for _ in range(3)]
        want_c = [a.sample_corrections(16) for _ in range(corrections)]
        got, got_c = b.sample_utd(3, 16, frac, corrections)
        assert len(got) == 3 and len(got_c) == corrections
        for w, g in zip(want + want_c, got + got_c, strict=True):
            assert all(torch.equal(x, y) for x, y in zip(w, g, strict=True))
    assert torch.equal(a.gen.get_state(), b.gen.get_state())


def test_replay_add_from_numpy_stores_the_row_tensors_would():
    a, b = Replay(3, 2, 0, 4), Replay(3, 2, 0, 4)
    o, n = np.array([0.1, -2.0, 3.3], np.float32), np.array([1.0, 2.0, 3.0], np.float32)
    act = np.array([0.5, -0.25], np.float32)
    a.add(o, act, -0.123456789, n, True, False)
    b.add(torch.as_tensor(o), torch.as_tensor(act), -0.123456789, torch.as_tensor(n), 1.0, 0.0)
    assert torch.equal(a.data, b.data) and a.data[0, 5] == torch.tensor(-0.123456789)
    with pytest.raises(ValueError, match="width"):
        a.add(o[:2], act, 0.0, n, False, False)


def test_a_smaller_replays_state_loads_into_a_larger_one_and_samples_alike():
    """--extend: a replay sized for a shorter budget continues in one sized for a longer one."""
    small, big = Replay(3, 2, 5, 6, seed=4), Replay(3, 2, 9, 12, seed=4)
    rows = torch.arange(9 * 6, dtype=torch.float32).reshape(6, 9)
    o, a, rew, n = torch.split(rows[:3], [3, 2, 1, 3], dim=1)
    small.add_corrections(o, a, rew.squeeze(1), n, torch.zeros(3))
    for r in rows[3:]:
        o, a, rew, n = torch.split(r, [3, 2, 1, 3])
        small.add(o, a, float(rew), n, False, False)
    small.sample(8, 0.5)  # the generator moves: its state goes across too
    big.load_state_dict(small.state_dict())
    for frac in (0.5, None):
        pairs = zip(small.sample(8, frac), big.sample(8, frac), strict=True)
        assert all(torch.equal(x, y) for x, y in pairs)
    assert (big.n_corr, big.n_online) == (3, 3)
    with pytest.raises(ValueError, match="replay shape"):  # it does not go the other way
        small.load_state_dict(Replay(3, 2, 9, 12).state_dict())


def test_actor_sample_is_the_action_forward_draws():
    actor = Actor(10, 2, (32,), log_std_init=-1.0, gen=gen())
    obs = torch.randn(5, 10, generator=gen(1))
    a, _, _ = actor(obs, gen(9))
    assert torch.equal(actor.sample(obs, gen(9)), a)


def sac_pair(precision):
    actor = Actor(10, 2, (32, 32), gen=gen())
    critic = EnsembleCritic(10, 2, hidden=(32, 32), gen=gen(1))
    cfg = SACConfig(precision=precision, actor_objective="sac_bc")
    return SAC(actor, critic, copy.deepcopy(critic), cfg, gen(2))


def test_bf16_updates_are_reproducible_float32_kept_and_learn_like_fp32():
    def run(precision):
        sac = sac_pair(precision)
        b = batch(n=64, terminated=1.0)
        first = sac.update(b, corr_batch=b)["losses/critic"].item()
        for _ in range(100):
            info = sac.update(b, corr_batch=b)
        return sac, first, info["losses/critic"].item()

    s1, first, last = run("bf16")
    s2, _, _ = run("bf16")
    f32, _, last32 = run("fp32")
    for p, q in zip(s1.actor.parameters(), s2.actor.parameters(), strict=True):
        assert torch.equal(p, q)  # bit-reproducible within the mode
    assert all(p.dtype == torch.float32 for p in s1.critic.parameters())  # master weights
    assert any(
        not torch.equal(p, q)
        for p, q in zip(s1.critic.parameters(), f32.critic.parameters(), strict=True)
    )  # the matmuls really ran in bf16
    # the same regression, learnt as far in bf16 as in float32
    assert last < 0.8 * first and last == pytest.approx(last32, rel=0.05)


def test_precision_auto_follows_the_hardware(monkeypatch):
    from hilserl.core import system

    monkeypatch.setattr(system, "bf16_native", lambda device="cpu": False)
    assert system.resolve_precision("auto") == "fp32"
    monkeypatch.setattr(system, "bf16_native", lambda device="cpu": True)
    assert system.resolve_precision("auto") == "bf16"
    assert system.resolve_precision("fp32") == "fp32" and system.resolve_precision("bf16") == "bf16"


@pytest.mark.skipif(not Path("/proc/cpuinfo").exists(), reason="reads the CPU's flags from Linux")
def test_bf16_native_reads_the_cpu_flags():
    from hilserl.core.system import bf16_native

    flags = set()
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("flags"):
            flags |= set(line.split(":", 1)[1].split())
    assert bf16_native("cpu") == bool(flags & {"avx512_bf16", "amx_tile"})
