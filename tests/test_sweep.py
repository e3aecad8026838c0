"""hilserl sweep: resumable, same numbers on every backend."""

import json
import subprocess
import sys

import pytest


def sweep(out, *args):
    cmd = [sys.executable, "-m", "hilserl.cli", "sweep", "--seeds", "5", "6", "--out", str(out),
           "--smoke", "--quiet", *args]  # fmt: skip
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return p.stdout


def metrics(out):
    ms = {}
    for seed in (5, 6):
        m = json.loads((out / f"seed{seed}" / "metrics.json").read_text())
        m.pop("wall_clock")
        ms[seed] = m
    return ms


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sw") / "local"
    sweep(out, "--workers", "2")
    return out


def test_sweep_writes_runs_and_report(local_sweep):
    assert set(metrics(local_sweep)) == {5, 6}
    for name in ("ledger.txt", "ledger.md", "ledger.csv", "ledger.json", "curves.png"):
        assert (local_sweep / "report" / name).is_file()


def test_sweep_skips_finished_and_redoes_partial_runs(local_sweep, tmp_path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(local_sweep, out)
    (out / "seed6" / "metrics.json").unlink()  # as if interrupted after its last eval
    before = (out / "seed5" / "metrics.json").read_bytes()
    text = sweep(out, "--workers", "1")
    assert "1 already finished, 1 to run" in text
    assert (out / "seed5" / "metrics.json").read_bytes() == before  # finished run untouched
    assert metrics(out) == metrics(local_sweep)  # the redone run reaches the same numbers


def test_ray_backend_gives_the_same_numbers(local_sweep, tmp_path):
    pytest.importorskip("ray")  # the optional extra: pip install -e '.[ray]'
    out = tmp_path / "ray"
    sweep(out, "--backend", "ray")  # ray.init() without an address: a local Ray
    assert metrics(out) == metrics(local_sweep)
