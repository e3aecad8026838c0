"""The online phase: one act/store/update loop that both arms run, and its resumable snapshot.

The arms differ only in what they start from (primed actor and critics, corrections in replay)
and the scratch arm's random warm-up. Every ``eval_interval`` steps the loop evaluates on the
validation seeds and snapshots itself, so an interrupted arm resumes bit-identically.

The env is snapshotted through its public interface only: the RNG state the current episode was
reset from, plus the actions taken since. Resuming resets from that state and replays the
actions, which is exact for any gymnasium env whose randomness flows through ``np_random`` and
whose dynamics are deterministic (checked: the replayed observation must match the saved one).
"""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from hilserl.config import RunConfig
from hilserl.core.evaluate import Evaluator
from hilserl.core.io import RunFileError, atomic_torch_save, safe_torch_load
from hilserl.core.policies import TorchPolicy
from hilserl.core.seeding import seed_sets, stream_seed
from hilserl.experiment.build import check_finite
from hilserl.experiment.errors import Interrupted, NumericalFault
from hilserl.experiment.interventions import INTERVENTIONS_FILE, Intervener, make_intervener
from hilserl.experiment.snapshot import (
    BUDGET,
    check_fingerprint,
    check_state_finite,
    damaged,
    fingerprint,
)
from hilserl.learners.replay import Replay
from hilserl.learners.sac import SAC
from hilserl.tasks import TaskSpec


@dataclass
class ArmResult:
    curve: dict = field(
        default_factory=lambda: {"steps": [], "dist": [], "success_rate": [], "interventions": []}
    )
    best_dist: float = float("inf")
    best_step: int = -1
    best_actor: dict | None = None
    online_best_dist: float = float("inf")  # best after step 0: the online policy, never the prior
    online_best_step: int = -1
    online_best_actor: dict | None = None
    final_actor: dict | None = None
    interventions: int = 0  # expert steps taken online (each one also counts as an online sample)
    episodes: int = 0  # online episodes finished
    iv_episodes: int = 0  # of which the expert drove at least one step
    # the learner's diagnostics, averaged over the env steps since the previous evaluation
    diag: dict = field(default_factory=lambda: {"steps": []})
    # --reward classifier: its claims against the truth per eval interval (``Audit``)
    reward_audit: dict = field(default_factory=dict)
    wall: float = 0.0
    audit: dict | None = None  # the audit's final state (totals, online mistakes); not snapshotted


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


def train_arm(
    arm: str,
    cfg: RunConfig,
    spec: TaskSpec,
    sac: SAC,
    replay: Replay,
    evaluator: Evaluator,
    budget: int,
    learning_starts: int,
    state_path: Path,
    hooks,
    reward=None,
) -> ArmResult:
    """One online arm: act, store, update, and evaluate every ``eval_interval`` steps.

    ``reward``: a ``LearnedReward`` (``--reward classifier``) whose env the arm steps instead of
    the task's; its ``Audit`` is flushed at each evaluation and snapshotted with the arm."""
    env = (
        reward.make_env(cfg.success_radius)
        if reward is not None
        else spec.make_env(cfg.success_radius)
    )
    audit = getattr(env, "audit", None)
    tape = EpisodeTape(env)
    act_dim = env.action_space.shape[0]
    rng = np.random.default_rng(stream_seed(cfg.seed, f"{arm}/warmup"))
    use_iv = cfg.interventions and arm == "hil"
    intervener = (
        make_intervener(cfg, spec, env)
        if use_iv
        else Intervener(cfg.intervene_patience, cfg.intervene_steps, cfg.intervene_min_dist)
    )
    # per online step: did the operator drive, and with what action (gym-hil's is_intervention)
    iv_log: dict[str, list] = {"is_intervention": [], "action": []}
    sparse = cfg.reward in ("classifier", "oracle") or spec.kwargs.get("reward_type") == "sparse"
    res, start = ArmResult(), 0
    policy = TorchPolicy(sac.actor, sac.gen)
    meter = DiagMeter()
    ep_iv = False  # the expert drove in the current episode
    t0 = time.perf_counter()

    def evaluate(step: int) -> None:
        r = evaluator(TorchPolicy(sac.actor))
        c = res.curve
        c["steps"].append(step)
        c["dist"].append(r.mean_dist)
        c["success_rate"].append(r.success_rate)
        c["interventions"].append(res.interventions)
        c.setdefault("episodes", []).append(res.episodes)
        c.setdefault("iv_episodes", []).append(res.iv_episodes)
        means = meter.flush(res.diag, step)
        if audit is not None:
            audit.flush(res.reward_audit, step)
        if r.mean_dist < res.best_dist:  # strict: ties keep the earlier (cheaper) checkpoint
            res.best_dist, res.best_step = r.mean_dist, step
            res.best_actor = copy.deepcopy(sac.actor.state_dict())
        if step > 0 and r.mean_dist < res.online_best_dist:
            res.online_best_dist, res.online_best_step = r.mean_dist, step
            res.online_best_actor = copy.deepcopy(sac.actor.state_dict())
        hooks.on_eval(arm, step, r, diag=means)

    def save(step: int, obs: np.ndarray, done: bool) -> None:
        snap = {
            "fingerprint": fingerprint(cfg),
            "step": step,
            "done": done,
            "obs": torch.as_tensor(obs),
            "sac": sac.state_dict(),
            "replay": replay.state_dict(),
            "env": tape.state(),
            "rng": rng.bit_generator.state,
            "intervener": intervener.state(),
            "iv_log": _log_tensors(iv_log, act_dim),
            "ep_iv": ep_iv,
            "result": dataclasses.asdict(res) | {"wall": res.wall + time.perf_counter() - t0},
            "audit": audit.state() if audit is not None else None,
        }
        snap["result"].pop("audit")
        atomic_torch_save(state_path, snap)

    if cfg.resume and state_path.is_file():
        snap = safe_torch_load(state_path)
        check_fingerprint(snap, cfg, state_path)
        with damaged(state_path):
            sac.load_state_dict(snap["sac"])
            replay.load_state_dict(snap["replay"])
            obs = snap["obs"].numpy()
            tape.restore(snap["env"], obs)
            rng.bit_generator.state = snap["rng"]
            intervener.load(snap["intervener"])
            if "iv_log" in snap:
                iv_log = {k: list(v.numpy()) for k, v in snap["iv_log"].items()}
            ep_iv = bool(snap["ep_iv"])
            res = ArmResult(**snap["result"])
            start = int(snap["step"])
            check_state_finite(sac, state_path)
            if audit is not None:  # after the replay of the episode, which the audit also saw
                audit.load(snap["audit"])
        if snap["done"]:
            intervener.close()
            env.close()
            res.audit = audit.state() if audit is not None else None
            return res
    else:
        obs, _ = tape.reset(seed_sets(cfg)["training"].start)
        evaluate(0)
        save(0, obs, False)

    corr_frac = 0.5 if cfg.symmetric else None
    bar = hooks.progress(arm, budget, start)
    for step in range(start + 1, budget + 1):
        hooks.check_interrupt()
        by_expert = use_iv and intervener.should_intervene()
        if intervener.closed:  # the operator closed the window: keep every step taken so far
            save(step - 1, obs, False)
            intervener.close()
            env.close()
            raise Interrupted("the operator closed the window")
        if by_expert:
            action = np.asarray(intervener.act(obs), dtype=np.float32)
            res.interventions += 1
            ep_iv = True
        elif step <= learning_starts:
            action = rng.uniform(-1.0, 1.0, act_dim).astype(np.float32)
        else:
            action = policy.act(obs[None], deterministic=False)[0]
            if not np.isfinite(action).all():
                raise NumericalFault(f"non-finite action in phase {arm} at step {step}")
        nxt, reward, term, trunc, info = tape.step(action)
        if use_iv:
            iv_log["is_intervention"].append(by_expert)
            iv_log["action"].append(action if by_expert else np.full(act_dim, np.nan, np.float32))
            mark = intervener.mark()  # a person's key: success / failure end it, reset cuts it
            if mark in (1, 2):
                term = True
                reward = 1.0 if mark == 1 and sparse else reward
            elif mark == 3:
                trunc = True
        replay.add(obs, action, reward, nxt, term, trunc)
        if by_expert:  # HIL-SERL keeps intervention data in both buffers
            replay.add_corrections(obs, action, reward, nxt, term, trunc)
        if use_iv:  # the stand-in human watches the scene (classifier mode: not the learner's info)
            seen = env.operator_info if audit is not None else info
            intervener.observe(spec.read_progress(seen), spec.read_metric(seen), by_expert)
        obs = nxt
        if term or trunc:
            obs, _ = tape.reset()
            intervener.reset()
            res.episodes += 1
            res.iv_episodes += int(ep_iv)
            ep_iv = False
        if use_iv:
            last = res.curve["success_rate"][-1] if res.curve["success_rate"] else float("nan")
            intervener.hud(step=step, budget=budget, episode=res.episodes + 1,
                           iv_steps=res.interventions, last_eval=f"{last:.2f} success")  # fmt: skip

        if step > learning_starts:
            bc = cfg.actor_objective == "sac_bc" and replay.n_corr > 0
            batches, corr_batch = replay.sample_utd(cfg.utd, cfg.batch_size, corr_frac, bc)
            for k, batch in enumerate(batches):  # the actor steps on the last one (RLPD)
                last = k == cfg.utd - 1
                info_u = sac.update(batch, last, corr_batch if last else None)
            meter.add(info_u)
        if step % cfg.eval_interval == 0 or step == budget:
            if step > learning_starts:
                check_finite(info_u, arm, step)
            evaluate(step)
            save(step, obs, False)
            bar.update(step - bar.n)
            bar.set_postfix(dist=f"{res.curve['dist'][-1]:.3f}")
        if step in cfg.save_at:
            _save_budget(cfg, arm, step, sac.actor, res)
    bar.close()
    res.final_actor = copy.deepcopy(sac.actor.state_dict())
    save(budget, obs, True)
    res.wall += time.perf_counter() - t0
    res.audit = audit.state() if audit is not None else None
    if use_iv:
        record = _log_tensors(iv_log, act_dim)  # per step: is_intervention, action
        if hasattr(intervener, "log"):
            record["human"] = intervener.log.state()
        atomic_torch_save(Path(cfg.out) / INTERVENTIONS_FILE, record)
    intervener.close()
    env.close()
    return res


def _save_budget(cfg: RunConfig, arm: str, step: int, actor, res: ArmResult) -> None:
    """``--save-at``: the actor now (what a run of this budget ends with) and the
    validation-best so far (what it would report as best), for budget curves."""
    from hilserl.core.policies import actor_checkpoint

    folder = Path(cfg.out) / BUDGET
    folder.mkdir(exist_ok=True)
    atomic_torch_save(
        folder / f"{arm}_step{step}_final.pt",
        actor_checkpoint(actor, cfg, {"online_step": step, "budget": step}),
    )
    best = copy.deepcopy(actor)
    best.load_state_dict(res.best_actor)
    atomic_torch_save(
        folder / f"{arm}_step{step}_best.pt",
        actor_checkpoint(best, cfg, {"online_step": res.best_step, "budget": step}),
    )


def _log_tensors(iv_log: dict, act_dim: int) -> dict:
    acts = np.asarray(iv_log["action"], np.float32).reshape(-1, act_dim)
    return {
        "is_intervention": torch.as_tensor(np.asarray(iv_log["is_intervention"], bool)),
        "action": torch.as_tensor(acts),
    }
