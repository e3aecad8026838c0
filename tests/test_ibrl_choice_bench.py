"""``benchmarks/ibrl_choice.py``: the deployed IBRL policy as graded elsewhere, its prior's share
of the steps, and the online actor alone."""

import pytest
import torch


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("ibrl_choice")


@pytest.fixture(scope="module")
def ibrl_run(tmp_path_factory):
    from hilserl.api import run

    out = tmp_path_factory.mktemp("ibrl") / "seed0"
    metrics = run("pusher_reach", out, corr_episodes=4, prior_steps=100, hil_steps=200,
                  eval_interval=100, eval_episodes=3, test_episodes=5, learning_starts=50,
                  batch_size=32, arms="hil", ibrl=True, save_at=[100], quiet=True)  # fmt: skip
    return out, metrics


def test_the_counting_policy_acts_as_the_deployed_one(bench, ibrl_run):
    from hilserl.core.policies import load_actor

    policy = load_actor(ibrl_run[0] / "hil_final_actor.pt", expect_dims=None)
    counted = bench.Counted(policy)
    obs = torch.randn(64, policy.obs_dim)
    assert torch.equal(counted.deterministic(obs), policy.deterministic(obs))
    assert counted.steps == 64 and 0 <= counted.prior_won <= 64


def test_each_budget_is_graded_on_the_test_seeds(bench, ibrl_run):
    out, metrics = ibrl_run
    res = bench.measure(out.parent, episodes=5)
    assert sorted(res) == [100, 200]
    end = res[200][0]
    assert end["deployed"] == metrics["hil_final_successes"] and end["n"] == 5
    assert 0.0 <= end["prior_share"] <= 1.0 and 0 <= end["actor_alone"] <= 5


def test_a_folder_without_ibrl_runs_is_one_line_and_exit_2(bench, tmp_path, capsys):
    assert bench.main([str(tmp_path)]) == 2
    assert "no --ibrl run" in capsys.readouterr().err
