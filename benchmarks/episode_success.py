"""HIL-SERL's online episodes that ended at the goal, per eval interval, recounted from runs.

    .venv/bin/python benchmarks/episode_success.py runs/m_base runs/m_ivepisode [--seeds 0 1 2]

HIL-SERL's operators intervene early and taper, so that a good share of the early episodes
reach the goal. A run counts its own (``ep_successes`` in each curve); this recounts them for
any finished run, also one made before the count existed, from what the run kept: its final
snapshot (``state/hil.pt``) holds every online transition in order. The training env is made
again, reset as the run reset it (its training seed, then the env's own RNG), and stepped with
the stored actions. Each stored next observation must come back exactly, or the recount stops.
Each episode's end is read with the task's success, as the run reads it.

Per folder (a sweep of seeds, or one run), the table prints the online episodes that ended at
the goal, whoever drove, in the first and the last eval interval, and all of them, pooled over
seeds with a Wilson 95 % interval. Where a run counted its own, the two counts must agree.
Runs with ``--n-step``/``--chunk`` above 1 store windows, not steps, and are refused, as are
learned-reward runs: their replay does not hold the env's own reward.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from eval.runs import find_runs
from eval.stats import wilson_interval
from hilserl import tasks
from hilserl.core.io import read_json, safe_torch_load
from hilserl.core.seeding import TRAIN_SEED_BASE
from hilserl.experiment import Dims


def recount(run: Path) -> dict:
    """The run's online episodes: when each ended (online step) and whether at the goal."""
    cfg = read_json(run / "config.json")
    windows = cfg.get("n_step", 1) > 1 or cfg.get("chunk", 1) > 1
    if windows or cfg.get("reward") in ("classifier", "oracle"):
        raise ValueError(f"{run}: a --n-step/--chunk or learned-reward run cannot be recounted")
    spec = tasks.get(cfg["env_id"]).with_reward(cfg.get("reward") or "")
    dims, radius = Dims.of(spec), cfg.get("success_radius") or spec.success_radius
    snap = safe_torch_load(run / "state" / "hil.pt")
    replay, steps = snap["replay"], int(snap["step"])
    if not snap["done"] or replay["online_added"] != steps:
        raise ValueError(f"{run}: the HIL-SERL arm is not finished, or its replay wrapped")
    data = replay["data"].numpy()
    rows = data[len(data) - int(cfg["hil_steps"]) :][:steps]  # the online ring, in order
    o, a = dims.obs_dim, dims.act_dim
    env = spec.make_env(radius)
    env.reset(seed=TRAIN_SEED_BASE + int(cfg["seed"]))
    ends, wins = [], []
    for t, row in enumerate(rows, start=1):
        nxt, _, term, trunc, info = env.step(row[o : o + a])
        if not np.array_equal(np.asarray(nxt, np.float32), row[o + a + 1 : 2 * o + a + 1]):
            raise ValueError(f"{run}: step {t} did not come back as stored")
        if term or trunc:
            ends.append(t)
            wins.append(bool(spec.read_success(info, radius)))
            env.reset()
    env.close()
    own = snap["result"]["curve"]
    return {"seed": int(cfg["seed"]), "ends": ends, "wins": wins, "curve": own}


def intervals(r: dict) -> list[tuple[int, int]]:
    """(successes, episodes) ending in each eval interval, checked against the run's own count."""
    ends, wins = np.asarray(r["ends"]), np.asarray(r["wins"])
    marks = r["curve"]["steps"]
    out = []
    for lo, hi in zip(marks[:-1], marks[1:], strict=True):
        inside = (ends > lo) & (ends <= hi)
        out.append((int(wins[inside].sum()), int(inside.sum())))
    own = r["curve"].get("ep_successes")
    if own is not None and np.diff(own).tolist() != [k for k, _ in out]:
        raise ValueError(f"seed {r['seed']}: the recount disagrees with the run's own count")
    return out


def _cell(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n) if n else (float("nan"),) * 2
    return f"{k}/{n} = {k / max(n, 1):.2f} [{lo:.2f}, {hi:.2f}]"


def _table(folders: list[Path], seeds) -> list[str]:
    """The table's rows, one per folder; ValueError or FileNotFoundError on bad input."""
    rows = []
    for folder in folders:
        runs = [d for d in find_runs([folder]) if (d / "state" / "hil.pt").is_file()]
        if seeds:  # before the recount, which re-steps every online transition
            runs = [d for d in runs if int(read_json(d / "config.json")["seed"]) in seeds]
        found = sorted((recount(d) for d in runs), key=lambda r: r["seed"])
        if not found:
            raise ValueError(f"no finished HIL-SERL run under {folder}")
        per = [intervals(r) for r in found]
        first = [sum(x[0][i] for x in per) for i in (0, 1)]
        last = [sum(x[-1][i] for x in per) for i in (0, 1)]
        every = [sum(k for x in per for k, _ in x), sum(n for x in per for _, n in x)]
        names = " ".join(str(r["seed"]) for r in found)
        rows.append(f"| {folder.name} | {names} | {_cell(*first)} | {_cell(*last)} | "
                    f"{_cell(*every)} |")  # fmt: skip
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("folders", nargs="+", type=Path)
    p.add_argument("--seeds", type=int, nargs="+", help="only these training seeds")
    a = p.parse_args(argv)
    try:
        rows = _table(a.folders, set(a.seeds or ()))
    except (ValueError, FileNotFoundError, KeyError) as e:
        print(f"episode_success: {e}", file=sys.stderr)
        return 2
    print("| folder | seeds | first eval interval | last eval interval | all online episodes |")
    print("| --- | --- | --- | --- | --- |")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
