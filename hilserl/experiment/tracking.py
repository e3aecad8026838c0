"""What the online loop keeps besides the learner: the episode tape that makes an arm resume
exactly, the learner's diagnostics between evaluations, and the checkpoints it reports.

The env is snapshotted through its public interface only: the RNG state the current episode was
reset from, plus the actions taken since. Resuming resets from that state and replays the
actions, which is exact for any gymnasium env whose randomness flows through ``np_random`` and
whose dynamics are deterministic (checked: the replayed observation must match the saved one).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
import torch

from hilserl.core.io import RunFileError


@dataclass
class ArmResult:
    """One arm's record (its fields are the snapshot's ``result``: keep them readable)."""

    curve: dict = field(
        default_factory=lambda: {"steps": [], "metric": [], "success_rate": [], "interventions": []}
    )
    best_metric: float = float("inf")
    best_step: int = -1
    best_success: float = -1.0  # its validation success rate (--select success)
    best_actor: dict | None = None
    online_best_metric: float = float(
        "inf"
    )  # best after step 0: the online policy, never the prior
    online_best_step: int = -1
    online_best_success: float = -1.0
    online_best_actor: dict | None = None
    final_actor: dict | None = None
    interventions: int = 0  # expert steps taken online (each one also counts as an online sample)
    episodes: int = 0  # online episodes finished
    iv_episodes: int = 0  # of which the expert drove at least one step
    ep_successes: int = 0  # of which ended at the task's success (whoever drove; the true one)
    # the learner's diagnostics, averaged over the env steps since the previous evaluation
    diag: dict = field(default_factory=lambda: {"steps": []})
    # --reward classifier: its claims against the truth per eval interval (``Audit``)
    reward_audit: dict = field(default_factory=dict)
    wall: float = 0.0
    audit: dict | None = None  # the audit's final state (totals, online mistakes); not snapshotted

    @classmethod
    def from_snapshot(cls, d: dict) -> ArmResult:
        """A snapshot's ``result``, also one saved before ``dist`` was renamed ``metric``."""
        d = {k.replace("_dist", "_metric"): v for k, v in d.items()}
        d["curve"] = {("metric" if k == "dist" else k): v for k, v in d["curve"].items()}
        return cls(**d)


class CheckpointTracker:
    """The checkpoints an arm reports, chosen on the validation seeds: the best (the prior's
    step 0 included), the online best (after step 0), and the final one. By ``metric``: the
    lower mean metric wins; by ``success``: the higher success rate, the metric breaking ties.
    Ties keep the earlier, cheaper checkpoint. State lives in the ``ArmResult``."""

    def __init__(self, res: ArmResult, select: str = "metric"):
        self.res, self.by_success = res, select == "success"

    def _key(self, success_rate: float, metric: float) -> tuple:
        return (-success_rate, metric) if self.by_success else (metric,)

    def observe(self, step: int, success_rate: float, metric: float, actor) -> None:
        r, key = self.res, self._key(success_rate, metric)
        if key < self._key(r.best_success, r.best_metric):
            r.best_metric, r.best_success, r.best_step = metric, success_rate, step
            r.best_actor = copy.deepcopy(actor.state_dict())
        if step > 0 and key < self._key(r.online_best_success, r.online_best_metric):
            r.online_best_metric, r.online_best_success = metric, success_rate
            r.online_best_step = step
            r.online_best_actor = copy.deepcopy(actor.state_dict())

    def final(self, actor: torch.nn.Module) -> None:
        self.res.final_actor = copy.deepcopy(actor.state_dict())


DIAG_KEYS = {
    "losses/critic": "critic_loss",
    "charts/q_mean": "q_mean",
    "losses/actor": "actor_loss",
    "charts/entropy": "entropy",
    "charts/alpha": "alpha",
    "charts/bc_weight": "bc_weight",
}


class DiagMeter:
    """Running sums of the update's diagnostics (tensors: no host sync until ``flush``)."""

    def __init__(self):
        self.sums: dict = {}
        self.keys: tuple = ()
        self.vec: torch.Tensor | None = None  # the sums of ``keys``, one add per step
        self.n = 0

    def _fold(self) -> None:
        for i, k in enumerate(self.keys):
            name = DIAG_KEYS[k]
            self.sums[name] = self.sums[name] + self.vec[i] if name in self.sums else self.vec[i]
        self.keys, self.vec = (), None

    def add(self, info: dict) -> None:
        keys = tuple(k for k in DIAG_KEYS if k in info)
        # float64 sums: no rounding drift over an interval
        v = torch.stack([info[k].detach().reshape(()) for k in keys]).double()
        if keys != self.keys:
            self._fold()
            self.keys, self.vec = keys, v
        else:
            self.vec += v
        self.n += 1

    def flush(self, diag: dict, step: int) -> dict | None:
        if self.n == 0:
            return None
        self._fold()
        means = {k: float(v) / self.n for k, v in self.sums.items()}
        diag["steps"].append(step)
        for k, v in means.items():
            diag.setdefault(k, []).append(v)
        self.sums, self.n = {}, 0
        return means


class EpisodeTape:
    """Where the current episode came from (a seed, or the RNG state before ``reset()``) and the
    actions taken in it: enough to rebuild the env's state through its public API."""

    def __init__(self, env):
        self.env = env
        self.start: dict = {}
        self.actions: list[np.ndarray] = []

    def reset(self, seed: int | None = None):
        if seed is not None:
            self.start = {"seed": int(seed)}
        else:
            self.start = {"rng": copy.deepcopy(self.env.unwrapped.np_random.bit_generator.state)}
        self.actions = []
        return self.env.reset(seed=seed)

    def step(self, action):
        self.actions.append(np.array(action, dtype=np.float32))
        return self.env.step(action)

    def state(self) -> dict:
        acts = np.stack(self.actions) if self.actions else np.zeros((0, 0), np.float32)
        return {"start": self.start, "actions": torch.as_tensor(acts)}

    def restore(self, s: dict, expect_obs: np.ndarray) -> None:
        start = s["start"]
        if "seed" in start:
            obs, _ = self.reset(int(start["seed"]))
        else:
            self.env.reset(seed=0)  # makes the Generator whose state is set next
            self.env.unwrapped.np_random.bit_generator.state = start["rng"]
            obs, _ = self.reset()
        for a in s["actions"].numpy():
            obs = self.step(a)[0]
        if not np.array_equal(obs, expect_obs):
            raise RunFileError(
                "cannot resume exactly: replaying the saved episode did not reproduce its "
                "observation (is the env deterministic under a seed?)"
            )
