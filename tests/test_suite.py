"""The suite surface: tasks by tag, `hilserl suite` (every task x seed x arm, resumable, locked)
and the suite report (the table, the normalised score, its aggregate and interval)."""

import dataclasses
import json
import subprocess
import sys
from types import SimpleNamespace

import pytest

from eval import suite as suite_table
from eval.stats import aggregate
from hilserl import tasks
from hilserl.experiment.suite import KNOWN_TAGS, select_tasks, tasks_with_tags

HILSERL = [sys.executable, "-m", "hilserl.cli"]
SMOKE = ["suite", "--smoke", "--seeds", "0", "--arms", "hil", "--workers", "1", "--quiet"]


def cli(*args, timeout=600):
    return subprocess.run([*HILSERL, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)  # fmt: skip


def one_error_line(p, cmd: str) -> str:
    assert p.returncode == 2, (p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"hilserl {cmd}: error: "), p.stderr
    assert "Traceback" not in p.stderr
    return lines[0]


# ---- tags ---------------------------------------------------------------------------------------
def test_tasks_with_tags_keeps_the_tasks_with_every_tag():
    assert [s.name for s in tasks_with_tags()] == list(tasks.SUITE)
    sparse = tasks_with_tags(["sparse"])
    assert "pusher_push_sparse" in [s.name for s in sparse]
    assert all("sparse" in s.tags for s in sparse)
    both = tasks_with_tags(["hard", "contact"])
    assert all({"hard", "contact"} <= set(s.tags) for s in both)
    assert {s.name for s in both} == {
        n for n, s in tasks.SUITE.items() if {"hard", "contact"} <= set(s.tags)
    }
    reach = tasks.get("pusher_reach")
    made_up = [reach, dataclasses.replace(reach, name="sparse_reach", tags=("easy", "sparse"))]
    assert [s.name for s in tasks_with_tags(["easy", "sparse"], made_up)] == ["sparse_reach"]
    assert tasks_with_tags(["easy", "dense", "contact"], made_up) == []


def test_an_unknown_tag_is_refused_with_the_known_ones():
    with pytest.raises(ValueError, match="unknown tag 'shiny'; known tags: easy, medium"):
        tasks_with_tags(["easy", "shiny"])
    line = one_error_line(cli("tasks", "--tag", "shiny"), "tasks")
    assert all(t in line for t in KNOWN_TAGS)


def test_tasks_cli_filters_by_tag_and_shows_the_tags():
    p = cli("tasks", "--tag", "sparse")
    assert p.returncode == 0, p.stderr
    rows = p.stdout.splitlines()
    assert "tags" in rows[0]
    assert any(r.startswith("pusher_push_sparse ") and "hard sparse contact" in r for r in rows)
    assert not any(r.startswith(("pusher_reach ", "pusher_push ")) for r in rows)
    everything = cli("tasks").stdout
    assert all(f"{n} " in everything for n in tasks.SUITE)


@pytest.mark.parametrize("n", [0, -3, 100_001])
def test_tasks_measure_is_bounded(n):
    assert "--measure must be in [1, 100000]" in one_error_line(
        cli("tasks", "--measure", n), "tasks"
    )


def test_select_tasks_takes_names_and_tags_in_suite_order_once():
    order = list(tasks.SUITE)
    assert select_tasks([]) == order
    picked = select_tasks(["pusher_reach", "sparse", "pusher_push_sparse", "hilserl/PusherPush-v0"])
    assert picked == [
        n for n in order if n in {"pusher_reach", "pusher_push", "pusher_push_sparse"}
    ]
    with pytest.raises(ValueError, match="neither a task nor a tag"):
        select_tasks(["pusher_nope"])


@pytest.mark.parametrize("args, needle", [
    (["--tasks", "pusher_nope"], "neither a task nor a tag"),
    (["--tasks", "shiny"], "neither a task nor a tag"),
    (["--seeds", "0", "0"], "duplicates"),
    (["--arms", "hil,nope"], "--arms"),
    (["--workers", "0"], "--workers"),
])  # fmt: skip
def test_suite_bad_input_is_one_line_and_runs_nothing(tmp_path, args, needle):
    out = tmp_path / "s"
    p = cli("suite", "--smoke", "--tasks", "pusher_reach", "--out", out, *args)
    assert needle in one_error_line(p, "suite")
    assert not list(out.glob("*/seed*"))


def test_suite_out_on_a_file_names_the_path_not_an_errno(tmp_path):
    out = tmp_path / "taken"
    out.write_text("a finished result")
    line = one_error_line(cli("suite", "--smoke", "--tasks", "pusher_reach", "--out", out), "suite")
    assert f"{out}: file exists" in line and "Errno" not in line
    assert out.read_text() == "a finished result"


# ---- the normalised score and its aggregate, on made-up numbers --------------------------------
def test_normalise_puts_random_at_0_and_expert_at_1():
    assert suite_table.normalise(0.2, 0.2, 0.8) == 0.0
    assert suite_table.normalise(0.8, 0.2, 0.8) == 1.0
    assert suite_table.normalise(0.5, 0.2, 0.8) == pytest.approx(0.5)
    assert suite_table.normalise(0.0, 0.2, 0.8) == pytest.approx(-1 / 3)  # not clipped
    with pytest.raises(ValueError):
        suite_table.normalise(0.5, 0.5, 0.5)


def _run(task: str, seed: int, k_prior: int, k_hil: int, n: int = 10) -> dict:
    alike = {"env_id": task, "task": task, "threshold": 0.05, "success_radius": 0.05,
             "n_pooled": n, "hil_steps": 200, "scratch_steps": 200, "corr_episodes": 4}  # fmt: skip
    return {**alike, "seed": seed, "prior_successes": k_prior, "prior_eval_metric": 0.1,
            "hil_final_successes": k_hil, "hil_steps_to_threshold": 100 * seed or None,
            "scratch_final_successes": None,
            "run_dir": f"/nonexistent/{task}/seed{seed}"}  # fmt: skip


def test_the_aggregate_of_made_up_runs(monkeypatch):
    # task a: random 0.2, expert 0.8 (calibration); task b: no calibration (0 and 1)
    specs = {"a": SimpleNamespace(calibration={"random_success": 0.2, "expert_success": 0.8},
                                  tags=("easy", "dense")),
             "b": SimpleNamespace(calibration={}, tags=("hard", "sparse"))}  # fmt: skip
    monkeypatch.setattr(suite_table, "_spec", specs.get)
    # HIL-SERL finals: a 2,5,8,8 /10 -> scores 0, 0.5, 1, 1; b 1,3,5,9 /10 -> 0.1, 0.3, 0.5, 0.9
    runs = [_run("a", s, 2, k) for s, k in enumerate((2, 5, 8, 8))]
    runs += [_run("b", s, 0, k) for s, k in enumerate((1, 3, 5, 9))]
    got = suite_table.build_suite(runs)
    a, b = got["tasks"]
    assert a["arms"]["hil"]["per_seed_score"] == pytest.approx([0, 0.5, 1, 1])
    assert b["reference"] == {"random": 0.0, "random_from": "default", "expert": 1.0,
                              "expert_from": "default"}  # fmt: skip
    assert (a["arms"]["hil"]["successes"], a["arms"]["hil"]["n"]) == (23, 40)
    assert a["arms"]["hil"]["median_steps_to_threshold"] == 250  # seeds 1, 2, 3: 100, 200, 300
    assert a["arms"]["scratch"] is None and "scratch" not in got["aggregate"]
    hil = got["aggregate"]["hil"]
    # pooled, sorted: 0 0.1 | 0.3 0.5 0.5 0.9 | 1 1 -> IQM 0.55; mean 4.3 / 8; gap 3.7 / 8
    assert hil["iqm"]["value"] == pytest.approx(0.55)
    assert hil["mean"]["value"] == pytest.approx(4.3 / 8)
    assert hil["optimality_gap"]["value"] == pytest.approx(3.7 / 8)
    lo, hi = hil["iqm"]["ci"]
    assert lo < 0.55 < hi and (hil["runs"], hil["tasks"]) == (8, 2)
    assert got == suite_table.build_suite(runs)  # a fixed bootstrap seed: the same numbers
    # the stratified bootstrap resamples seeds within a task: one seed per task, no spread
    one = aggregate({"a": [0.2], "b": [0.6]})
    assert one["mean"] == {"value": pytest.approx(0.4), "ci": [pytest.approx(0.4)] * 2}
    text = suite_table.to_text(got)
    assert any("IQM 0.55 [" in line for line in text.splitlines()) and "one seed" not in text
    got["aggregate"]["hil"]["single_seed_tasks"] = 2  # as if each task had one seed
    assert "one seed per task: nothing to resample" in suite_table.to_text(got)


def test_a_score_just_below_zero_prints_as_zero_not_minus_zero():
    # scratch's aggregate on the contact tasks is a hair below 0 (random is the zero)
    s = {"value": -0.0004, "ci": [-0.003, -0.0001]}
    assert suite_table._interval(s) == "0.00 [0.00, 0.00]"
    assert suite_table._interval({"value": -0.25, "ci": [-0.5, 0.1]}) == "-0.25 [-0.50, 0.10]"


# ---- hilserl suite, end to end ------------------------------------------------------------------
@pytest.fixture(scope="module")
def smoke_suite(tmp_path_factory):
    out = tmp_path_factory.mktemp("suite") / "s"
    p = cli(*SMOKE, "--tasks", "pusher_reach", "pusher_push", "--out", out)
    assert p.returncode == 0, p.stderr
    return out, p


def test_suite_runs_every_task_and_seed(smoke_suite):
    out, p = smoke_suite
    for task in ("pusher_reach", "pusher_push"):
        m = json.loads((out / task / "seed0" / "metrics.json").read_text())
        assert m["task"] == task and m["arms"] == ["hil"]
        assert "suite [" in p.stdout and f"{task}: 1 run, 0 already finished" in p.stdout
    assert (out / "report" / "suite.txt").read_text() in p.stdout


def test_a_rerun_skips_the_finished_runs(smoke_suite):
    out, _ = smoke_suite
    before = {
        t: (out / t / "seed0" / "metrics.json").read_bytes()
        for t in ("pusher_reach", "pusher_push")
    }
    p = cli(*SMOKE, "--tasks", "pusher_reach", "pusher_push", "--out", out)
    assert p.returncode == 0, p.stderr
    for task, data in before.items():
        assert f"{task}: 1 run, 1 already finished, 0 to run" in p.stdout
        assert (out / task / "seed0" / "metrics.json").read_bytes() == data


def test_a_second_suite_on_the_folder_is_refused(smoke_suite):
    from hilserl.experiment.snapshot import locked

    out, _ = smoke_suite
    with locked(out, "suite"):
        p = cli(*SMOKE, "--tasks", "pusher_reach", "--out", out)
    assert "another hilserl suite is using" in one_error_line(p, "suite")


def test_other_settings_over_finished_runs_are_refused_before_any_run(smoke_suite):
    out, _ = smoke_suite
    args = ["suite", "--smoke", "--seeds", "0", "--arms", "hil,scratch", "--quiet"]
    p = cli(*args, "--tasks", "pusher_push", "--out", out)
    assert "holds a finished run with other settings" in one_error_line(p, "suite")
    assert json.loads((out / "pusher_push" / "seed0" / "metrics.json").read_text())["arms"] == [
        "hil"
    ]


def test_report_on_a_suite_folder_prints_the_suite_table(smoke_suite, tmp_path):
    out, _ = smoke_suite
    p = cli("report", out, "--out", tmp_path / "rep")
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith("suite: 2 tasks, 2 runs")
    assert any(line.startswith("pusher_reach ") and "/5 = " in line for line in lines)
    assert any("IQM" in line and "[" in line and "HIL-SERL" in line for line in lines)
    for name in ("suite.txt", "suite.md", "suite.json", "suite.png"):
        assert (tmp_path / "rep" / name).is_file()
    saved = json.loads((tmp_path / "rep" / "suite.json").read_text())
    assert [t["task"] for t in saved["tasks"]] == [
        n for n in tasks.SUITE if n in ("pusher_reach", "pusher_push")
    ]
    # one task's folder: its own ledger, as before
    one = cli("report", out / "pusher_reach", "--out", tmp_path / "one")
    assert one.returncode == 0 and one.stdout.startswith("pusher_reach, threshold")
    assert (tmp_path / "one" / "ledger.txt").is_file()


def test_the_whole_suite_smoke_runs_and_reports_an_aggregate(smoke_suite, tmp_path):
    """Every registered task (whatever the registry holds now), one seed, the HIL-SERL arm; from
    a copy of the two-task suite, so its two finished runs are kept and the others added."""
    import shutil

    out = tmp_path / "all"
    shutil.copytree(smoke_suite[0], out)
    p = cli(*SMOKE, "--out", out, timeout=1200)
    assert p.returncode == 0, p.stderr
    assert "pusher_reach: 1 run, 1 already finished, 0 to run" in p.stdout
    for task in tasks.SUITE:
        assert (out / task / "seed0" / "metrics.json").is_file(), task
    lines = p.stdout.splitlines()
    assert any(line.startswith(f"suite: {len(tasks.SUITE)} tasks") for line in lines)
    assert any("IQM" in line and "[" in line and "HIL-SERL" in line for line in lines)
    assert json.loads((out / "suite.json").read_text())["tasks"] == list(tasks.SUITE)


def test_tasks_prints_each_tasks_documented_clone_and_bc_needs_measure(hilserl_cmd):
    import subprocess

    p = subprocess.run([*hilserl_cmd, "tasks", "--tag", "contact"], capture_output=True, text=True)
    assert p.returncode == 0 and "BC60 success" in p.stdout and "0.310" in p.stdout  # push's
    p = subprocess.run([*hilserl_cmd, "tasks", "--bc"], capture_output=True, text=True)
    assert p.returncode == 2 and "--bc goes with --measure" in p.stderr


@pytest.mark.slow
def test_tasks_measure_bc_trains_the_clones(hilserl_cmd):
    import subprocess

    args = [*hilserl_cmd, "tasks", "--measure", "5", "--bc", "--tag", "easy"]
    p = subprocess.run(args, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0 and "BC60" in p.stdout
    assert "BC60 documented" not in p.stdout


def test_every_contact_task_has_push_power():
    """The suite's contact tasks validate on 50 episodes, choose by success and report on 100
    test episodes, as push does (their task pages say "push's budgets")."""
    from hilserl import tasks

    push = tasks.get("pusher_push")
    contact = [tasks.get(n) for n in tasks.names() if "contact" in tasks.get(n).tags]
    assert len(contact) >= 5
    for spec in contact:
        assert spec.budgets == push.budgets and spec.select == "success", spec.name
        assert spec.budgets.test_episodes >= 100 and spec.budgets.eval_episodes >= 50


def test_the_reference_footnote_only_when_a_task_has_a_default_reference():
    from eval.suite import FOOT, _foot

    def suite(*froms):
        return {"tasks": [{"reference": {"random_from": a, "expert_from": b}} for a, b in froms]}

    assert _foot(suite(("calibration", "calibration"))) == []
    assert _foot(suite(("calibration", "calibration"), ("calibration", "default"))) == [FOOT]
