"""``benchmarks/episode_success.py``: the online episodes that reached the goal, recounted from
a finished run's replay, agree with the run's own count; a replay that does not reproduce is
refused."""

import pytest
import torch


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("episode_success")


@pytest.fixture(scope="module")
def push_run(tmp_path_factory):
    """A real push run where the expert drives whole episodes, in about half of them: those end
    at the goal, the others (the barely trained policy's) do not."""
    from hilserl.api import run

    out = tmp_path_factory.mktemp("es") / "seed3"
    # the eager update: compiling push's preset would cost more than this short run trains
    m = run("pusher_push", out, seed=3, corr_episodes=4, prior_steps=100, hil_steps=800,
            learning_starts=200, eval_interval=400, eval_episodes=2, test_episodes=2,
            arms="hil", interventions=True, intervene_mode="episode", intervene_after=0,
            intervene_steps=100, intervene_prob=0.6, quiet=True,
            update="eager")  # fmt: skip
    return out, m


def test_the_recount_is_the_runs_own_count(bench, push_run, capsys):
    out, m = push_run
    r = bench.recount(out)
    curve = m["curves"]["hil"]
    assert len(r["ends"]) == curve["episodes"][-1] and sum(r["wins"]) == curve["ep_successes"][-1]
    per = bench.intervals(r)  # raises if any interval disagrees with the run's own count
    assert [n for _, n in per] == [
        b - a for a, b in zip(curve["episodes"][:-1], curve["episodes"][1:], strict=True)
    ]
    assert 0 < curve["ep_successes"][-1] < curve["episodes"][-1]  # a count, not a constant
    assert bench.main([str(out.parent)]) == 0
    k, n = curve["ep_successes"][-1], curve["episodes"][-1]
    assert f"| {out.parent.name} | 3 |" in (text := capsys.readouterr().out)
    assert f"{k}/{n} = " in text  # all online episodes, the last column


def test_a_replay_that_does_not_come_back_is_refused(bench, push_run, tmp_path):
    import shutil

    out, _ = push_run
    bad = tmp_path / "seed3"
    shutil.copytree(out, bad)
    path = bad / "state" / "hil.pt"
    snap = torch.load(path, weights_only=False)
    data = snap["replay"]["data"]
    data[len(data) - 800 + 5, 18] += (
        0.5  # one stored action (after the 18-d observation) of the online ring, changed
    )
    torch.save(snap, path)
    with pytest.raises(ValueError, match="step 6 did not come back as stored"):
        bench.recount(bad)


def test_a_run_the_count_cannot_replay_is_refused(bench, push_run, tmp_path):
    import json
    import shutil

    out, _ = push_run
    bad = tmp_path / "seed3"
    shutil.copytree(out, bad)
    cfg = json.loads((bad / "config.json").read_text())
    (bad / "config.json").write_text(json.dumps(cfg | {"n_step": 3}))
    with pytest.raises(ValueError, match="cannot be recounted"):
        bench.recount(bad)


def test_bad_input_is_one_line_and_seeds_filter_before_the_recount(bench, push_run, capsys):
    out, _ = push_run
    assert bench.main([str(out.parent / "missing")]) == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .endswith("no such directory: " + str(out.parent / "missing"))
    )
    assert bench.main([str(out.parent), "--seeds", "4"]) == 2  # the folder holds seed 3 only
    err = capsys.readouterr()
    assert err.out == "" and err.err.count("\n") == 1 and "no finished HIL-SERL run" in err.err
    assert bench.main([str(out.parent), "--seeds", "3"]) == 0
    assert f"| {out.parent.name} | 3 |" in capsys.readouterr().out
