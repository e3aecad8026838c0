"""The online phase: one act/store/update loop that both arms run, and its resumable snapshot.

``train_arm`` reads as CleanRL's loop does: act (the policy, the warm-up's uniform draw, or the
intervener), step, store, update the critics ``utd`` times (the actor on the last
``actor_utd`` of them), and every ``eval_interval`` steps evaluate on the
validation seeds and snapshot, so an interrupted arm resumes bit-identically. What the loop keeps
besides the learner is ``ArmState``'s.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from hilserl.core.errors import Interrupted, NumericalFault
from hilserl.core.evaluate import Evaluator
from hilserl.core.io import atomic_torch_save, safe_torch_load
from hilserl.core.policies import TorchPolicy, actor_checkpoint
from hilserl.core.seeding import seed_sets, stream_seed
from hilserl.experiment.arms import Arm
from hilserl.experiment.build import check_finite, window_steps
from hilserl.experiment.interventions import INTERVENTIONS_FILE, Mark
from hilserl.experiment.snapshot import (
    BUDGET,
    check_fingerprint,
    check_state_finite,
    damaged,
    fingerprint,
)
from hilserl.experiment.tracking import ArmResult, CheckpointTracker, DiagMeter, EpisodeTape
from hilserl.learners.nstep import NStepStream


def train_arm(arm: Arm, evaluator: Evaluator, hooks) -> ArmResult:
    """One online arm: act, store, update, and evaluate every ``eval_interval`` steps."""
    cfg, sac, replay, iv = arm.cfg, arm.sac, arm.replay, arm.intervener
    st = ArmState(arm, evaluator, hooks)
    obs = st.start()
    if st.done:
        return st.close()
    corr_frac = 0.5 if cfg.symmetric else None
    bar = hooks.progress(arm.name, arm.budget, st.step)
    for step in range(st.step + 1, arm.budget + 1):
        hooks.check_interrupt()
        by_expert = iv.should_intervene()
        if iv.closed:  # the operator closed the window: keep every step taken so far
            st.save(step - 1, obs, False)
            st.close()
            raise Interrupted("the operator closed the window")
        action = st.act(obs, step, by_expert)
        nxt, reward, term, trunc, info = st.tape.step(action)
        reward, term, trunc = st.operator(by_expert, action, reward, term, trunc, info)
        st.store((obs, action, reward, nxt, term, trunc), by_expert)
        obs = st.end_episode(info) if term or trunc else nxt
        st.hud(step)

        if step > arm.learning_starts:
            bc = cfg.actor_objective == "sac_bc" and replay.n_corr > 0
            batches, corr = replay.sample_utd(cfg.utd, cfg.batch_size, corr_frac,
                                              cfg.actor_utd if bc else 0)  # fmt: skip
            first_actor = cfg.utd - cfg.actor_utd  # the actor steps on the last ones (RLPD: 1)
            for k, batch in enumerate(batches):
                j = k - first_actor
                info_u = sac.update(batch, j >= 0, corr[j] if j >= 0 and corr else None)
            st.meter.add(info_u)
        if step % cfg.eval_interval == 0 or step == arm.budget:
            if step > arm.learning_starts:
                check_finite(info_u, arm.name, step)
            st.evaluate(step)
            st.save(step, obs, False)
            bar.update(step - bar.n)
            bar.set_postfix(metric=f"{st.res.curve['metric'][-1]:.3f}")
        if step in cfg.save_at:
            st.save_budget(step)
    bar.close()
    st.tracker.final(arm.policy)
    st.save(arm.budget, obs, True)
    st.res.wall += time.perf_counter() - st.t0
    st.write_interventions()
    return st.close()


class ArmState:
    """What the loop keeps besides the learner: the episode tape, the warm-up RNG, the result
    and its checkpoints, the diagnostics, the per-step intervention log, and the snapshot."""

    def __init__(self, arm: Arm, evaluator: Evaluator, hooks):
        self.arm, self.evaluator, self.hooks = arm, evaluator, hooks
        self.tape = EpisodeTape(arm.env)
        self.act_dim = arm.env.action_space.shape[0]
        self.rng = np.random.default_rng(stream_seed(arm.cfg.seed, f"{arm.name}/warmup"))
        self.policy = TorchPolicy(arm.policy, arm.sac.gen)
        self.res, self.step, self.done = ArmResult(), 0, False
        self.tracker, self.meter = CheckpointTracker(self.res, self.arm.cfg.select), DiagMeter()
        self.audit = getattr(arm.env, "audit", None)  # --reward classifier's claims vs truth
        # per online step: did the operator drive, and with what action (gym-hil's is_intervention)
        self.iv_log: dict[str, list] = {"is_intervention": [], "action": []}
        self.ep_iv = False  # the expert drove in the current episode
        n, chunk = window_steps(arm.cfg), arm.cfg.chunk  # steps awaiting their windows:
        self.nstep = NStepStream(n, arm.cfg.gamma, chunk) if n > 1 else None
        spec, reward = arm.spec, arm.cfg.reward
        self.sparse = (
            reward in ("classifier", "oracle") or spec.kwargs.get("reward_type") == "sparse"
        )
        self.t0 = time.perf_counter()

    # ---- acting and storing ----------------------------------------------------------------
    def act(self, obs: np.ndarray, step: int, by_expert: bool) -> np.ndarray:
        if by_expert:
            self.res.interventions += 1
            self.ep_iv = True
            self.policy.reset()  # --chunk: the policy plans afresh when it is handed back
            return np.asarray(self.arm.intervener.act(obs), dtype=np.float32)
        if step <= self.arm.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.act_dim).astype(np.float32)
        action = self.policy.act(obs[None], deterministic=False)[0]
        if not np.isfinite(action).all():
            raise NumericalFault(f"non-finite action in phase {self.arm.name} at step {step}")
        return action

    def operator(self, by_expert, action, reward, term, trunc, info):
        """Log the step for the intervener, apply a person's key mark (success and failure end
        the episode, reset cuts it), and let the intervener watch the scene."""
        if not self.arm.intervened:
            return reward, term, trunc
        nan = np.full(self.act_dim, np.nan, np.float32)
        self.iv_log["is_intervention"].append(by_expert)
        self.iv_log["action"].append(action if by_expert else nan)
        mark = self.arm.intervener.mark()
        if mark in (Mark.SUCCESS, Mark.FAILURE):
            term = True
            reward = 1.0 if mark == Mark.SUCCESS and self.sparse else reward
        elif mark == Mark.RESET:
            trunc = True
        # the stand-in human watches the scene (classifier mode: not the learner's info)
        seen, spec = self.true_info(info), self.arm.spec
        self.arm.intervener.observe(spec.read_progress(seen), spec.read_metric(seen), by_expert)
        return reward, term, trunc

    def true_info(self, info: dict) -> dict:
        """The env's own info (--reward classifier: the learner's info carries its claims)."""
        return self.arm.env.operator_info if self.audit is not None else info

    def store(self, step: tuple, by_expert: bool) -> None:
        """Into the replay: the step (or, with --n-step N, each N-step window it completes);
        HIL-SERL keeps the expert's in both buffers."""
        for t, expert in self.nstep.push(step, by_expert) if self.nstep else [(step, by_expert)]:
            self.arm.replay.add(*t)
            if expert:
                self.arm.replay.add_corrections(*t)

    def end_episode(self, info: dict) -> np.ndarray:
        success = self.arm.spec.read_success(self.true_info(info), self.arm.cfg.success_radius)
        self.res.ep_successes += int(success)
        obs, _ = self.tape.reset()
        self.arm.intervener.reset()
        self.policy.reset()
        self.res.episodes += 1
        self.res.iv_episodes += int(self.ep_iv)
        self.ep_iv = False
        return obs

    def hud(self, step: int) -> None:
        if self.arm.intervened:
            rates = self.res.curve["success_rate"]
            last = f"{rates[-1] if rates else float('nan'):.2f} success"
            res = self.res
            self.arm.intervener.hud(step=step, budget=self.arm.budget, episode=res.episodes + 1,
                                    iv_steps=res.interventions, last_eval=last)  # fmt: skip

    # ---- evaluation and checkpoints ------------------------------------------------------------
    def evaluate(self, step: int) -> None:
        r = self.evaluator(TorchPolicy(self.arm.policy))
        c, res = self.res.curve, self.res
        c["steps"].append(step)
        c["metric"].append(r.mean_metric)
        c["success_rate"].append(r.success_rate)
        c["interventions"].append(res.interventions)
        c.setdefault("episodes", []).append(res.episodes)
        c.setdefault("iv_episodes", []).append(res.iv_episodes)
        c.setdefault("ep_successes", []).append(res.ep_successes)
        means = self.meter.flush(res.diag, step)
        if self.audit is not None:
            self.audit.flush(res.reward_audit, step)
        self.tracker.observe(step, r.success_rate, r.mean_metric, self.arm.policy)
        self.hooks.on_eval(self.arm.name, step, r, diag=means)

    def save_budget(self, step: int) -> None:
        """``--save-at``: the actor now (what a run of this budget ends with) and the
        validation-best so far (what it would report as best), for budget curves."""
        folder = Path(self.arm.cfg.out) / BUDGET
        folder.mkdir(exist_ok=True)
        actor, cfg = self.arm.policy, self.arm.cfg
        best = _like(actor, self.res.best_actor)
        for which, net, at in (("final", actor, step), ("best", best, self.res.best_step)):
            extra = {"online_step": at, "budget": step}  # actor_checkpoint copies the tensors
            atomic_torch_save(folder / f"{self.arm.name}_step{step}_{which}.pt",
                              actor_checkpoint(net, cfg, extra))  # fmt: skip

    # ---- the snapshot ---------------------------------------------------------------------------
    def start(self) -> np.ndarray:
        """Resume from the arm's snapshot (``--resume``), or reset, evaluate the start, save."""
        arm = self.arm
        if arm.cfg.resume and arm.state_path.is_file():
            return self._restore()
        obs, _ = self.tape.reset(seed_sets(arm.cfg)["training"].start)
        self.evaluate(0)
        self.save(0, obs, False)
        return obs

    def save(self, step: int, obs: np.ndarray, done: bool) -> None:
        arm, res = self.arm, self.res
        snap = {
            "fingerprint": fingerprint(arm.cfg),
            "step": step,
            "done": done,
            "obs": torch.as_tensor(obs),
            "sac": arm.sac.state_dict(),
            "replay": arm.replay.state_dict(),
            "env": self.tape.state(),
            "rng": self.rng.bit_generator.state,
            "intervener": arm.intervener.state(),
            "iv_log": _log_tensors(self.iv_log, self.act_dim),
            "ep_iv": self.ep_iv,
            "nstep": self.nstep.state() if self.nstep else None,
            "chunk": self.policy.state() if self.policy.chunk > 1 else None,
            "result": dataclasses.asdict(res) | {"wall": res.wall + time.perf_counter() - self.t0},
            "audit": self.audit.state() if self.audit is not None else None,
        }
        snap["result"].pop("audit")
        atomic_torch_save(arm.state_path, snap)

    def _restore(self) -> np.ndarray:
        arm, path = self.arm, self.arm.state_path
        snap = safe_torch_load(path)
        check_fingerprint(snap, arm.cfg, path)
        with damaged(path):
            arm.sac.load_state_dict(snap["sac"])
            arm.replay.load_state_dict(snap["replay"])
            obs = snap["obs"].numpy()
            self.tape.restore(snap["env"], obs)
            self.rng.bit_generator.state = snap["rng"]
            arm.intervener.load(snap["intervener"])
            if "iv_log" in snap:
                self.iv_log = {k: list(v.numpy()) for k, v in snap["iv_log"].items()}
            self.ep_iv = bool(snap["ep_iv"])
            if self.nstep:
                self.nstep.load(snap["nstep"])
            if self.policy.chunk > 1:
                self.policy.load(snap["chunk"])
            self.res = ArmResult.from_snapshot(snap["result"])
            self.tracker = CheckpointTracker(self.res, self.arm.cfg.select)
            self.step, self.done = int(snap["step"]), bool(snap["done"])
            check_state_finite(arm.sac, path)
            if self.audit is not None:  # after the replay of the episode, which the audit also saw
                self.audit.load(snap["audit"])
        return obs

    def write_interventions(self) -> None:
        """interventions.pt: per online step, is_intervention and the operator's action."""
        if not self.arm.intervened:
            return
        record = _log_tensors(self.iv_log, self.act_dim)
        if hasattr(self.arm.intervener, "log"):  # a person's session, for --human-replay
            record["human"] = self.arm.intervener.log.state()
        atomic_torch_save(Path(self.arm.cfg.out) / INTERVENTIONS_FILE, record)

    def close(self) -> ArmResult:
        self.res.audit = self.audit.state() if self.audit is not None else None
        self.arm.intervener.close()
        self.arm.env.close()
        return self.res


def _like(actor: torch.nn.Module, state_dict: dict) -> torch.nn.Module:
    shell = copy.deepcopy(actor)
    shell.load_state_dict(state_dict)
    return shell


def _log_tensors(iv_log: dict, act_dim: int) -> dict:
    acts = np.asarray(iv_log["action"], np.float32).reshape(-1, act_dim)
    return {
        "is_intervention": torch.as_tensor(np.asarray(iv_log["is_intervention"], bool)),
        "action": torch.as_tensor(acts),
    }
