"""`hilserl report` merges saved suite reports (suite.json) with run folders into one table and
one score: a suite measured in parts, on other machines or at other times, is reported whole."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from eval import suite as suite_table

HILSERL = [sys.executable, "-m", "hilserl.cli"]


def _run(task: str, seed: int, k_prior: int, k_scratch: int, k_hil: int, n: int = 100) -> dict:
    """A finished run's metrics as eval.runs loads them (no folder behind it)."""
    alike = {"env_id": task, "task": task, "threshold": 0.05, "n_pooled": n, "hil_steps": 200,
             "scratch_steps": 200, "corr_episodes": 4}  # fmt: skip
    return {**alike, "seed": seed, "prior_successes": k_prior, "prior_eval_metric": 0.1,
            "scratch_final_successes": k_scratch, "scratch_steps_to_threshold": None,
            "hil_final_successes": k_hil, "hil_steps_to_threshold": 100 * seed or None,
            "run_dir": f"/nonexistent/{task}/seed{seed}"}  # fmt: skip


DIAL = [_run("pusher_dial", s, *k) for s, k in enumerate([(11, 2, 11), (7, 3, 12), (15, 4, 15)])]
SLOT = [_run("pusher_slot", s, *k) for s, k in enumerate([(13, 1, 33), (18, 3, 20), (23, 0, 63)])]


def _saved(tmp_path, runs, name="dial.json", provenance="commit abc1234, a test machine"):
    doc = json.loads(suite_table.to_json({**suite_table.build_suite(runs), "unfinished": []}))
    doc["provenance"] = provenance
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def _without_source(suite: dict) -> dict:
    where = {"source", "measured_on"}
    rows = [{k: v for k, v in r.items() if k not in where} for r in suite["tasks"]]
    return {**suite, "provenance": None, "tasks": rows}


def test_a_saved_report_and_runs_give_the_score_of_all_the_runs_together(tmp_path):
    whole = suite_table.build_suite(DIAL + SLOT)
    saved = suite_table.load_saved(_saved(tmp_path, DIAL))
    merged = suite_table.build_suite(SLOT, saved=saved)
    assert _without_source(merged) == _without_source(
        whole
    )  # table, per-seed scores, aggregate and run count
    assert merged["runs"] == 6 and merged["aggregate"]["hil"]["tasks"] == 2
    assert [r["task"] for r in merged["tasks"]] == ["pusher_dial", "pusher_slot"]  # suite order
    text = suite_table.to_text(merged)
    assert "pusher_dial: " + str(tmp_path / "dial.json") + " (commit abc1234, a test machine)" in (
        text
    )
    assert "pusher_slot: the run folders given" in text
    assert "sources:" not in suite_table.to_text(whole)  # runs alone: nothing to say


def test_a_saved_report_is_renormalised_by_the_tasks_reference_as_it_stands(tmp_path):
    path = _saved(tmp_path, DIAL)
    doc = json.loads(path.read_text())
    doc["tasks"][0]["arms"]["hil"]["per_seed_score"] = [9.0, 9.0, 9.0]  # stale or edited
    path.write_text(json.dumps(doc))
    row = suite_table.build_suite([], saved=suite_table.load_saved(path))["tasks"][0]
    assert row["arms"]["hil"]["per_seed_score"] == pytest.approx(
        suite_table.build_suite(DIAL)["tasks"][0]["arms"]["hil"]["per_seed_score"]
    )


def test_a_task_in_two_sources_is_refused(tmp_path):
    saved = suite_table.load_saved(_saved(tmp_path, DIAL))
    with pytest.raises(ValueError, match="pusher_dial is in more than one source"):
        suite_table.build_suite(DIAL, saved=saved)


@pytest.mark.parametrize(
    "text",
    [
        "not json",
        '{"a": 1}',
        '{"tasks": []}',
        '{"tasks": [{"task": "pusher_dial", "seeds": [0], "arms": {"hil": {"successes": 1, '
        '"n": 100, "seeds": [0], "per_seed_success": [1.5]}}}]}',
        '{"tasks": [{"task": "pusher_dial", "seeds": [0], "arms": {"hil": {"successes": 1, '
        '"n": 100, "seeds": [0, 1], "per_seed_success": [0.1]}}}]}',
    ],
)
def test_a_file_that_is_not_a_suite_report_is_one_line_and_writes_nothing(tmp_path, text):
    bad = tmp_path / "bad.json"
    bad.write_text(text)
    p = subprocess.run([*HILSERL, "report", str(bad), "--out", str(tmp_path / "rep")],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert p.stderr.strip().splitlines() == [p.stderr.strip()] and str(bad) in p.stderr
    assert not (tmp_path / "rep").exists()


def test_report_on_saved_reports_writes_the_merged_table_and_figure(tmp_path):
    dial, slot = _saved(tmp_path, DIAL), _saved(tmp_path, SLOT, "slot.json", "elsewhere")
    p = subprocess.run([*HILSERL, "report", str(dial)], capture_output=True, text=True,
                       timeout=300)  # fmt: skip
    assert p.returncode == 2 and "give --out" in p.stderr
    out = tmp_path / "rep"
    p = subprocess.run([*HILSERL, "report", str(dial), str(slot), "--out", str(out)],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert "suite: 2 tasks, 6 runs" in p.stdout and "pusher_slot: " + str(slot) in p.stdout
    got = json.loads((out / "suite.json").read_text())
    assert got["aggregate"] == suite_table.build_suite(DIAL + SLOT)["aggregate"]
    assert (out / "suite.png").stat().st_size > 0 and "Sources" in (out / "suite.md").read_text()
    # the merged report is itself a saved report: it merges again
    again = suite_table.load_saved(out / "suite.json")
    assert [r["source"].split(" (")[0] for r in again] == [str(out / "suite.json")] * 2


def test_the_committed_three_task_report_gives_the_documented_score():
    """docs/results/suite_zen4_e95f13b.json: the figures docs/suite.md quotes for it."""
    saved = suite_table.load_saved(Path(__file__).parents[1] / "docs" / "results" /
                                   "suite_zen4_e95f13b.json")  # fmt: skip
    got = suite_table.build_suite([], saved=saved)
    assert [r["task"] for r in got["tasks"]] == ["pusher_dial", "pusher_precise", "pusher_slot"]
    hil = {r["task"]: (r["arms"]["hil"]["successes"], r["arms"]["hil"]["n"]) for r in got["tasks"]}
    assert hil == {"pusher_dial": (38, 300), "pusher_precise": (52, 300), "pusher_slot": (116, 300)}
    lines = suite_table.aggregate_lines(got)
    assert lines[0].startswith("prior     IQM 0.11 [0.10, 0.13]  mean 0.12 [0.10, 0.14]")
    assert lines[2].startswith("HIL-SERL  IQM 0.16 [0.14, 0.24]  mean 0.22 [0.15, 0.29]")
