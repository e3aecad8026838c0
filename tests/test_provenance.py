"""Every run records where it was measured (the commit, the CPU, torch's kernel set), and the
suite report quotes it: figures compare only between runs on alike kernels."""

import shutil
import subprocess
from pathlib import Path

import pytest
import torch

from eval import suite as suite_table
from hilserl.core.provenance import ROOT, describe, provenance

ZEN3 = {"commit": "7dd2f403140d1483028d9d27a6cebac46d019e2a", "dirty": False, "hilserl": "0.3.0",
        "cpu": "AMD EPYC (family 25, model 1)", "isa": "AVX2", "torch": "2.13.0+cpu"}  # fmt: skip
ZEN4 = {**ZEN3, "commit": "e95f13b0000000000000000000000000000000aa", "isa": "AVX512",
        "cpu": "AMD EPYC 9R14 (family 25, model 17)", "dirty": True}  # fmt: skip


@pytest.mark.skipif(
    shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout"
)
def test_the_commit_is_the_checkouts_head():
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()  # fmt: skip
    p = provenance()
    assert p["commit"] == head and isinstance(p["dirty"], bool)
    assert p["isa"] == torch.backends.cpu.get_cpu_capability() and p["cpu"]


def test_outside_a_checkout_there_is_no_commit(tmp_path: Path):
    p = provenance(root=tmp_path)
    assert p["commit"] is None and p["dirty"] is None
    assert describe(p).startswith(f"hilserl {p['hilserl']} (no commit), ")


def test_describe_names_commit_cpu_and_kernels():
    assert describe(ZEN3) == "commit 7dd2f40, AMD EPYC (family 25, model 1), AVX2, torch 2.13.0+cpu"
    assert describe(ZEN4).startswith("commit e95f13b+dirty, AMD EPYC 9R14")
    assert describe(None) is None and describe("a string") is None


def _run(task: str, seed: int, where: dict | None) -> dict:
    run = {"env_id": task, "task": task, "threshold": 0.05, "n_pooled": 100, "hil_steps": 200,
           "scratch_steps": 200, "corr_episodes": 4, "seed": seed, "prior_successes": 10,
           "prior_eval_metric": 0.1, "scratch_final_successes": 2,
           "scratch_steps_to_threshold": None, "hil_final_successes": 20 + seed,
           "hil_steps_to_threshold": None,
           "run_dir": f"/nonexistent/{task}/seed{seed}"}  # fmt: skip
    return run if where is None else {**run, "provenance": where}


def test_the_suite_report_says_where_each_task_was_measured(tmp_path: Path):
    runs = [_run("pusher_dial", 0, ZEN4), _run("pusher_dial", 1, ZEN4),
            _run("pusher_slot", 0, ZEN3), _run("pusher_slot", 1, None)]  # fmt: skip
    suite = suite_table.build_suite(runs)
    rows = {r["task"]: r["measured_on"] for r in suite["tasks"]}
    assert rows["pusher_dial"] == describe(ZEN4)
    assert rows["pusher_slot"] == f"{describe(ZEN3)}; 1 run that recorded none"
    assert suite["provenance"] == "; ".join(sorted(rows.values()))
    text = suite_table.to_text(suite)
    assert f"pusher_dial: the run folders given ({describe(ZEN4)})" in text
    # saved and merged again, each row keeps its own record, not the file's whole line
    path = tmp_path / "parts.json"
    path.write_text(suite_table.to_json({**suite, "unfinished": []}))
    saved = suite_table.load_saved(path)
    assert [r["source"] for r in saved] == [f"{path} ({rows[r['task']]})" for r in saved]
    merged = suite_table.build_suite([], saved=saved)
    assert merged["provenance"] == suite["provenance"]


def test_runs_that_recorded_nothing_say_nothing():
    suite = suite_table.build_suite([_run("pusher_dial", 0, None)])
    assert suite["tasks"][0]["measured_on"] is None and suite["provenance"] is None
    assert "sources:" not in suite_table.to_text(suite)
