"""The ``hilserl`` commands: each builds its typed config (hilserl.config) or reads its
arguments and calls a plain function. ``hilserl.cli`` parses the command line and maps failures
to one line and an exit status."""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import warnings
from pathlib import Path

from hilserl.config import BaselineConfig, RunConfig


class CliError(Exception):
    """A user-facing failure: printed as one line, exit status 2."""


def _config(cls, ns: argparse.Namespace):
    return cls(
        **{f.name: getattr(ns, f.name) for f in dataclasses.fields(cls) if hasattr(ns, f.name)}
    )


def cmd_run(ns: argparse.Namespace) -> int:
    cfg = _config(RunConfig, ns)
    # the flags are checked as run() checks them, but before torch's seconds-long import
    cfg.resolved(cfg.task().with_reward(cfg.reward)).validate()
    from hilserl.experiment import format_summary, run

    m = run(cfg, episode_bound=ns.episode_bound)
    print()
    print(format_summary(m))
    print(f"\nwrote {cfg.resolved().out}/ (metrics.json, config.json, *_actor.pt, curve.png)")
    return 0


def cmd_export(ns: argparse.Namespace) -> int:
    from hilserl.core.io import safe_torch_load
    from hilserl.core.policies import run_task
    from hilserl.experiment.corrections import check_corrections
    from hilserl.interop.minari import export_corrections

    run = Path(ns.run)
    spec = run_task(run)
    path = run / "corrections.pt"
    corr = check_corrections(safe_torch_load(path), path)  # the one loader of the format
    corr.pop("fingerprint", None)
    root = Path(ns.root) if ns.root else run / "minari"
    path = export_corrections(corr, spec, ns.dataset_id, root)
    n = len(corr["episode_return"])
    print(f"wrote Minari dataset {ns.dataset_id} ({n} episodes) to {path}")
    print(f"  reuse: hilserl run --env {spec.env_id} --corrections-from {path}")
    return 0


def cmd_tasks(ns: argparse.Namespace) -> int:
    from hilserl.cli.tasks_table import tasks_table
    from hilserl.experiment.suite import tasks_with_tags

    if ns.measure is not None and not 1 <= ns.measure <= 100_000:
        raise CliError(f"--measure must be in [1, 100000], got {ns.measure}")
    specs = tasks_with_tags(ns.tag)
    if not specs:  # known tags that no task has together: an empty answer, not bad input
        print(f"no suite task has every tag of: {' '.join(ns.tag)}")
        return 0
    if ns.bc and not ns.measure:
        raise CliError("--bc goes with --measure N")
    print(tasks_table(specs, measure=ns.measure or 0, bc=ns.bc))
    return 0


def cmd_baseline(ns: argparse.Namespace) -> int:
    cfg = _config(BaselineConfig, ns)
    cfg.validate()  # before torch loads

    from hilserl.experiment.baseline import baseline

    res = baseline(cfg)
    if cfg.json:
        print(json.dumps(res, sort_keys=True))
    else:
        print(
            f"{cfg.policy} policy on {res['env_id']} over {res['episodes']} episodes "
            f"(seeds {res['seed_start']}..):"
        )

        def m(d):  # the expert ends within micrometres: keep its figure readable
            return f"{d:.2e} m" if d < 1e-3 else f"{d:.4f} m"

        print(
            f"  mean final distance {m(res['mean_final_distance'])} "
            f"(std {m(res['std_final_distance'])}, max {m(res['max_final_distance'])})"
        )
        print(f"  mean return         {res['mean_return']:.3f}")
        print(f"  success rate        {res['success_rate']:.3f} at {res['success_radius']} m")
    return 0


def cmd_report(ns: argparse.Namespace) -> int:
    from eval.runs import find_runs
    from hilserl.cli.report import write_report

    if ns.leaderboard:
        from hilserl.interop.grade import leaderboard_table, read_leaderboard

        if not Path(ns.leaderboard).is_file():
            raise CliError(f"no such leaderboard: {ns.leaderboard}")
        print(leaderboard_table(read_leaderboard(ns.leaderboard)), end="")
        return 0
    if not ns.dirs:
        raise CliError("give run directories (or --leaderboard FILE)")
    srcs = [Path(d) for d in ns.dirs]
    saved = [p for p in srcs if p.suffix == ".json" and not p.is_dir()]
    dirs = [p for p in srcs if p not in saved]
    missing = [str(d) for d in dirs if not d.is_dir()]
    missing += [str(f) for f in saved if not f.is_file()]
    if missing:
        raise CliError(f"not a directory (or a saved suite.json): {', '.join(missing)}")
    if saved and ns.ablation:
        raise CliError("--ablation reads run folders, not a saved suite.json")
    if ns.seeds and not ns.ablation:
        raise CliError("--seeds needs --ablation")
    if ns.ablation:
        from eval import ablation
        from hilserl.core.io import atomic_write_text

        rows = ablation.build(dirs, ns.seeds)
        print(ablation.to_text(rows), end="")
        if ns.out:
            atomic_write_text(Path(ns.out) / "ablation.md", ablation.to_text(rows, markdown=True))
            atomic_write_text(Path(ns.out) / "ablation.txt", ablation.to_text(rows))
            print(f"\nwrote {ns.out}/ablation.md, ablation.txt")
        return 0
    if not saved and not find_runs(dirs):
        raise CliError(f"no finished runs (metrics.json) under {' '.join(ns.dirs)}")
    if not dirs and not ns.out:
        raise CliError("give --out: every source is a saved suite.json")
    out = Path(ns.out) if ns.out else dirs[0] / "report"
    from hilserl.cli.suite_report import is_suite, write_suite_report

    # several tasks' runs (a `hilserl suite` folder), or saved suite reports: the suite table;
    # one task's runs: its ledger
    if saved or is_suite(dirs):
        paths = write_suite_report(dirs, out, saved)
    else:
        paths = write_report(dirs, out)
    print(paths["txt"].read_text(), end="")
    print(f"\nwrote {', '.join(str(p) for p in paths.values())}")
    return 0


def cmd_grade(ns: argparse.Namespace) -> int:
    from hilserl import tasks
    from hilserl.core.envguard import guarded
    from hilserl.core.io import atomic_write_json
    from hilserl.interop.grade import (
        append_leaderboard,
        check_outputs,
        compare,
        grade,
        grading_seeds,
        load_graded_policy,
        summary,
    )

    spec = guarded(tasks.get(ns.env_id), ns.episode_bound)  # a third-party env: checked
    check_outputs(ns.json, ns.leaderboard)
    grading_seeds(spec, ns.episodes)  # --episodes refused before a policy (and torch) loads
    g = grade(spec, load_graded_policy(ns.policy, spec), ns.episodes, ns.name or ns.policy)
    if ns.against:
        other = grade(spec, load_graded_policy(ns.against, spec), ns.episodes, ns.against)
        g["comparison"] = compare(g, other)
    print(summary(g))
    if ns.json:
        atomic_write_json(ns.json, g)
    if ns.leaderboard:
        append_leaderboard(ns.leaderboard, g)
        print(f"appended to {ns.leaderboard}")
    return 0


def cmd_export_onnx(ns: argparse.Namespace) -> int:
    from hilserl.core.policies import load_actor, run_task
    from hilserl.experiment.build import Dims
    from hilserl.interop.grade import check_outputs
    from hilserl.interop.onnx import export_actor, task_observations

    spec = run_task(ns.run)
    out = Path(ns.out)
    if out.suffix != ".onnx":
        raise CliError(f"--out must end in .onnx, got {out}")
    check_outputs(out)
    if out.exists() and not ns.force:
        raise CliError(f"{out} exists; pass --force to overwrite it")
    name = f"{ns.policy}_final_actor.pt" if ns.final and ns.policy != "prior" else (
        f"{ns.policy}_actor.pt")  # fmt: skip
    path = Path(ns.run) / name
    if not path.is_file():
        raise CliError(f"{path} not found (is the run finished, with that arm?)")
    dims = Dims.of(spec)  # the run's actor, on the run's task
    actor = load_actor(path, expect_env_id=spec.env_id, expect_dims=(dims.obs_dim, dims.act_dim))
    diff = export_actor(actor, out, task_observations(spec))
    print(f"wrote {out}: {spec.name} {ns.policy} actor ({path.name}), max abs difference "
          f"{diff:.1e} against torch on 1,000 task observations")  # fmt: skip
    print(f"  grade it: hilserl grade --env {spec.env_id} --policy {out}")
    return 0


def cmd_sweep(ns: argparse.Namespace) -> int:
    from hilserl.experiment.sweep import sweep

    swept, values = "", None
    for f in dataclasses.fields(RunConfig):
        v = getattr(ns, f.name, None)
        # a list-valued field (--hidden, --scratch-set) is one value, not a sweep over values
        if isinstance(v, list) and "nargs" not in f.metadata:
            if len(v) > 1:
                if swept:
                    raise CliError(f"sweep one flag at a time (got --{swept} and --{f.name})")
                swept, values = f.name.replace("_", "-"), v
            setattr(ns, f.name, v[0])
    if not ns.out:
        raise CliError("--out DIR is required for a sweep")
    base = _config(RunConfig, ns)
    sweep(
        base,
        seeds=ns.seeds,
        out=Path(ns.out),
        workers=ns.workers,
        backend=ns.backend,
        ray_address=ns.ray_address,
        swept_flag=swept,
        swept_values=values,
    )
    return 0


def cmd_suite(ns: argparse.Namespace) -> int:
    from hilserl.experiment.suite import suite

    suite(ns.tasks, ns.seeds, Path(ns.out), arms=ns.arms, workers=ns.workers, backend=ns.backend,
          ray_address=ns.ray_address, smoke=ns.smoke, force=ns.force, quiet=ns.quiet)  # fmt: skip
    return 0


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def cmd_render(ns: argparse.Namespace) -> int:
    names = [n.strip() for n in ns.policy.split(",") if n.strip()]
    if not names:
        raise CliError("--policy needs at least one name")
    if len(set(names)) < len(names):
        raise CliError(f"--policy names a policy twice: {ns.policy}")
    out = Path(ns.out)
    if out.suffix.lower() != ".mp4":
        raise CliError(f"--out must end in .mp4, got {out}")
    if out.exists() and not ns.force:
        raise CliError(f"{out} exists; pass --force to overwrite it")
    if not 1 <= ns.episodes <= 10_000:
        raise CliError(f"--episodes must be in [1, 10000], got {ns.episodes}")
    if not 2 <= ns.size <= 4096:
        raise CliError(f"--size must be in [2, 4096], got {ns.size}")
    if ns.seed < 0:
        raise CliError(f"--seed must be >= 0, got {ns.seed}")
    from hilserl import tasks  # the flags checked: now the task, torch and the renderer
    from hilserl.core.io import RunFileError
    from hilserl.core.policies import load_policy, run_task
    from hilserl.viewing.render import render_rollouts

    try:
        spec = tasks.get(ns.env) if ns.env else (run_task(ns.run) if ns.run else None)
        spec = spec if spec is not None else tasks.get("pusher_reach")
        policies = {n: load_policy(n, ns.run, seed=ns.seed, task=spec) for n in names}
        classifier = None
        if ns.classifier is not None:
            from hilserl.learners.classifier import load_classifier

            if ns.classifier == "run" and not ns.run:
                raise CliError("--classifier without a file needs --run DIR")
            path = Path(ns.run) / "classifier.pt" if ns.classifier == "run" else ns.classifier
            env = spec.make_env()
            obs_dim = env.observation_space.shape[0]
            env.close()
            classifier = load_classifier(path, expect_obs_dim=obs_dim)
    except RunFileError as e:
        raise CliError(str(e)) from None
    seeds = [ns.seed + i for i in range(ns.episodes)]
    # `kill` stops like Ctrl-C, so the temp file beside --out is removed on the way out
    signal.signal(signal.SIGTERM, _raise_interrupt)
    with warnings.catch_warnings():  # GLFW's own warning would add a second error line
        warnings.simplefilter("ignore")
        info = render_rollouts(
            policies, seeds, out, width=ns.size, height=ns.size, spec=spec, classifier=classifier
        )
    print(
        f"wrote {out}: {info['frames']} frames, {info['seconds']:.1f} s of video, "
        f"{info['bytes'] / 1e6:.2f} MB, rendered at {info['render_fps']:.0f} frames/s"
    )
    for name, per_seed in info["final_distance"].items():
        dists = ", ".join(f"{d:.3f}" for d in per_seed.values())
        print(f"  {name:>8}: final distance {dists} m")
    return 0
