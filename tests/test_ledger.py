"""eval.ledger on fake run directories with hand-chosen numbers (no training)."""

import csv
import io
import json

import pytest

from eval.ledger import build_ledger, to_csv, to_json, to_markdown, to_terminal
from eval.runs import find_runs, load_run
from eval.stats import wilson_interval
from hilserl.cli.report import write_report, write_run_curve

N = 30
# seed: (prior dist, prior k, HIL k, scratch k, scratch steps-to-threshold) -- the reference
# chapter's figures: success 0.37/0.33/0.33 for prior and HIL, 0.10/0.07/0.27 for scratch
SEEDS = {
    0: (0.061, 11, 11, 3, 10_000),
    1: (0.074, 10, 10, 2, 11_000),
    2: (0.069, 10, 10, 8, 10_000),
}


def fake_metrics(seed, **overrides):
    """Exactly the keys `hilserl run` writes to metrics.json."""
    prior, k_prior, k_hil, k_scratch, scratch_steps = SEEDS[seed]
    steps = [0, 5_000, 10_000, 15_000]
    metrics = {
        "seed": seed, "env_id": "hilserl/PusherReach-v0", "threshold": 0.10,
        "success_radius": 0.05, "corr_episodes": 60, "n_pooled": N,
        "random_eval_metric": 0.176, "expert_eval_metric": 0.002,
        "prior_eval_metric": prior, "prior_success_rate": k_prior / N, "prior_successes": k_prior,
        "hil_steps_to_threshold": 0, "scratch_steps_to_threshold": scratch_steps,
        "hil_best_metric": prior + 0.004, "hil_best_step": 5_000,
        "hil_success_rate": 0.99, "hil_successes": k_hil,  # wrong rate on purpose: not trusted
        "scratch_best_metric": 0.086, "scratch_best_step": 15_000,
        "scratch_success_rate": k_scratch / N, "scratch_successes": k_scratch,
        "hil_final_metric": 0.070, "hil_final_success_rate": 9 / N, "hil_final_successes": 9,
        "scratch_final_metric": 0.090, "scratch_final_success_rate": 2 / N,
        "scratch_final_successes": 2,
        "diff_ci_lo": -0.9, "diff_ci_hi": 0.9, "gap_significant": False,  # wrong: not trusted
        "curves": {
            "hil": {"steps": steps, "metric": [prior, 0.065, 0.07, 0.07],
                    "success_rate": [0.3, 0.37, 0.3, 0.3]},
            "scratch": {"steps": steps, "metric": [0.18, 0.12, 0.095, 0.086],
                        "success_rate": [0.0, 0.03, 0.07, 0.1]},
        },
        "wall_clock": {"corrections": 1.0, "prior": 20.0, "hil": 200.0, "scratch": 190.0,
                       "total": 411.0},
        "hil_steps": 15_000, "scratch_steps": 15_000,
    }  # fmt: skip
    return {**metrics, **overrides}


def write_run(run_dir, metrics):
    run_dir.mkdir(parents=True)
    (run_dir / "config.json").write_text(json.dumps({"seed": metrics["seed"]}))
    (run_dir / "metrics.json").write_text(json.dumps(metrics))
    return run_dir


@pytest.fixture
def run_dirs(tmp_path):
    return [write_run(tmp_path / "runs" / f"seed{s}", fake_metrics(s)) for s in SEEDS]


@pytest.fixture
def ledger(run_dirs):
    return build_ledger([load_run(d) for d in run_dirs])


def test_difference_ci_recomputed_not_read(ledger):
    (group,) = ledger["groups"]
    # 11/30 vs 3/30: Wilson (0.2187, 0.5449) and (0.0346, 0.2562), so
    # lo = 0.2667 - hypot(0.3667 - 0.2187, 0.2562 - 0.1000) = 0.0515,
    # hi = 0.2667 + hypot(0.5449 - 0.3667, 0.1000 - 0.0346) = 0.4565 (the chapter: +0.05 .. +0.46)
    expected = {0: (0.0515, 0.4565), 1: (0.0633, 0.4519), 2: (-0.1603, 0.2848)}
    for d in group["diffs"]:
        assert (d["ci_lo"], d["ci_hi"]) == pytest.approx(expected[d["seed"]], abs=5e-5)
    assert [d["excludes_zero"] for d in group["diffs"]] == [True, True, False]


def test_rows_use_wilson_from_counts(ledger):
    rows = {(r["seed"], r["arm"]): r for r in ledger["groups"][0]["rows"]}
    assert len(rows) == 9
    hil0 = rows[0, "hil"]
    assert hil0["success_rate"] == pytest.approx(11 / 30)  # not the 0.99 in the file
    assert (hil0["ci_lo"], hil0["ci_hi"]) == pytest.approx((0.2187, 0.5449), abs=5e-5)
    assert hil0["final_successes"] == 9
    assert (hil0["final_ci_lo"], hil0["final_ci_hi"]) == wilson_interval(9, 30)
    assert rows[0, "prior"]["steps_to_threshold"] == 0  # 0.061 < 0.10
    assert rows[0, "prior"]["final_metric"] == rows[0, "prior"]["best_metric"] == 0.061
    prior_test = build_ledger([fake_metrics(0, prior_test_metric=0.058)])["groups"][0]["rows"][0]
    assert (prior_test["best_metric"], prior_test["final_metric"]) == (0.061, 0.058)
    assert rows[1, "scratch"]["steps_to_threshold"] == 11_000


def test_ablation_pools_counts(ledger):
    ablation = {a["arm"]: a for a in ledger["groups"][0]["ablation"]}
    assert (ablation["hil"]["successes"], ablation["hil"]["n"]) == (31, 90)
    assert (ablation["scratch"]["successes"], ablation["scratch"]["n"]) == (13, 90)
    lo, hi = wilson_interval(13, 90)
    assert (ablation["scratch"]["ci_lo"], ablation["scratch"]["ci_hi"]) == (lo, hi)
    assert ablation["scratch"]["median_steps_to_threshold"] == 10_000
    assert ablation["prior"]["median_steps_to_threshold"] == 0
    assert ablation["prior"]["mean_best_metric"] == pytest.approx((0.061 + 0.074 + 0.069) / 3)


def test_summary_line(ledger):
    assert ledger["groups"][0]["summary"] == (
        "HIL-SERL clears at 0 on 3/3 seeds; scratch median 10,000 (3/3 cleared); "
        "success gap (HIL - scratch) excludes zero on 2/3 seeds"
    )


def test_summary_counts_a_seed_that_never_clears():
    runs = [
        fake_metrics(0, hil_steps_to_threshold=0),
        fake_metrics(1, hil_steps_to_threshold=500, scratch_steps_to_threshold=None),
        fake_metrics(2, scratch_steps_to_threshold=12_000, prior_eval_metric=0.12),
    ]
    (group,) = build_ledger(runs)["groups"]
    # scratch steps {10,000, never, 12,000}: "never" sorts last, so the median is 12,000
    assert group["summary"].startswith(
        "HIL-SERL median 0 (3/3 cleared); scratch median 12,000 (2/3 cleared); "
    )
    prior2 = next(r for r in group["rows"] if r["seed"] == 2 and r["arm"] == "prior")
    assert prior2["steps_to_threshold"] is None
    runs[0]["scratch_steps_to_threshold"] = None
    (group,) = build_ledger(runs)["groups"]
    assert "scratch median not reached (1/3 cleared)" in group["summary"]


def test_csv_json_markdown_terminal(ledger):
    rows = list(csv.DictReader(io.StringIO(to_csv(ledger))))
    assert len(rows) == 9
    hil0 = next(r for r in rows if r["seed"] == "0" and r["arm"] == "hil")
    assert float(hil0["ci_lo"]) == pytest.approx(0.2187, abs=5e-5)
    assert float(hil0["diff_ci_lo"]) == pytest.approx(0.0515, abs=5e-5)
    assert hil0["diff_excludes_zero"] == "True"

    parsed = json.loads(to_json(ledger))
    assert parsed["groups"][0]["diffs"][2]["ci_lo"] == pytest.approx(-0.1603, abs=5e-5)
    assert parsed["groups"][0]["summary"] == ledger["groups"][0]["summary"]

    md = to_markdown(ledger)
    assert "| 0 | HIL-SERL | 0 | 11/30 0.37 [0.22, 0.54] |" in md
    assert "| 0 | 11/30 | 3/30 | +0.27 | [+0.05, +0.46] | yes |" in md
    assert "| 1 | scratch | 11,000 |" in md
    assert f"**{ledger['groups'][0]['summary']}**" in md

    text = to_terminal(ledger)
    assert ledger["groups"][0]["summary"] in text
    lines = text.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("seed  arm"))
    column = lines[header].index("samples to threshold")
    assert lines[header + 2][column:].startswith("0 ")  # seed 0, prior alone, aligned
    assert lines[header + 3][column:].startswith("10,000")  # seed 0, scratch


def test_malformed_and_missing_metrics(tmp_path):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "metrics.json").write_text('{"seed": 0, ')
    with pytest.raises(ValueError, match="not a run directory: .*bad.*malformed"):
        load_run(bad)
    (bad / "metrics.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="not a run directory"):
        load_run(bad)
    metrics = fake_metrics(0)
    del metrics["hil_successes"]
    (bad / "metrics.json").write_text(json.dumps(metrics))
    with pytest.raises(ValueError, match="lacks hil_successes"):
        load_run(bad)
    with pytest.raises(FileNotFoundError, match="not a run directory"):
        load_run(tmp_path / "nowhere")


def test_load_run_passes_extra_keys_through(tmp_path):
    run = load_run(write_run(tmp_path / "r", fake_metrics(0, label="corr5", extra=[1])))
    assert (run["label"], run["extra"], run["run_dir"]) == ("corr5", [1], str(tmp_path / "r"))


def test_find_runs(tmp_path):
    a = write_run(tmp_path / "a", fake_metrics(0))
    b = write_run(tmp_path / "sweep" / "seed1", fake_metrics(1))
    unfinished = tmp_path / "sweep" / "seed2"
    unfinished.mkdir()
    (unfinished / "config.json").write_text("{}")
    write_run(tmp_path / "deep" / "x" / "y", fake_metrics(2))  # three levels: not found
    (a / "checkpoints").mkdir()
    assert find_runs([tmp_path]) == sorted([a, b])
    assert find_runs([tmp_path], include_unfinished=True) == sorted([a, b, unfinished])
    assert find_runs([b, tmp_path / "sweep"], include_unfinished=True) == [b, unfinished]
    assert find_runs([unfinished]) == []
    assert find_runs(str(tmp_path / "a")) == [a]  # one path, not a list of characters
    with pytest.raises(FileNotFoundError):
        find_runs([tmp_path / "missing"])


def test_sweep_groups_by_swept_value():
    runs = [
        fake_metrics(s, swept={"flag": "corr-episodes", "value": v}, label=f"corr{v}")
        for v in (60, 5, 10)
        for s in (1, 0)
    ]
    groups = build_ledger(runs)["groups"]
    assert [g["swept"]["value"] for g in groups] == [5, 10, 60]
    assert [g["seeds"] for g in groups] == [[0, 1]] * 3
    assert groups[0]["label"] == "corr5"
    text = to_terminal({"groups": groups, "unfinished": []})
    assert "--corr-episodes 5: corr5: hilserl/PusherReach-v0" in text
    assert len(list(csv.DictReader(io.StringIO(to_csv(build_ledger(runs)))))) == 18


def test_duplicate_seed_and_empty_raise():
    with pytest.raises(ValueError, match="seed appears twice"):
        build_ledger([fake_metrics(0), fake_metrics(0)])
    with pytest.raises(ValueError, match="no finished runs"):
        build_ledger([])


def test_write_report(tmp_path, run_dirs):
    (tmp_path / "runs" / "seed9").mkdir()
    (tmp_path / "runs" / "seed9" / "config.json").write_text("{}")  # still running
    out = tmp_path / "report"
    paths = write_report([tmp_path / "runs"], out)
    names = {"txt": "ledger.txt", "md": "ledger.md", "csv": "ledger.csv", "json": "ledger.json"}
    assert {k: p.name for k, p in paths.items()} == {**names, "png": "curves.png"}
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in paths.values())
    assert paths["png"].read_bytes().startswith(b"\x89PNG")
    text = paths["txt"].read_text()
    assert "HIL-SERL clears at 0 on 3/3 seeds" in text
    assert "not counted: not a run directory" in text and "seed9" in text
    assert json.loads(paths["json"].read_text())["unfinished"]
    (tmp_path / "runs" / "seed9" / "metrics.json").write_text("{")  # corrupt, not unfinished
    with pytest.raises(ValueError, match="seed9 .metrics.json is malformed"):
        write_report([tmp_path / "runs"], out)


def test_plot_run_curve(tmp_path):
    png = write_run_curve(fake_metrics(0), tmp_path / "fig" / "curve.png")
    assert png.read_bytes().startswith(b"\x89PNG")
    assert [p.name for p in png.parent.iterdir()] == ["curve.png"]


def test_report_ablation_seeds_keeps_only_those_seeds(tmp_path, hilserl_cmd):
    """`hilserl report --ablation A B --seeds ...`: tuning seeds reported apart from the
    confirmation seeds of the same folders; a seed no variant has is a one-line error."""
    import subprocess

    extra = {"hil_online_successes": 10, "hil_online_best_metric": 0.065,
             "hil_online_max_metric": 0.07, "interventions": 0}  # fmt: skip
    for variant, k in (("base", 9), ("other", 12)):
        for s in SEEDS:
            write_run(tmp_path / variant / f"seed{s}",
                      fake_metrics(s, hil_final_successes=k + s, **extra))  # fmt: skip

    def report(*args):
        return subprocess.run([*hilserl_cmd, "report", "--ablation", str(tmp_path / "base"),
                               str(tmp_path / "other"), *args], capture_output=True, text=True,
                              timeout=120)  # fmt: skip

    every, some = report(), report("--seeds", "0", "2")
    assert every.returncode == some.returncode == 0, some.stderr
    assert "9/30 10/30 11/30" in every.stdout and " 90 " in every.stdout
    assert "9/30 11/30" in some.stdout and "10/30" not in some.stdout and " 60 " in some.stdout
    bad = report("--seeds", "7")
    assert bad.returncode != 0 and "no finished runs of seeds 7 under" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr
    # a variant assembled from symlinked run folders (seeds of two sweeps) is read as a sweep
    (tmp_path / "linked").mkdir()
    for s in SEEDS:
        (tmp_path / "linked" / f"seed{s}").symlink_to(tmp_path / "other" / f"seed{s}")
    from eval.ablation import load_variant

    assert [r["seed"] for r in load_variant(tmp_path / "linked")] == list(SEEDS)
    no = subprocess.run([*hilserl_cmd, "report", str(tmp_path / "base"), "--seeds", "0"],
                        capture_output=True, text=True, timeout=120)  # fmt: skip
    assert no.returncode == 2 and "--seeds needs --ablation" in no.stderr
