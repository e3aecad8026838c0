"""The CLI as a user runs it: subprocess smoke runs with tiny budgets and bad input."""

import json
import subprocess

import pytest
import torch

from eval.ledger import build_ledger, to_terminal
from eval.runs import load_run
from hilserl.core.io import safe_torch_load
from hilserl.core.provenance import describe

METRIC_KEYS = {
    "threshold", "corr_episodes", "prior_eval_metric", "prior_success_rate",
    "hil_steps_to_threshold", "scratch_steps_to_threshold", "hil_best_metric",
    "scratch_best_metric",
    "hil_success_rate", "scratch_success_rate", "diff_ci_lo", "diff_ci_hi", "gap_significant",
    "curves", "n_pooled", "seed", "wall_clock", "hil_final_metric", "hil_final_success_rate",
    "scratch_final_metric", "scratch_final_success_rate",
}  # fmt: skip


def cli(cmd, *args, check=True, timeout=300):
    p = subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"exit {p.returncode}\nstdout:\n{p.stdout}\nstderr:\n{p.stderr}")
    return p


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    import sys

    out = tmp_path_factory.mktemp("smoke") / "run"
    p = cli([sys.executable, "-m", "hilserl.cli"], "run", "--smoke", "--seed", 0, "--out", out)
    return out, p


def test_baseline_smoke(hilserl_cmd):
    p = cli(hilserl_cmd, "baseline", "--policy", "expert", "--episodes", 10, "--json")
    res = json.loads(p.stdout)
    assert res["episodes"] == 10 and res["mean_final_distance"] < 0.01
    assert res["success_rate"] == 1.0
    text = cli(hilserl_cmd, "baseline", "--policy", "random", "--episodes", 20).stdout
    assert "mean final distance" in text and "success rate" in text


def test_run_smoke_artefacts(smoke_run):
    out, p = smoke_run
    for name in (
        "config.json",
        "metrics.json",
        "hil_actor.pt",
        "scratch_actor.pt",
        "prior_actor.pt",
        "curve.png",
        "corrections.pt",
    ):
        assert (out / name).is_file(), name
    m = json.loads((out / "metrics.json").read_text())
    assert set(m) >= METRIC_KEYS
    assert m["curves"]["hil"]["steps"][0] == 0 and m["curves"]["hil"]["steps"][-1] == 200
    assert m["curves"]["hil"]["metric"][0] == pytest.approx(m["prior_eval_metric"])
    assert 0 <= m["hil_success_rate"] <= 1 and m["diff_ci_lo"] <= m["diff_ci_hi"]
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["smoke"] is True and cfg["seed"] == 0
    ck = safe_torch_load(out / "hil_actor.pt")
    assert ck["format"] == "hilserl-actor-v1" and "state_dict" in ck
    assert (out / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    corr = torch.load(out / "corrections.pt", weights_only=True)
    assert corr["obs"].shape == (4 * 50, 10) and corr["action"].shape == (200, 2)
    assert "headline" in p.stdout and "ablation" in p.stdout and "corrections:" in p.stdout
    # the online learner's diagnostics are kept, per arm, at every eval after learning starts
    for arm in ("hil", "scratch"):
        d = m["diagnostics"][arm]
        keys = {"critic_loss", "q_mean", "actor_loss", "entropy", "alpha", "bc_weight"}
        assert d["steps"] and set(d) >= keys | {"steps"}
        assert all(len(d[k]) == len(d["steps"]) for k in keys)
    assert (out / "diagnostics.png").read_bytes()[:4] == b"\x89PNG"
    assert m["preset"] == "reference" and cfg["preset"] == "reference"
    assert "log-std init -3" in m["arm_settings"]["hil"]
    assert "log-std init 0" in m["arm_settings"]["scratch"]  # SAC's usual, not the primed arm's
    # where it was measured: the kernels torch ran (numbers differ across them) and the versions
    where = m["provenance"]
    assert where["isa"] == torch.backends.cpu.get_cpu_capability()
    assert where["torch"] == torch.__version__ and where["cpu"]
    assert f"measured on: {describe(where)}\n" in to_terminal(build_ledger([load_run(out)]))


def test_same_seed_identical_metrics(smoke_run, tmp_path, hilserl_cmd):
    """Bit-reproducible, and the scratch arm gives the same numbers whether it runs in its own
    process beside the prior and HIL-SERL or after them (a smoke run's default)."""
    out, _ = smoke_run
    cli(
        hilserl_cmd,
        "run",
        "--smoke",
        "--seed",
        0,
        "--out",
        tmp_path / "again",
        "--quiet",
        "--parallel-arms",
    )
    a = json.loads((out / "metrics.json").read_text())
    b = json.loads((tmp_path / "again" / "metrics.json").read_text())
    a.pop("wall_clock"), b.pop("wall_clock")
    assert a == b
    cli(hilserl_cmd, "run", "--smoke", "--seed", 1, "--out", tmp_path / "other", "--quiet")
    c = json.loads((tmp_path / "other" / "metrics.json").read_text())
    assert c["curves"] != a["curves"]  # and a different seed is a different run


def test_finished_run_is_not_overwritten(smoke_run, hilserl_cmd):
    out, _ = smoke_run
    before = (out / "metrics.json").read_bytes()
    p = cli(hilserl_cmd, "run", "--smoke", "--out", out, check=False)
    assert p.returncode == 2 and "--force" in p.stderr and "Traceback" not in p.stderr
    assert (out / "metrics.json").read_bytes() == before


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "--hil-steps", "0"], "--hil-steps"),
        (["run", "--prior-steps", "-5"], "--prior-steps"),
        (["run", "--threshold", "0"], "--threshold"),
        (["run", "--threshold", "nan"], "threshold"),
        (["run", "--corr-episodes", "0"], "--corr-episodes"),
        (["run", "--eval-interval", "99999"], "eval-interval"),
        (["run", "--env-id", "NoSuchEnv-v9"], "NoSuchEnv"),
        (["run", "--eval-seed-start", "1000000"], "overlap"),
        (["run", "--seed", "abc"], "invalid int"),
        (["run", "--precision", "fp16"], "--precision"),
        (["baseline", "--policy", "teleop"], "--policy"),
        (["render", "--policy", "hil", "--run", "/no/such/run", "--out", "x.mp4"], "not found"),
        (["render", "--policy", "dance", "--out", "x.mp4"], "unknown policy"),
        (["report", "/no/such/dir"], "not a directory"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_one_line_nonzero_no_traceback(hilserl_cmd, tmp_path, args, needle):
    extra = ["--out", str(tmp_path / "o"), "--quiet"] if args[0] == "run" else []
    p = cli(hilserl_cmd, *args, *extra, check=False, timeout=120)
    assert p.returncode != 0
    assert "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert needle in lines[0]


def test_progress_never_pollutes_piped_output(smoke_run, hilserl_cmd):
    _, p = smoke_run  # stdout and stderr were pipes: no progress bars, clean text
    assert "\r" not in p.stdout and "\r" not in p.stderr and "it/s" not in p.stderr
    q = cli(hilserl_cmd, "baseline", "--policy", "random", "--episodes", 5, "--json")
    assert json.loads(q.stdout)["episodes"] == 5 and q.stderr == ""


CHECK_BEFORE_TORCH = """
import sys
from hilserl.cli import main
code = main(sys.argv[1:])
heavy = sorted(m for m in ("torch", "scipy.stats", "torch._inductor") if m in sys.modules)
print("exit", code, "loaded", ",".join(heavy) or "-")
"""


@pytest.mark.parametrize("args", [
    ["run", "--hil-steps", "-1"],
    ["run", "--env", "NoSuchEnv"],
    ["run", "--residual", "--update", "compiled"],
    ["run", "--ibrl", "--update", "compiled"],
    ["run", "--ibrl", "--residual"],
    ["run", "--chunk", "3", "--n-step", "2"],
    ["run", "--chunk", "3", "--update", "compiled"],
    ["run", "--chunk", "0"],
    ["run", "--residual", "--arms", "scratch"],
    ["sweep", "--seeds", "0", "--out", "{tmp}/sw", "--hil-steps", "-1"],
    ["suite", "--tasks", "nosuch", "--out", "{tmp}/su"],
    ["report", "{tmp}/missing"],
    ["tasks", "--tag", "nosuch"],
    ["baseline", "--policy", "nosuch"],
    ["baseline", "--episodes", "0"],
    ["grade", "--policy", "expert", "--episodes", "0"],
    ["render", "--out", "{tmp}/v.avi"],
    ["render", "--size", "1", "--out", "{tmp}/v.mp4"],
])  # fmt: skip
def test_bad_flags_are_refused_before_torch_is_imported(tmp_path, args):
    """A typo costs a second, not torch's import (several seconds on a slow core): the flags are
    checked, and the one-line error given, before torch, scipy.stats or Inductor load."""
    import sys

    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    p = subprocess.run([sys.executable, "-c", CHECK_BEFORE_TORCH, *argv], capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    assert p.stdout.strip() == "exit 2 loaded -", (p.stdout, p.stderr)
    assert p.stderr.count("\n") == 1 and "error:" in p.stderr
