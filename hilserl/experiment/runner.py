"""``run(RunConfig)``: one seed's experiment as a sequence of phases -- corrections, baselines,
AWAC prior, the two online arms (scratch possibly in a second process from the start), test-set
evaluation of every policy, metrics and artefacts."""

from __future__ import annotations

import copy
import dataclasses
import multiprocessing as mp
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import TimeoutError as FuturesTimeout
from pathlib import Path

import numpy as np
import torch

from hilserl.config import ARMS, RunConfig
from hilserl.core.envguard import guarded
from hilserl.core.errors import Interrupted
from hilserl.core.evaluate import EvalResult, Evaluator
from hilserl.core.io import atomic_torch_save, atomic_write_json, check_finite, safe_torch_load
from hilserl.core.policies import RandomPolicy, TorchPolicy, actor_checkpoint
from hilserl.core.provenance import provenance
from hilserl.core.seeding import seed_sets, stream_seed
from hilserl.core.system import bf16_native, picklable, resolve_precision, tune_malloc, worker_init
from hilserl.experiment.arms import KINDS, arm_config, make_arm
from hilserl.experiment.build import Dims, actor_shell, build_prior, check_memory, make_nets
from hilserl.experiment.corrections import check_corrections, corrections_for
from hilserl.experiment.extend import prepare as prepare_extend
from hilserl.experiment.hooks import Hooks
from hilserl.experiment.inputs import check_inputs
from hilserl.experiment.metrics import build_metrics, eval_dict
from hilserl.experiment.online import train_arm
from hilserl.experiment.snapshot import (
    CONFIG,
    METRICS,
    check_fingerprint,
    clear_for_force,
    damaged,
    fingerprint,
    locked,
    preflight,
)
from hilserl.experiment.tracking import ArmResult
from hilserl.tasks import TaskSpec

NETS = ("actor", "critic", "critic_target")  # the prior's state: its networks


def say(msg: str) -> None:
    """Print a progress line; a closed pipe (``| head``) stops the printing, not the run."""
    try:
        print(msg, flush=True)
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def run(config: RunConfig, task: TaskSpec | None = None, episode_bound: int | None = None) -> dict:
    """Run (or resume) one seed's experiment and write its artefacts. Returns metrics.

    ``task`` overrides ``config.env_id``'s lookup: a ``TaskSpec`` built in Python (third-party
    envs, see ``hilserl.api``; their envs are checked, ``hilserl.core.envguard``)."""
    spec = task if task is not None else config.task()
    # classifier: evaluated on the sparse env
    spec = guarded(spec.with_reward(config.reward), episode_bound)
    cfg = config.resolved(spec)
    cfg.validate()
    dims = Dims.of(spec)
    check_memory(cfg, dims)
    check_inputs(config, cfg, spec, dims, seed_sets(cfg))  # before anything is written
    out = Path(cfg.out)
    with locked(out):
        if cfg.extend:  # the folder made the longer run as it stood at the old one's end
            cfg = prepare_extend(cfg, out)
        preflight(cfg, out)
        if cfg.force and not cfg.resume:
            clear_for_force(out)
        return _locked_run(cfg, spec, dims, out)


def _locked_run(cfg: RunConfig, spec: TaskSpec, dims: Dims, out: Path) -> dict:
    state = out / "state"
    state.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / CONFIG, dataclasses.asdict(cfg))

    tune_malloc()
    torch.set_num_threads(cfg.torch_threads)
    torch.manual_seed(stream_seed(cfg.seed, "global"))  # nothing should draw from it
    if cfg.precision == "bf16" and not bf16_native(cfg.device):
        say("note: --precision bf16 on hardware without native bf16 (no AMX or AVX-512 BF16): "
            "emulated, slower than fp32; --precision auto picks fp32 here")  # fmt: skip
    hooks = Hooks(cfg, out)
    # the invocation that finishes the run times it (phases overlap with --parallel-arms)
    hooks.t_start = time.perf_counter()
    restore_signals = hooks.install_signals()
    wall: dict[str, float] = {}
    try:
        metrics = _run(cfg, spec, dims, out, state, hooks, wall)
    except (Interrupted, KeyboardInterrupt):
        hooks.stop_children()
        kept = sorted(p.name for p in out.iterdir() if p.is_file() and p.name[0] != ".")
        raise Interrupted(
            f"interrupted; kept {', '.join(kept) or 'nothing'} and state in {state}; "
            f"continue with: hilserl run --out {out} --resume (same flags)"
        ) from None
    finally:
        hooks.stop_children(interrupted=sys.exc_info()[0] is not None)
        restore_signals()
        if hooks.rec is not None:
            hooks.rec.close()
    return metrics


def scratch_arm(cfg: RunConfig, spec: TaskSpec, dims: Dims, hooks: Hooks, val, reward=None):
    """The from-scratch arm: fresh networks, empty replay, random warm-up. Needs neither the
    corrections nor the prior, so it can run beside them, in its own setting."""
    return train_arm(make_arm("scratch", cfg, spec, dims, reward=reward), val, hooks)


def _scratch_worker(cfg_dict: dict, spec: TaskSpec) -> ArmResult:
    """Child-process entry of ``--parallel-arms``: same config, same streams, same numbers."""
    cfg = RunConfig(**cfg_dict)
    tune_malloc()
    torch.set_num_threads(cfg.torch_threads)
    hooks = Hooks(dataclasses.replace(cfg, quiet=True, rerun=False), Path(cfg.out))
    restore_signals = hooks.install_signals()
    try:
        val = Evaluator(spec, seed_sets(cfg)["validation"], cfg.success_radius,
                        stop=hooks.check_interrupt)  # fmt: skip
        return scratch_arm(cfg, spec, Dims.of(spec), hooks, val)
    finally:  # an idle worker must die of the SIGTERM that stops its pool
        restore_signals()


def _wait(job, hooks: Hooks):
    """The scratch arm's result, while still answering SIGINT/SIGTERM."""
    while True:
        try:
            return job.result(timeout=0.2)
        except FuturesTimeout:
            hooks.check_interrupt()


def _prior(cfg, dims, corr, out: Path, state: Path, hooks: Hooks, wall: dict):
    """The AWAC prior, trained or (on --resume) loaded from its saved state."""
    t = time.perf_counter()
    prior_path = state / "prior.pt"
    if cfg.resume and prior_path.is_file():
        actor, critic = make_nets(cfg, dims, "prior/init")
        snap = check_finite(safe_torch_load(prior_path), prior_path, NETS)
        check_fingerprint(snap, cfg, prior_path)
        with damaged(prior_path):
            actor.load_state_dict(snap["actor"])
            critic.load_state_dict(snap["critic"])
            critic_target = copy.deepcopy(critic)
            critic_target.load_state_dict(snap["critic_target"])
            wall["prior"] = float(snap["wall"])
            return actor, critic, critic_target, snap["history"]
    bar = hooks.progress("prior", cfg.prior_steps)

    def on_step(step: int, info: dict) -> None:
        hooks.check_interrupt()
        hooks.on_prior(step, info)
        bar.update(step - bar.n)

    actor, critic, critic_target, hist = build_prior(cfg, dims, corr, on_step)
    bar.close()
    wall["prior"] = time.perf_counter() - t
    nets = {"actor": actor, "critic": critic, "critic_target": critic_target}
    snap = {k: v.state_dict() for k, v in nets.items()} | {"history": hist, "wall": wall["prior"]}
    snap["fingerprint"] = fingerprint(cfg)
    atomic_torch_save(prior_path, snap)
    return actor, critic, critic_target, hist


def _run(cfg, spec: TaskSpec, dims: Dims, out: Path, state: Path, hooks: Hooks, wall) -> dict:
    seeds = seed_sets(cfg)
    scratch_job = _start_scratch(cfg, spec, hooks)
    corr = _corrections(cfg, spec, seeds, out, wall, hooks.check_interrupt)
    val = Evaluator(spec, seeds["validation"], cfg.success_radius, stop=hooks.check_interrupt)
    test = Evaluator(spec, seeds["test"], cfg.success_radius, stop=hooks.check_interrupt)
    t = time.perf_counter()
    random_val = val(RandomPolicy(dims.act_dim, stream_seed(cfg.seed, "random-eval")))
    expert_val = val(spec.make_expert())
    wall["eval_baselines"] = time.perf_counter() - t

    # -- AWAC prior (classifier mode: on corrections the first classifier relabelled)
    stage, learner_corr = None, corr
    if cfg.reward in ("classifier", "oracle"):
        from hilserl.experiment.classifier_stage import ClassifierStage, summary_line

        stage = ClassifierStage(cfg, spec, dims, seeds, out, stop=hooks.check_interrupt)
        learner_corr = stage.first(corr)
    *prior, prior_hist = _prior(cfg, dims, learner_corr, out, state, hooks, wall)
    atomic_torch_save(out / "prior_actor.pt", actor_checkpoint(prior[0], cfg))
    if stage is not None:  # the classifier the online phase uses: + the prior's rollouts
        learner_corr = stage.second(corr, TorchPolicy(prior[0]))
        wall["classifier"] = stage.wall
        say(summary_line(stage.info))
    prior_val, prior_test = val(TorchPolicy(prior[0])), test(TorchPolicy(prior[0]))
    say(
        f"prior: eval {prior_val.mean_metric:.4f}, test success {prior_test.successes}/"
        f"{prior_test.n} (AWAC, {cfg.prior_steps} steps, {wall['prior']:.1f} s)"
    )

    # -- the online arms, one loop (train_arm); scratch may already be running beside us
    reward = stage.reward if stage is not None else None
    results: dict[str, ArmResult] = {}
    elsewhere = {"scratch": scratch_job} if scratch_job is not None else {}
    for name in (a for a in ARMS if a in cfg.arm_list()):
        if name in elsewhere:
            results[name] = _wait(elsewhere[name], hooks)
            hooks.stop_children(interrupted=False)  # its work is done: shut its pool down
            _replay_curve(name, results[name], hooks)
        else:
            arm = make_arm(name, cfg, spec, dims, prior, learner_corr, reward)
            results[name] = train_arm(arm, val, hooks)
        wall[name] = results[name].wall
    tests, finals = _test_eval(cfg, dims, results, prior_test, test, out, wall)
    val.close()
    test.close()

    m = build_metrics(
        cfg, corr, prior_val, random_val, expert_val, results, tests, wall, prior_hist
    )
    m["task"] = spec.name
    m["reward"] = cfg.reward or str(spec.kwargs.get("reward_type", "env"))
    m["precision"] = resolve_precision(cfg.precision, cfg.device)  # what the learners ran in
    m["provenance"] = provenance()  # the commit and the CPU: figures compare only on alike kernels
    if stage is not None:
        from hilserl.experiment.classifier_stage import classifier_metrics

        m["classifier"] = classifier_metrics(stage, results, finals, seeds["test"], out)
        for line in m["classifier"]["warnings"]:
            say(f"WARNING classifier: {line}")
    # the results first: a failing video or figure must not lose them
    m["wall_clock"]["total"] = round(time.perf_counter() - hooks.t_start, 3)
    atomic_write_json(out / METRICS, m)
    _artefacts(cfg, spec, dims, m, results, tests, hooks, out, seeds)
    return m


def _start_scratch(cfg: RunConfig, spec: TaskSpec, hooks: Hooks):
    """--parallel-arms: the scratch arm in a second process from the start (it shares nothing
    with corrections -> prior -> HIL-SERL; classifier mode: it needs the classifier)."""
    classify = cfg.reward in ("classifier", "oracle")
    if not cfg.parallel_arms or "scratch" not in cfg.arm_list() or classify or not picklable(spec):
        return None
    from hilserl.core.system import unguarded_main_call

    if unguarded_main_call():  # a spawned process would import the script and run it again
        say("note: a script without `if __name__ == '__main__':` runs the scratch arm in this "
            "process, after HIL-SERL (same numbers); add the guard to run it beside")  # fmt: skip
        return None
    pool = ProcessPoolExecutor(
        max_workers=1,
        mp_context=mp.get_context("spawn"),
        initializer=worker_init,
        initargs=(os.getpid(),),
    )
    hooks.children.append(pool)
    return pool.submit(_scratch_worker, dataclasses.asdict(cfg), spec)


def _corrections(cfg: RunConfig, spec: TaskSpec, seeds, out: Path, wall: dict, stop) -> dict:
    """The expert's (or a dataset's) correction episodes, collected or (on --resume) loaded."""
    t = time.perf_counter()
    corr_path = out / "corrections.pt"
    if cfg.resume and corr_path.is_file():
        corr = safe_torch_load(corr_path)
        check_fingerprint(corr, cfg, corr_path)
        corr.pop("fingerprint")
        corr = check_corrections(corr, corr_path)
    else:
        corr = corrections_for(cfg, spec, seeds, stop)
        atomic_torch_save(corr_path, corr | {"fingerprint": fingerprint(cfg)})
    wall["corrections"] = time.perf_counter() - t
    say(
        f"corrections: {cfg.corr_episodes} episodes, {corr['obs'].shape[0]} transitions, expert "
        f"return {float(corr['episode_return'].mean()):.3f}, final "
        f"{spec.metric if isinstance(spec.metric, str) else 'metric'} "
        f"{float(corr['final_metric'].mean()):.4f}"
    )
    return corr


def _replay_curve(name: str, r: ArmResult, hooks: Hooks) -> None:
    """The curve of an arm that ran in another process, through this process's hooks."""
    curve, diag = r.curve, r.diag
    at = {s: i for i, s in enumerate(diag["steps"])}
    for s, d, sr in zip(curve["steps"], curve["metric"], curve["success_rate"], strict=True):
        dg = {k: v[at[s]] for k, v in diag.items() if k != "steps"} if s in at else None
        hooks.on_eval(name, s, EvalResult(np.array([d]), np.zeros(1), 1.0), sr, dg)


def _test_eval(cfg, dims, results: dict, prior_test, test, out: Path, wall: dict):
    """Test-set evaluation of each arm's best, final and best-online policy; the actors saved."""
    t = time.perf_counter()
    tests: dict[str, dict] = {"prior": eval_dict(prior_test)}
    finals = {}
    for name, r in results.items():
        kind, acfg = KINDS[name], arm_config(cfg, name)  # its own architecture
        for which, sd in (("best", r.best_actor), ("final", r.final_actor),
                          ("online", r.online_best_actor)):  # fmt: skip
            pol = actor_shell(acfg, dims, kind.primed)
            pol.load_state_dict(sd)
            tests[f"{name}_{which}"] = eval_dict(test(TorchPolicy(pol)))
            if which == "final":
                finals[name] = TorchPolicy(pol)
            if which != "online":
                step = r.best_step if which == "best" else getattr(cfg, kind.budget_field)
                file = f"{name}_actor.pt" if which == "best" else f"{name}_final_actor.pt"
                atomic_torch_save(out / file, actor_checkpoint(pol, acfg, {"online_step": step}))
    wall["final_eval"] = time.perf_counter() - t
    return tests, finals


def _artefacts(cfg, spec, dims, m, results, tests, hooks, out: Path, seeds) -> None:
    """The extras beside metrics: recording, curve figure, video."""
    if hooks.rec is not None:
        rates = {"prior": tests["prior"]["success_rate"]}
        rates |= {arm: tests[f"{arm}_best"]["success_rate"] for arm in results}
        hooks.rec.log_final(rates)
        for arm in results:
            acfg = arm_config(cfg, arm)
            pol = actor_shell(acfg, dims, KINDS[arm].primed)
            pol.load_state_dict(results[arm].best_actor)
            env = spec.make_env(cfg.success_radius)
            hooks.rec.log_rollout(arm, env, TorchPolicy(pol), seeds["test"].start)
            env.close()
    from hilserl.cli.report import write_run_curve

    write_run_curve(m, out / "curve.png")
    if cfg.video:
        from hilserl.core.policies import load_policy
        from hilserl.viewing.render import render_rollouts

        pols = {n: load_policy(n, out) for n in results}
        render_rollouts(pols, list(seeds["test"])[:3], out / "video.mp4", spec=spec)
