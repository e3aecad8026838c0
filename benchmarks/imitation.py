"""Imitation arms beside HIL-SERL, at the same expert effort, so "what RL adds" is a row.

    .venv/bin/python benchmarks/imitation.py runs/budget_push [--budget 20000] [--episodes 100]
    .venv/bin/python benchmarks/imitation.py --env pusher_push --seeds 0 1 2 3 4 --chunk 5

With ``--env`` no run folder is needed: each seed's 60 demonstrations are collected as
``hilserl run --env ID --seed K`` collects them, and only the clones of them are graded -- BC,
and with ``--chunk H`` BC of H-step action chunks run open-loop (Q-chunking's actor, fitted on
the demonstrations' H-step windows), each against plain BC: the pooled difference (Newcombe) and
the mean per-seed difference (bootstrap over seeds), "beats" only when both exclude zero.
``--hidden`` overrides the clones' layers.

For each seed run under the folder (a push run with interventions, made with ``--save-at``):

- **BC**: the actor regressed onto the run's own corrections (its 60 demonstrations);
- **HG-DAgger**: BC on the demonstrations plus the interventions HIL-SERL took up to
  ``--budget`` online steps (the expert's takeovers, from the run's replay);
- **DAgger oracle**: the clone rolls out, the expert labels every state it visits, the labels
  join the data, and the clone is refitted, until it holds as many expert labels as HIL-SERL
  used by ``--budget`` (demonstrations plus interventions);
- **HIL-SERL** at ``--budget``: the run's own actor then (``budget/hil_step<B>_final.pt``).

Every policy is graded on the task's test seeds (``--episodes``), pooled over seeds with a
Wilson 95 % interval, each beside its expert labels. The clones are the run's actor (its
``--hidden``, obs scale), fitted by the BC term SAC+BC uses (MSE of tanh(mean) onto the expert
action), Adam 3e-4, batch 256; deterministic under the seed.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import sys
from pathlib import Path

import numpy as np
import torch

from eval.ablation import comparison_text
from eval.stats import wilson_interval
from hilserl import tasks
from hilserl.core.evaluate import Evaluator
from hilserl.core.io import atomic_write_json, read_json, safe_torch_load
from hilserl.core.policies import TorchPolicy, load_actor
from hilserl.core.seeding import TEST_SEED_START, torch_gen
from hilserl.experiment.build import Dims
from hilserl.learners.nets import Actor
from hilserl.learners.nstep import episodes_to_windows
from hilserl.learners.optim import flat_adam
from hilserl.learners.replay import Batch
from hilserl.learners.sac import bc_loss

DAGGER_SEEDS = 7_000_000  # the oracle's rollouts: never a training, validation or test seed


def fit(actor: Actor, obs: torch.Tensor, act: torch.Tensor, steps: int, seed: int) -> Actor:
    opt, g = flat_adam(actor, 3e-4), torch_gen(seed, "imitation/batches", "cpu")
    zeros = torch.zeros(256)
    for _ in range(steps):
        i = torch.randint(obs.shape[0], (256,), generator=g)
        loss = bc_loss(actor, Batch(obs[i], act[i], zeros, obs[i], zeros, zeros))
        opt.zero_grad()
        loss.backward()
        opt.step()
    return actor.eval()


def new_actor(cfg: dict, dims: Dims, seed: int, chunk: int = 1) -> Actor:
    gen = torch_gen(seed, "imitation/init", "cpu")
    return Actor(dims.obs_dim, dims.act_dim * chunk, tuple(cfg["hidden"]), cfg["activation"],
                 -3.0, gen, dims.obs_scale, chunk=chunk)  # fmt: skip


def chunked_bc(cfg: dict, dims: Dims, seed: int, corr: dict, chunk: int, steps: int) -> Actor:
    """BC of ``chunk``-step action chunks: each demonstration step's next ``chunk`` actions (the
    last repeated at the episode's end) as one target."""
    w = episodes_to_windows(corr, chunk, float(cfg["gamma"]), chunk)
    return fit(new_actor(cfg, dims, seed, chunk), w["obs"], w["action"], steps, seed)


def demos_only(a) -> dict[str, list]:
    """``--env``: per seed, the run's own demonstrations, cloned plain (and chunked)."""
    from hilserl.api import run_config
    from hilserl.config.presets import apply_preset
    from hilserl.core.seeding import seed_sets
    from hilserl.experiment.corrections import collect_corrections

    spec, rows = tasks.get(a.env), {}
    dims = Dims.of(spec)
    for seed in a.seeds if a.seeds is not None else range(5):
        rc = apply_preset(run_config(a.env, "unused", seed=seed), spec)
        cfg = dataclasses.asdict(rc) | {"hidden": a.hidden or rc.hidden}
        corr = collect_corrections(spec, seed_sets(rc)["corrections"])
        policies = {"BC (demonstrations)": fit(new_actor(cfg, dims, seed), corr["obs"],
                                               corr["action"], a.steps, seed)}  # fmt: skip
        if a.chunk > 1:
            name = f"BC, chunks of {a.chunk} (demonstrations)"
            policies[name] = chunked_bc(cfg, dims, seed, corr, a.chunk, a.steps)
        grade(spec, policies, {k: corr["obs"].shape[0] for k in policies}, seed, a, rows)
    return rows


def grade(spec, policies: dict, labels: dict, seed: int, a, rows: dict) -> None:
    ev = Evaluator(spec, range(TEST_SEED_START, TEST_SEED_START + a.episodes))
    for name, pol in policies.items():
        r = ev(TorchPolicy(pol))
        rows.setdefault(name, []).append((seed, r.successes, r.n, labels[name]))
        print(f"seed {seed}  {name:<36} {r.successes}/{r.n}  expert labels {labels[name]:,}",
              flush=True)  # fmt: skip
    ev.close()


def versus_first(rows: dict[str, list]) -> None:
    """Each row against the first, by the ablation report's rule (``eval.ablation``): pooled
    Newcombe and the bootstrap of the mean per-seed difference, "beats" only when both agree."""
    table = [{"variant": name, "seed_counts": {r[0]: (r[1], r[2]) for r in rs}}
             for name, rs in rows.items()]  # fmt: skip
    print("\n" + comparison_text(table), end="")


def interventions(run: Path, dims: Dims, n_demo: int, budget: int):
    """The expert's online takeovers up to ``budget``: rows after the demonstrations in the
    replay's permanent region, in the order they were taken."""
    snap = safe_torch_load(run / "state" / "hil.pt")
    curve = snap["result"]["curve"]
    k = dict(zip(curve["steps"], curve["interventions"], strict=True))[budget]
    rows = snap["replay"]["data"][n_demo : n_demo + k]
    return rows[:, : dims.obs_dim], rows[:, dims.obs_dim : dims.obs_dim + dims.act_dim]


def dagger(spec, expert, actor_fn, obs, act, labels: int, seed: int, steps: int) -> Actor:
    """Refit on aggregated expert labels of the clone's own states until ``labels`` of them."""
    actor = fit(actor_fn(), obs, act, steps, seed)
    env, s = spec.make_env(), DAGGER_SEEDS + 1000 * seed
    while obs.shape[0] < labels:
        new_o, new_a = [], []
        while len(new_o) < min(1000, labels - obs.shape[0]):
            o, _ = env.reset(seed=s)
            s += 1
            done = False
            while not done and len(new_o) < labels - obs.shape[0]:
                new_o.append(o)
                new_a.append(np.asarray(expert.act(o), np.float32))
                a = TorchPolicy(actor).act(o[None])[0]
                o, _, term, trunc, _ = env.step(a)
                done = term or trunc
        obs = torch.cat([obs, torch.as_tensor(np.asarray(new_o, np.float32))])
        act = torch.cat([act, torch.as_tensor(np.asarray(new_a))])
        actor = fit(actor_fn(), obs, act, steps, seed)
    env.close()
    return actor


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root", nargs="?", default="", help="a folder of --save-at push runs")
    p.add_argument("--env", default="", help="no runs: clone each seed's demonstrations only")
    p.add_argument("--chunk", type=int, default=1, help="also BC of H-step chunks (H > 1)")
    p.add_argument("--hidden", type=int, nargs="+", default=None, help="the clones' layers")
    p.add_argument("--budget", type=int, default=20_000)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--steps", type=int, default=5_000, help="gradient steps per fit")
    p.add_argument("--seeds", type=int, nargs="*", default=None, help="only these seed runs")
    p.add_argument("--json", default="", help="write the pooled figures here")
    a = p.parse_args(argv)
    if bool(a.root) == bool(a.env) or a.chunk < 1:
        p.error("give a runs folder or --env ID (not both), and --chunk >= 1")
    torch.set_num_threads(1)
    rows: dict[str, list] = demos_only(a) if a.env else from_runs(a)
    print("\npooled over seeds (test success, Wilson 95%), mean expert labels:")
    pooled = {}
    for name, rs in rows.items():
        k, n = sum(r[1] for r in rs), sum(r[2] for r in rs)
        lo, hi = wilson_interval(k, n)
        pooled[name] = {"successes": k, "n": n, "ci": [lo, hi],
                        "expert_steps": float(np.mean([r[3] for r in rs]))}  # fmt: skip
        per = " ".join(f"{s}:{kk / nn:.2f}" for s, kk, nn, _ in rs)
        labels = np.mean([r[3] for r in rs])
        print(f"  {name:<36} {k}/{n} {k / n:.2f} [{lo:.2f}, {hi:.2f}]  {labels:,.0f}  ({per})")
    if len(rows) > 1:
        versus_first(rows)
    if a.json:
        atomic_write_json(a.json, pooled)
    return 0 if rows else 2


def from_runs(a) -> dict[str, list]:
    """Per seed run under ``a.root``: BC, HG-DAgger, the DAgger oracle and HIL-SERL itself."""
    rows: dict[str, list] = {}
    found = Path(a.root).glob(f"*/budget/hil_step{a.budget}_final.pt")
    runs = sorted(r.parent.parent for r in found)
    if a.seeds is not None:
        runs = [r for r in runs if read_json(r / "config.json")["seed"] in a.seeds]
    for run in runs:
        cfg = read_json(run / "config.json")
        cfg["hidden"] = a.hidden or cfg["hidden"]
        spec, seed = tasks.get(cfg["env_id"]), int(cfg["seed"])
        dims = Dims.of(spec)
        corr = safe_torch_load(run / "corrections.pt")
        obs, act = corr["obs"], corr["action"]
        iv_o, iv_a = interventions(run, dims, obs.shape[0], a.budget)
        make = functools.partial(new_actor, cfg, dims, seed)
        labels = obs.shape[0] + iv_o.shape[0]
        policies = {
            "BC (demonstrations)": (fit(make(), obs, act, a.steps, seed), obs.shape[0]),
            "HG-DAgger (+ interventions)": (
                fit(make(), torch.cat([obs, iv_o]), torch.cat([act, iv_a]), a.steps, seed), labels),
            "DAgger oracle (same labels)": (
                dagger(spec, spec.make_expert(), make, obs, act, labels, seed, a.steps), labels),
            f"HIL-SERL at {a.budget:,}": (
                load_actor(run / "budget" / f"hil_step{a.budget}_final.pt"), labels),
        }  # fmt: skip
        if a.chunk > 1:
            name = f"BC, chunks of {a.chunk} (demonstrations)"
            policies[name] = (chunked_bc(cfg, dims, seed, corr, a.chunk, a.steps), obs.shape[0])
        grade(spec, {k: v[0] for k, v in policies.items()},
              {k: v[1] for k, v in policies.items()}, seed, a, rows)  # fmt: skip
    return rows


if __name__ == "__main__":
    sys.exit(main())
