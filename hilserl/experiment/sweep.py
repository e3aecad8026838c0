"""``hilserl sweep``: the same ``run`` per training seed (and per value of one swept flag), on a
local process pool or as Ray tasks, then the report.

Resumable by construction: a job whose ``metrics.json`` exists is skipped; a job with saved
state but no metrics (interrupted, crashed) resumes from its last eval point; every artefact is
written atomically by ``run``, so an interrupted sweep loses at most the work since each job's
last eval.
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing as mp
import os
import signal
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from eval.suite import count_of
from hilserl.config import RunConfig
from hilserl.core.errors import SweepFailed  # noqa: F401  (raised here, caught by the CLI)
from hilserl.core.io import read_json
from hilserl.core.system import stop_pool, worker_init
from hilserl.experiment.extend import growth
from hilserl.experiment.snapshot import config_diff, locked


def job_dir(out: Path, seed: int, swept: str = "", value=None) -> Path:
    return (out / f"{swept}{value}" if swept else out) / f"seed{seed}"


def plan(base: RunConfig, seeds, out: Path, swept: str = "", values=None) -> list[RunConfig]:
    """One resolved config per (value, seed). Jobs run with one torch thread each."""
    if not seeds:
        raise ValueError("--seeds needs at least one seed")
    if len(set(seeds)) != len(seeds):
        raise ValueError("--seeds has duplicates")
    field = swept.replace("-", "_")
    if swept:
        if field not in {f.name for f in dataclasses.fields(RunConfig)}:
            raise ValueError(f"unknown flag to sweep: --{swept}")
        if not values:
            raise ValueError(f"sweeping --{swept} needs values")
        if len({str(job_dir(out, 0, swept, v)) for v in values}) < len(values):
            raise ValueError(f"--{swept} has duplicate values ({' '.join(map(str, values))}); "
                             "give each value once")  # fmt: skip
    jobs = []
    for value in values if swept else [None]:
        for s in seeds:
            changes = {
                "seed": s,
                "out": str(job_dir(out, s, swept, value)),
                "quiet": True,
                "video": False,
                "swept": swept,
            }
            if swept:
                changes[field] = value
            cfg = dataclasses.replace(base, **changes).resolved()
            cfg.validate()
            if swept and getattr(cfg, field) != value:  # e.g. --smoke clamped a swept budget
                raise ValueError(
                    f"--{swept} {value} would run as {getattr(cfg, field)} (clamped by --smoke); "
                    "sweep values that are not clamped, or drop --smoke"
                )
            jobs.append(cfg)
    return jobs


def status(cfg: RunConfig) -> str:
    d = Path(cfg.out)
    if (d / "metrics.json").is_file():
        return "finished"
    if (d / "config.json").is_file():
        return "partial"
    return "new"


def run_job(cfg_dict: dict) -> dict:
    """Worker entry point (a plain function of plain data, so it pickles for any backend)."""
    import torch

    from hilserl.experiment import run

    cfg = RunConfig(**cfg_dict)
    torch.set_num_threads(cfg.torch_threads)
    Path(cfg.out).mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    with open(Path(cfg.out) / "log.txt", "a") as log, contextlib.redirect_stdout(log):
        m = run(cfg)
    return {
        "out": cfg.out,
        "seed": cfg.seed,
        "wall": time.perf_counter() - t,
        "hil": m["hil_steps_to_threshold"],
        "scratch": m["scratch_steps_to_threshold"],
    }


def _prepare(cfg: RunConfig, force: bool = False) -> RunConfig | None:
    """What to do with one job: None (finished with these settings), resume, or start afresh.
    A folder that holds a run with other settings is refused unless ``force``."""
    st = status(cfg)
    if cfg.extend:  # run's --extend carries the folder's run on; a new seed runs from the start
        if st == "new":
            return dataclasses.replace(cfg, extend=False, resume=False)
        grows = growth(cfg, Path(cfg.out))  # refuses other settings before any job starts
        return None if st == "finished" and not grows else cfg
    if st != "new":
        diff = config_diff(read_json(Path(cfg.out) / "config.json"), cfg)
        if diff and not force:
            raise ValueError(
                f"{cfg.out} holds a {st} run with other settings ({', '.join(diff[:4])}); "
                "use another --out, or --force to redo it"
            )
        if force or diff:
            return dataclasses.replace(cfg, force=True, resume=False)
    if st == "finished":
        return None
    if st == "partial" and (Path(cfg.out) / "state").is_dir():
        return dataclasses.replace(cfg, resume=True, force=False)
    return dataclasses.replace(cfg, force=True)


def sweep(
    base: RunConfig,
    seeds,
    out: Path,
    workers: int = 2,
    backend: str = "local",
    ray_address: str | None = None,
    swept_flag: str | None = None,
    swept_values=None,
) -> dict:
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    if backend not in ("local", "ray"):
        raise ValueError(f"--backend must be local or ray, got {backend!r}")
    jobs = plan(base, seeds, out, swept_flag or "", swept_values)
    with locked(out, "sweep"):
        todo = [(c, p) for c in jobs if (p := _prepare(c, base.force)) is not None]
        return _sweep(base, jobs, todo, out, workers, backend, ray_address)


def _sweep(base, jobs, todo, out: Path, workers, backend, ray_address) -> dict:
    from tqdm import tqdm

    from hilserl.cli.report import write_report

    print(
        f"sweep: {count_of(len(jobs), 'run')}, {len(jobs) - len(todo)} already finished, "
        f"{len(todo)} to run on {backend} ({count_of(workers, 'worker')})",
        flush=True,
    )
    t0 = time.perf_counter()
    bar = tqdm(
        total=len(jobs),
        initial=len(jobs) - len(todo),
        desc="sweep",
        file=sys.stderr,
        disable=base.quiet or not sys.stderr.isatty(),
    )
    results: list[dict] = []

    def on_term(signum, frame):  # `kill` of the sweep: stop like Ctrl-C
        raise KeyboardInterrupt

    old_term = signal.signal(signal.SIGTERM, on_term)
    try:
        if backend == "ray":
            results = _run_ray(todo, ray_address, bar)
        elif todo:
            run_local(todo, workers, bar, results)
    except KeyboardInterrupt:
        bar.close()
        done = [c.out for c in jobs if status(c) == "finished"]
        print(
            f"sweep interrupted: {len(done)}/{len(jobs)} runs finished and kept; rerun the "
            "same command to resume the rest",
            file=sys.stderr,
        )
        raise
    finally:
        signal.signal(signal.SIGTERM, old_term)
    bar.close()
    wall = time.perf_counter() - t0
    failed = [r for r in results if "error" in r]
    for r in sorted(results, key=lambda r: r["out"]):
        if "error" not in r:
            print(f"  {r['out']}: HIL-SERL {r['hil']}, scratch {r['scratch']} ({r['wall']:.0f} s)")
    print(f"sweep wall-clock: {wall:.1f} s for {len(todo)} runs")
    if "scratch" in base.arm_list():
        paths = write_report([out], out / "report")
        print(paths["txt"].read_text(), end="")
        print(f"\nwrote {', '.join(str(p) for p in paths.values())}")
    else:  # HIL-only ablation runs: the online-vs-prior table instead of the HIL-vs-scratch ledger
        from eval import ablation

        paths = {}
        print(ablation.to_text([ablation.variant_row(out.name, ablation.load_variant(out))]))
    if failed:
        raise SweepFailed(f"{len(failed)} run(s) failed, first: {failed[0]['error']}")
    return {"wall": wall, "results": results, "report": paths}


def run_local(todo, workers: int, bar, results: list) -> None:
    """At most ``workers`` jobs in flight, the next submitted only when one ends, so an
    interrupt never finds a queued job about to start."""
    from hilserl.experiment import Interrupted

    ctx = mp.get_context("spawn")  # fresh interpreters: no forked torch/OpenMP state
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(todo)),
        mp_context=ctx,
        initializer=worker_init,
        initargs=(os.getpid(),),
    )
    queue = [dataclasses.asdict(p) for _, p in todo]
    running: dict = {}
    try:
        while queue or running:
            while queue and len(running) < workers:
                job = queue.pop(0)
                running[pool.submit(run_job, job)] = job["out"]
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for f in done:
                out = running.pop(f)
                try:
                    results.append(f.result())
                except Interrupted:
                    raise KeyboardInterrupt from None
                except Exception as e:  # one bad seed must not sink the others
                    msg = str(e).splitlines()[0] if str(e) else repr(e)
                    results.append({"out": out, "error": msg})
                bar.update(1)
    except BaseException:
        # running jobs stop at their next step (SIGTERM sets their stop flag), keeping their
        # state from the last eval point for the next sweep to resume
        stop_pool(pool)
        raise
    pool.shutdown()


def _run_ray(todo, address: str | None, bar) -> list[dict]:
    try:
        import ray
    except ImportError:
        raise ValueError(
            "the ray backend needs the optional extra: pip install 'hilserl[ray]'"
        ) from None
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1)(run_job)
    refs = [task.remote(dataclasses.asdict(p)) for _, p in todo]
    results = []
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        results.append(ray.get(ready[0]))
        bar.update(1)
    return results
