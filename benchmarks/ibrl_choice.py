"""IBRL at each budget: how often the frozen prior's action is the one that acts, and what the
online actor scores without it.

    .venv/bin/python benchmarks/ibrl_choice.py runs/m_ibrl_40k [--episodes 100]

An ``--ibrl`` policy acts with whichever of the actor's action and the frozen prior's the
critics value higher. For every IBRL actor a run saved (``budget/hil_step<N>_final.pt`` and a
finished run's ``hil_final_actor.pt``), on the task's *test* seeds, this prints per budget:

- the deployed policy's success (what ``budget_curves.py`` grades) and the share of its steps
  on which the prior's action won;
- the success of the same checkpoint's online actor acting alone, and the difference to the
  deployed policy (Newcombe 95 %, pooled over seeds).

If the prior's share stays high as the actor improves, or the actor alone is ahead of the
deployed policy, the proposal is holding the policy back; if neither, it is not.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import torch

from eval.stats import newcombe_diff_interval, wilson_interval
from hilserl import tasks
from hilserl.core.evaluate import Evaluator
from hilserl.core.io import read_json
from hilserl.core.policies import TorchPolicy, load_actor
from hilserl.core.seeding import TEST_SEED_START
from hilserl.learners.ibrl import ProposalPolicy

NAME = re.compile(r"hil_step(?P<step>\d+)_final\.pt$")


class Counted(torch.nn.Module):
    """The deployed IBRL policy, counting the steps on which the prior's action wins."""

    def __init__(self, policy: ProposalPolicy):
        super().__init__()
        self.policy, self.chunk = policy, policy.chunk
        self.prior_won = self.steps = 0

    @torch.no_grad()
    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        p = self.policy
        a_rl, a_il = p.actor.deterministic(obs), p.proposal.deterministic(obs)
        won = p.prior_wins(obs, a_rl, a_il)
        self.prior_won += int(won.sum())
        self.steps += int(won.numel())
        return torch.where(won.unsqueeze(-1), a_il, a_rl)


def _actors(run: Path, cfg: dict) -> list[tuple[int, Path]]:
    """(online step, actor file) per budget: the saved ones, and a finished run's own end."""
    out = {int(m["step"]): p for p in sorted((run / "budget").glob("hil_step*_final.pt"))
           if (m := NAME.match(p.name))}  # fmt: skip
    if (run / "metrics.json").is_file() and (run / "hil_final_actor.pt").is_file():
        out.setdefault(int(cfg["hil_steps"]), run / "hil_final_actor.pt")
    return sorted(out.items())


def measure(root: Path, episodes: int) -> dict:
    """{budget: {seed: {deployed, actor_alone, prior_share}}} over the IBRL runs under root."""
    res: dict = {}
    runs = [p for p in (root, *root.glob("*")) if (p / "config.json").is_file()]
    for run in sorted(runs):
        cfg = read_json(run / "config.json")
        if not cfg.get("ibrl"):
            continue
        spec = tasks.get(cfg["env_id"])
        ev = Evaluator(spec, range(TEST_SEED_START, TEST_SEED_START + episodes),
                       cfg.get("success_radius"))  # fmt: skip
        for step, path in _actors(run, cfg):
            policy = load_actor(path, expect_dims=None)
            counted = Counted(policy)
            deployed = ev(TorchPolicy(counted))
            alone = ev(TorchPolicy(policy.actor))
            res.setdefault(step, {})[cfg["seed"]] = {
                "deployed": deployed.successes, "actor_alone": alone.successes,
                "n": deployed.n, "prior_share": counted.prior_won / max(1, counted.steps),
            }  # fmt: skip
        ev.close()
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="an --ibrl run folder, or a sweep of them")
    ap.add_argument("--episodes", type=int, default=100, help="test episodes per seed")
    args = ap.parse_args(argv)
    res = measure(args.root, args.episodes)
    if not res:
        print(f"ibrl_choice: no --ibrl run with saved actors under {args.root}", file=sys.stderr)
        return 2
    print("budget  seeds  deployed            actor alone         alone - deployed [Newcombe]"
          "   prior's action acts (per seed)")  # fmt: skip
    for step in sorted(res):
        g = res[step]
        n = sum(x["n"] for x in g.values())
        k_dep, k_alone = (sum(x[key] for x in g.values()) for key in ("deployed", "actor_alone"))
        (dlo, dhi), (alo, ahi) = wilson_interval(k_dep, n), wilson_interval(k_alone, n)
        lo, hi = newcombe_diff_interval(k_alone, n, k_dep, n)
        shares = " ".join(f"{s}:{x['prior_share']:.2f}" for s, x in sorted(g.items()))
        print(f"{step:>6,}  {len(g):>5}  {k_dep:>4}/{n} [{dlo:.2f}, {dhi:.2f}]  "
              f"{k_alone:>4}/{n} [{alo:.2f}, {ahi:.2f}]  "
              f"{(k_alone - k_dep) / n:+.2f} [{lo:+.2f}, {hi:+.2f}]          {shares}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
