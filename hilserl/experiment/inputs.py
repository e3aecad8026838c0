"""Every input of a run, checked before anything is written: the values given (before --smoke
clamps them), the --out path, the display a live human needs, a recorded human session, the
classifier extras, a corrections dataset, and a third-party env (one expert episode through
its checks). A failure is one line; the run folder is left as it was, so the fixed command
starts cleanly instead of meeting "holds an unfinished run"."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hilserl.core.checks import check_domains
from hilserl.core.envguard import is_suite
from hilserl.core.io import RunFileError, read_json, safe_torch_load
from hilserl.experiment.snapshot import CONFIG


def check_inputs(given, cfg, spec, dims, seeds: dict) -> None:
    """``given``: the config as the user gave it; ``cfg``: resolved and validated."""
    check_domains(given)  # a value --smoke would clamp is still refused when out of its domain
    out = Path(cfg.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a run folder")
    if cfg.interventions and cfg.intervener == "human" and not cfg.human_replay:
        from hilserl.viewing.human import display_problem

        if problem := display_problem():
            raise ValueError(problem)
    reads = [("--human-replay", cfg.human_replay)]
    reads += [("--classifier-extra", d) for d in cfg.classifier_extra]
    for flag, d in reads:
        if d and Path(d).resolve() == out.resolve():  # --force would remove what it reads
            raise ValueError(f"{flag} {d} is this run's own --out folder; copy it elsewhere")
    if cfg.human_replay and cfg.interventions and "hil" in cfg.arm_list():
        check_replay(Path(cfg.human_replay), cfg, spec)
    for d in cfg.classifier_extra:
        check_extra(Path(d), spec, dims)
    saved = out / "classifier.pt"
    if cfg.resume and cfg.reward in ("classifier", "oracle") and saved.is_file():
        from hilserl.experiment.classifier_stage import saved_info

        saved_info(saved, cfg)  # this run's (its fingerprint), with what the run reports of it
    if cfg.corrections_from:
        from hilserl.interop.minari import check_dataset

        check_dataset(cfg.corrections_from, spec)
    if not is_suite(spec):
        probe_episode(spec, cfg.success_radius, int(seeds["corrections"][0]))


def _other_run(d: Path, flag: str, spec) -> dict:
    """A finished-or-not run folder another flag points at, on this run's task."""
    from hilserl import tasks

    if not d.is_dir():
        raise RunFileError(f"{flag} {d}: no such run folder")
    if not (d / CONFIG).is_file():
        raise RunFileError(f"{flag} {d}: not a run folder (no {CONFIG})")
    other = read_json(d / CONFIG)
    env_id = other.get("env_id")
    if not tasks.same_task(env_id, spec):
        raise RunFileError(f"{flag} {d} is a run on {env_id!r}, not on {spec.name}")
    return other


def check_replay(d: Path, cfg, spec) -> None:
    """--human-replay RUN: a recorded session of this task and seed, long enough for the run."""
    from hilserl.experiment.interventions import INTERVENTIONS_FILE
    from hilserl.viewing.human import check_recorded

    other = _other_run(d, "--human-replay", spec)
    if other.get("seed") != cfg.seed:
        raise RunFileError(f"--human-replay {d} was recorded on --seed {other.get('seed')}, "
                           f"this run is --seed {cfg.seed}")  # fmt: skip
    path = d / INTERVENTIONS_FILE
    ck = safe_torch_load(path)
    if not isinstance(ck, dict) or "human" not in ck:
        raise RunFileError(f"{path} holds no recorded human session")
    n = len(check_recorded(ck["human"], path)["mark"])
    if n < cfg.hil_steps:
        raise RunFileError(f"--human-replay {d}: the session records {n} online steps, this run "
                           f"takes {cfg.hil_steps} (--hil-steps)")  # fmt: skip


def check_extra(d: Path, spec, dims) -> None:
    """--classifier-extra RUN: a --reward classifier run on this task, its mistakes checked."""
    from hilserl.experiment.learned_reward import ONLINE_FILE, load_mistakes

    missing = RunFileError(f"--classifier-extra: {d} has no {ONLINE_FILE} (not a finished "
                           "--reward classifier run)")  # fmt: skip
    if d.is_dir() and not (d / CONFIG).is_file() and not (d / ONLINE_FILE).is_file():
        raise missing
    other = _other_run(d, "--classifier-extra", spec)
    if other.get("reward") != "classifier":
        raise RunFileError(f"--classifier-extra {d} is not a --reward classifier run")
    if not (d / ONLINE_FILE).is_file():
        raise missing
    load_mistakes(d / ONLINE_FILE, dims.obs_dim)


PROBE_STEPS = 2_000  # a longer episode is probed this far (the run checks the rest)


def probe_episode(spec, radius: float, seed: int) -> None:
    """One episode (its first PROBE_STEPS) of random actions on a third-party task, through its
    env's checks (``EnvGuard``): an env that raises, returns a wrong shape or a NaN fails here,
    before anything is written. Random actions from a generator of its own, not the expert's:
    a stateful expert is left as the run will find it, so the numbers do not change."""
    env = spec.make_env(radius)
    rng = np.random.default_rng(seed)
    try:
        env.reset(seed=seed)
        done, t = False, 0
        while not done:
            a = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
            _, _, term, trunc, _ = env.step(a)
            done, t = term or trunc or t + 1 >= PROBE_STEPS, t + 1
    finally:
        env.close()
