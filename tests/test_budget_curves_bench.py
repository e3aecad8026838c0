"""``benchmarks/budget_curves.py``: saved budgets and a finished run's own end as budget points,
symlinked runs, and ``--against``'s differences with their verdicts."""

import json

import pytest


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("budget_curves")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """Two seed runs of a tiny reach experiment, HIL-SERL only, its actor saved at step 100."""
    from hilserl.api import run

    root = tmp_path_factory.mktemp("budget")
    for seed in (0, 1):
        run("pusher_reach", root / "a" / f"seed{seed}", seed=seed, corr_episodes=4,
            prior_steps=100, hil_steps=200, eval_interval=100, eval_episodes=3, test_episodes=3,
            learning_starts=50, batch_size=32, arms="hil", save_at=[100], quiet=True,
            parallel_arms=False)  # fmt: skip
    return root


def test_saved_budgets_and_the_runs_end_are_graded_on_the_test_seeds(bench, sweep, capsys):
    assert bench.main([str(sweep / "a"), "--episodes", "3", "--json", str(sweep / "a.json")]) == 0
    out = capsys.readouterr().out
    s = json.loads((sweep / "a.json").read_text())
    assert sorted(s) == ["hil", "prior"] and sorted(s["hil"]) == ["100", "200"]
    assert all(v["n"] == 6 and len(v["per_seed"]) == 2 for v in s["hil"].values())
    # the run's own end: what metrics.json says its final actor scores on the same test seeds
    final = sum(json.loads((sweep / "a" / f"seed{i}" / "metrics.json").read_text())
                ["hil_final_successes"] for i in (0, 1))  # fmt: skip
    assert s["hil"]["200"]["successes"] == final
    assert "samples to 0.90" in out


def test_against_itself_through_symlinks_is_no_difference(bench, sweep, capsys):
    b = sweep / "b"
    b.mkdir(exist_ok=True)
    for seed in (0, 1):
        link = b / f"seed{seed}"
        if not link.exists():
            link.symlink_to(sweep / "a" / f"seed{seed}", target_is_directory=True)
    assert bench.main([str(sweep / "a"), "--episodes", "3", "--against", str(b)]) == 0
    out = capsys.readouterr().out.split(f"against {b}:")[-1]
    rows = [ln for ln in out.splitlines() if ln.startswith(("hil ", "prior "))]
    assert len(rows) == 3  # prior at 0, HIL-SERL at 100 and 200
    assert all("+0.00 [" in r and "no measurable difference" in r for r in rows)
    # one seed: nothing to resample, so nothing is ranked
    assert (
        bench.main([str(sweep / "a"), "--episodes", "3", "--against", str(b), "--seeds", "0"]) == 0
    )
    assert "not ranked (under two common seeds)" in capsys.readouterr().out
    # a folder with fewer seeds: both sides pooled over the seeds they share, not all of each
    c = sweep / "c"
    c.mkdir(exist_ok=True)
    if not (c / "seed0").exists():
        (c / "seed0").symlink_to(sweep / "a" / "seed0", target_is_directory=True)
    assert bench.main([str(sweep / "a"), "--episodes", "3", "--against", str(c)]) == 0
    out = capsys.readouterr().out.split(f"against {c}:")[-1]
    rows = [ln for ln in out.splitlines() if ln.startswith(("hil ", "prior "))]
    assert len(rows) == 3 and all("/3 against " in r and "+0.00 [" in r for r in rows), rows


def test_a_folder_without_runs_is_a_one_line_error(bench, tmp_path, capsys):
    assert bench.main([str(tmp_path), "--episodes", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no finished run" in err[0]


def test_a_grade_cache_counts_only_for_the_bytes_it_names(bench, sweep, tmp_path):
    """A run redone with --force, or carried on with --extend, rewrites its final actor: the old
    grade beside it must not stand for the new one."""
    import os

    out = tmp_path / "g.json"
    assert bench.main([str(sweep / "a"), "--episodes", "3", "--json", str(out)]) == 0
    truth = json.loads(out.read_text())["hil"]["200"]["successes"]
    cache = sweep / "a" / "seed0" / "hil_final_actor.grade.json"
    g = json.loads(cache.read_text())
    assert len(g["sha256"]) == 64
    for stale in ({**g, "successes": 99, "sha256": "0" * 64}, {"episodes": 3, "successes": 99}):
        cache.write_text(json.dumps(stale))
        os.utime(cache, (0, 0))  # a cache without a hash counts only while newer than the actor
        assert bench.main([str(sweep / "a"), "--episodes", "3", "--json", str(out)]) == 0
        assert json.loads(out.read_text())["hil"]["200"]["successes"] == truth, stale
    fake = 0 if g["successes"] else 3
    cache.write_text(json.dumps({**g, "successes": fake}))  # the same bytes: the cache is used
    assert bench.main([str(sweep / "a"), "--episodes", "3", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["hil"]["200"]["successes"] == truth - g["successes"] + fake
    cache.write_text(json.dumps(g))
