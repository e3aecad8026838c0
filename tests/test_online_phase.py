"""The online phase's options (issue: the online phase on push): AWAC's log-likelihood form, the
entropy-consistent prior, the scratch arm's own setting, per-task presets, ledgers of one arm."""

import dataclasses
import json

import pytest
import torch

from hilserl import cli, tasks
from hilserl.config import SCRATCH_FIELDS, RunConfig
from hilserl.core.checks import parse_overrides
from hilserl.core.system import resolve_precision
from hilserl.experiment.build import awac_config
from hilserl.learners.awac import AWACConfig, awac_actor_loss, log_likelihood, train_prior
from hilserl.learners.nets import Actor, EnsembleCritic
from hilserl.learners.replay import Replay


def gen(seed=0):
    return torch.Generator().manual_seed(seed)


def test_log_likelihood_matches_the_actors_own_for_its_samples():
    actor = Actor(5, 2, (16,), log_std_init=-0.5, gen=gen())
    obs = torch.randn(64, 5, generator=gen(1))
    a, logp, _ = actor(obs, gen(2))
    assert torch.allclose(log_likelihood(actor, obs, a), logp, atol=2e-3)


def _expert_replay(n=512):
    rp = Replay(5, 2, n, 0, seed=0)
    obs = torch.randn(n, 5, generator=gen(3))
    act = torch.tanh(obs[:, :2])  # a deterministic "expert"
    z = torch.zeros(n)
    rp.add_corrections(obs, act, z, obs, z, z)
    return rp, obs, act


def test_loglik_awac_learns_the_log_std_and_mse_does_not():
    rp, obs, act = _expert_replay()
    for loss in ("mse", "loglik"):
        actor = Actor(5, 2, (32,), log_std_init=-1.0, gen=gen())
        critic = EnsembleCritic(5, 2, 2, (32,), gen=gen())
        with torch.no_grad():
            ll0 = float(log_likelihood(actor, obs, act).mean())
            err0 = float((torch.tanh(actor.dist_params(obs)[0]) - act).pow(2).mean())
        train_prior(rp, actor, critic, AWACConfig(steps=150, loss=loss), gen(4))
        with torch.no_grad():
            mean, log_std = actor.dist_params(obs)
            ll = float(log_likelihood(actor, obs, act).mean())
        moved = abs(float(log_std.mean()) + 1.0)
        if loss == "mse":
            assert float((torch.tanh(mean) - act).pow(2).mean()) < 0.7 * err0  # it fits
            assert moved < 0.01  # but its log-std head gets no gradient
        else:
            assert moved > 0.1 and ll > ll0 + 1.0  # the likelihood of the expert's actions rises


def test_awac_loss_is_validated():
    rp, _, _ = _expert_replay(64)
    actor, critic = Actor(5, 2, (8,), gen=gen()), EnsembleCritic(5, 2, 2, (8,), gen=gen())
    with pytest.raises(ValueError, match="loss"):
        train_prior(rp, actor, critic, AWACConfig(steps=1, loss="l2"), gen())
    b = rp.sample_corrections(8)
    assert awac_actor_loss(actor, critic, b, 1.0, 20.0, "loglik")[0].isfinite()


def test_entropy_consistent_prior_uses_the_online_alpha():
    cfg = RunConfig(alpha=0.05).resolved()
    assert awac_config(cfg).alpha == 0.0  # the reference prior: hard Q
    cfg = RunConfig(alpha=0.05, prior_entropy=True).resolved()
    assert awac_config(cfg).alpha == 0.05


def test_scratch_arm_has_its_own_setting():
    cfg = RunConfig(utd=4, symmetric=True, scratch_set=["utd=2", "auto_alpha=true"]).resolved()
    sc = cfg.scratch_config()
    assert sc.log_std_init == 0.0 and cfg.log_std_init == -3.0
    assert sc.utd == 2 and sc.auto_alpha and not cfg.auto_alpha
    assert parse_overrides(["hidden=64,64", "target_subset=none"], RunConfig, SCRATCH_FIELDS) == {
        "hidden": [64, 64],
        "target_subset": None,
    }
    for bad in (["symmetric=true"], ["utd"], ["utd=x"], ["auto_alpha=maybe"], ["lr=nan"]):
        with pytest.raises(ValueError, match="--scratch-set"):
            RunConfig(scratch_set=bad).validate()
    with pytest.raises(ValueError, match="--scratch-set utd"):
        RunConfig(scratch_set=["utd=0"]).validate()


def _parse(*argv):
    """A config as `hilserl run ARGV` resolves it (the CLI and the API share resolved())."""
    from hilserl.cli.commands import _config

    ns = cli.build_parser().parse_args(list(argv))
    return _config(RunConfig, ns).resolved()


def test_push_runs_its_recommended_preset_and_given_flags_win():
    spec = tasks.get("pusher_push")
    assert spec.default_preset == "recommended" and spec.recommended
    cfg = _parse("run", "--env", "hilserl/PusherPush-v0")
    assert cfg.preset == "recommended"
    for f, v in spec.recommended.items():  # --update auto: compiled, or eager where it is bf16
        if f == "update":
            v = "eager" if resolve_precision("auto") == "bf16" else "compiled"
        if f == "precision":  # stored resolved: what the learners run in on this machine
            v = resolve_precision("auto")
        assert getattr(cfg, f) == v, f
    # the same through the Python API: a plain RunConfig resolves to the same run
    api = RunConfig(env_id="hilserl/PusherPush-v0").resolved()
    assert dataclasses.asdict(api) == dataclasses.asdict(cfg)
    # a flag given on the command line (or a field given in Python) wins over the preset's
    assert _parse("run", "--env", "pusher_push", "--utd", "1").utd == 1
    assert _parse("run", "--env", "pusher_push", "--no-interventions").interventions is False
    assert RunConfig(env_id="pusher_push", utd=1).resolved().utd == 1
    # reference: the reference values, whatever the task recommends
    ref = _parse("run", "--env", "pusher_push", "--preset", "reference")
    assert ref.preset == "reference" and ref.utd == 1 and ref.gamma == 0.99
    # reach keeps reproducing the reference chapter by default
    assert _parse("run").preset == "reference" and _parse("run").utd == 1


@pytest.fixture
def fp32_cpu(monkeypatch):
    """A CPU without native bf16, where the preset's ``--precision auto`` is float32."""
    from hilserl.core import system

    monkeypatch.setattr(system, "bf16_native", lambda device="cpu": False)


def test_the_push_preset_is_bf16_eager_where_bf16_is_native(monkeypatch):
    from hilserl.core import system

    monkeypatch.setattr(system, "bf16_native", lambda device="cpu": True)
    cfg = RunConfig(env_id="pusher_push").resolved()
    assert (cfg.utd, cfg.precision, cfg.update) == (10, "bf16", "eager")
    cfg.validate()
    assert RunConfig(env_id="pusher_push", precision="fp32").resolved().update == "compiled"
    with pytest.raises(ValueError, match="auto is bf16 on this hardware"):  # given: checked
        RunConfig(env_id="pusher_push", update="compiled").resolved().validate()
    assert RunConfig(env_id="pusher_push", update="auto").resolved().update == "eager"
    monkeypatch.setattr(system, "bf16_native", lambda device="cpu": False)
    assert RunConfig(env_id="pusher_push").resolved().update == "compiled"


def test_precision_auto_is_stored_resolved_and_a_resume_elsewhere_is_refused(monkeypatch):
    """config.json holds what the learners ran in: resuming a bf16 run on a CPU where auto is
    float32 is a changed setting, not a silent switch half-way. A config written unresolved
    ("auto") reads as it resolves on the machine that reads it."""
    from hilserl.core import system
    from hilserl.experiment.snapshot import config_diff, fingerprint

    monkeypatch.setattr(system, "bf16_native", lambda device="cpu": True)
    here = RunConfig(env_id="pusher_push").resolved()
    stored = dataclasses.asdict(here)
    assert stored["precision"] == "bf16" and config_diff(stored, here) == []
    assert config_diff(stored | {"precision": "auto"}, here) == []
    monkeypatch.setattr(system, "bf16_native", lambda device="cpu": False)
    there = RunConfig(env_id="pusher_push").resolved()
    assert there.precision == "fp32" and "precision" in config_diff(stored, there)
    assert "precision" in config_diff(stored | {"precision": "auto"}, dataclasses.replace(
        there, precision="bf16"))  # fmt: skip
    assert fingerprint(here) != fingerprint(there)


def test_the_push_preset_is_ten_critic_steps_on_the_compiled_update_and_gives_way(fp32_cpu):
    """Dense push alone: the sparse push and the contact tasks keep UTD 2 (measured there)."""
    cfg = RunConfig(env_id="pusher_push").resolved()
    assert (cfg.utd, cfg.update, cfg.precision) == (10, "compiled", "fp32")
    assert cfg.scratch_config().utd == 10  # scratch shares the critic's update budget
    for other in ("pusher_push_sparse", "pusher_dial", "pusher_slot", "pusher_track"):
        c = RunConfig(env_id=other).resolved()
        assert (c.utd, c.update, c.precision) == (2, "eager", "fp32"), other
    # the compiled update gives way, and only a preset's: under --smoke, and to flags it lacks
    assert RunConfig(env_id="pusher_push", smoke=True).resolved().update == "eager"
    for flags in ({"residual": True}, {"ibrl": True}, {"chunk": 5}, {"activation": "tanh"},
                  {"actor_objective": "awac"}, {"precision": "bf16"}):  # fmt: skip
        c = RunConfig(env_id="pusher_push", **flags).resolved()
        assert (c.utd, c.update) == (10, "eager"), flags
        c.validate()
    assert RunConfig(env_id="pusher_push", smoke=True, update="compiled").resolved().update == (
        "compiled"
    )
    with pytest.raises(ValueError, match="--update eager"):  # given, it is checked, not changed
        RunConfig(env_id="pusher_push", residual=True, update="compiled").validate()
    # the UTD-2 setting the docs' earlier push figures were measured with, flag for flag
    old = RunConfig(env_id="pusher_push", utd=2, update="eager").resolved()
    assert (old.utd, old.update, old.gamma, old.symmetric) == (2, "eager", 0.97, True)


def test_the_preset_flags_reproduce_the_preset():
    """The docs' `hilserl run --env push ...flags` line gives the preset exactly."""
    from hilserl.config.presets import preset_flags

    spec = tasks.get("pusher_push")
    given = _parse("run", "--env", "pusher_push", "--preset", "reference", *preset_flags(spec))
    assert dataclasses.asdict(given) | {"preset": ""} == dataclasses.asdict(
        _parse("run", "--env", "pusher_push")
    ) | {"preset": ""}


def test_a_preset_may_set_only_learner_fields():
    spec = tasks.get("pusher_push").with_(recommended={"seed": 3})
    with pytest.raises(ValueError, match="cannot set"):
        RunConfig(env_id="pusher_push").resolved(spec)


def test_bad_preset_is_one_line(hilserl_cmd, tmp_path):
    import subprocess

    p = subprocess.run(
        [*hilserl_cmd, "run", "--preset", "fast", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and "--preset" in p.stderr and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_ledger_of_runs_with_one_arm(tmp_path):
    """An ablation that ran HIL-SERL only (--arms hil) has a ledger without invented rows."""
    from eval.ledger import build_ledger, to_terminal

    curve = {"steps": [0, 100, 200], "metric": [0.1, 0.08, 0.06], "success_rate": [0.2, 0.3, 0.5],
             "interventions": [0, 10, 15]}  # fmt: skip
    run = {"seed": 0, "env_id": "hilserl/PusherPush-v0", "threshold": 0.05,
           "success_radius": 0.05, "n_pooled": 30, "hil_steps": 200, "scratch_steps": 200,
           "corr_episodes": 60, "prior_eval_metric": 0.1, "prior_test_metric": 0.1,
           "prior_successes": 6, "curves": {"hil": curve}, "eval_interval": 100,
           "hil_steps_to_threshold": None, "hil_best_metric": 0.06, "hil_best_step": 200,
           "hil_final_metric": 0.06, "hil_successes": 15, "hil_final_successes": 15,
           "arm_settings": {"hil": "UTD 4, interventions"}}  # fmt: skip
    ledger = build_ledger([run])
    g = ledger["groups"][0]
    assert {r["arm"] for r in g["rows"]} == {"prior", "hil"} and g["diffs"] == []
    (vp,) = g["vs_prior"]
    assert vp["diff"] == pytest.approx(0.3) and vp["excludes_zero"]
    assert vp["worst_later_eval"] == 0.5 and vp["prior_eval"] == 0.2  # only evals after 100
    text = to_terminal(ledger)
    assert "HIL-SERL: UTD 4, interventions" in text and "scratch" not in text
    json.dumps(ledger)


def test_runs_of_one_task_pool_whatever_the_spelling_of_its_id():
    from eval.runs import check_comparable

    base = {"threshold": 0.05, "success_radius": 0.05, "n_pooled": 30, "hil_steps": 10,
            "scratch_steps": 10, "corr_episodes": 60, "task": "pusher_push"}  # fmt: skip
    a = base | {"seed": 0, "env_id": "pusher_push"}
    b = base | {"seed": 1, "env_id": "hilserl/PusherPush-v0"}
    check_comparable([a, b])
    c = base | {"seed": 2, "env_id": "pusher_push_sparse", "task": "pusher_push_sparse"}
    with pytest.raises(ValueError, match="env_id"):
        check_comparable([a, c])


def test_intervention_rate_falls_is_read_from_the_curve():
    from eval.ablation import _iv_rates

    run = {"curves": {"hil": {"steps": [0, 100, 200, 300], "interventions": [0, 40, 60, 70]}}}
    assert _iv_rates(run) == (0.4, 0.1)
    assert _iv_rates({"curves": {"hil": {"steps": [0, 100], "interventions": [0, 0]}}}) is None


def test_a_run_folder_from_before_the_config_groups_keeps_its_fingerprint():
    """config.json written before the config was grouped (flat, with --minari-root and
    --intervene-min-dist): it loads, and hashes to the fingerprint its state files carry (the
    value below is what the code of that time computed), so it still resumes and counts as
    finished."""
    from pathlib import Path

    from hilserl.experiment.snapshot import config_diff, config_from_json, fingerprint

    old = json.loads((Path(__file__).parent / "data" / "config_before_groups.json").read_text())
    cfg = config_from_json(old)
    assert cfg.intervene_min_metric == old["intervene_min_dist"]
    assert fingerprint(cfg.resolved()) == "0e889eac479adc92"
    assert config_diff(old, cfg.resolved()) == []


def test_a_run_folder_of_metrics_schema_1_still_reports(tmp_path):
    """metrics.json written before 'dist' became 'metric' (schema 1) loads as schema 2, and
    `hilserl report` builds its ledger."""
    import shutil
    from pathlib import Path

    from eval.runs import load_run
    from hilserl.cli.report import write_report

    run = tmp_path / "seed0"
    shutil.copytree(Path(__file__).parent / "data" / "run_schema1", run)
    m = load_run(run)
    assert m["schema"] == 2 and "hil_best_metric" in m and "metric" in m["curves"]["hil"]
    assert m["hil_best_metric"] == json.loads((run / "metrics.json").read_text())["hil_best_dist"]
    paths = write_report([run], tmp_path / "report")
    assert "HIL-SERL" in paths["txt"].read_text()


def test_success_counts_are_out_of_the_test_episodes_when_validation_differs(tmp_path):
    """Push validates on 50 episodes and tests on 100: every count and interval is out of the
    test set (n_pooled), the validation size is its own key, and the ledger builds."""
    from hilserl.api import run
    from hilserl.cli.report import write_report

    m = run("pusher_reach", tmp_path / "r", corr_episodes=4, prior_steps=200, hil_steps=200,
            scratch_steps=200, eval_interval=100, eval_episodes=5, test_episodes=12,
            learning_starts=50, batch_size=64, quiet=True, parallel_arms=False)  # fmt: skip
    assert (m["n_pooled"], m["n_validation"]) == (12, 5)
    assert 0 <= m["prior_successes"] <= 12
    text = write_report([tmp_path / "r"], tmp_path / "rep")["txt"].read_text()
    assert "/12 " in text and "/5 " not in text


def test_save_at_keeps_what_a_run_of_that_budget_ends_with(tmp_path):
    """--save-at: the step-200 actors of a 400-step run are, tensor for tensor, the final and
    best actors of a 200-step run (nothing in training depends on the total budget)."""
    from hilserl.api import run

    # the eager update: compiling push's preset would cost more than this short run trains
    kw = dict(corr_episodes=4, prior_steps=200, eval_interval=100, eval_episodes=5,
              learning_starts=50, batch_size=64, quiet=True, parallel_arms=False,
              test_episodes=5, update="eager")  # fmt: skip
    run("pusher_push", tmp_path / "long", hil_steps=400, scratch_steps=400, save_at=[200], **kw)
    run("pusher_push", tmp_path / "short", hil_steps=200, scratch_steps=200, **kw)
    for arm in ("hil", "scratch"):
        for which, name in (("final", f"{arm}_final_actor.pt"), ("best", f"{arm}_actor.pt")):
            a = torch.load(tmp_path / "long" / "budget" / f"{arm}_step200_{which}.pt")
            b = torch.load(tmp_path / "short" / name)
            assert a["online_step"] == b["online_step"]
            assert all(torch.equal(a["state_dict"][k], b["state_dict"][k]) for k in a["state_dict"])
