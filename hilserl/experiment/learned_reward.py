"""HIL-SERL's learned reward, part two: where the classifier's data comes from, and the env the
learner runs in when ``--reward classifier``.

**The learner never reads the task's true success in this mode.** That is enforced by what it is
given, not by care in the loop: the online arms step a ``ClassifierReward`` env, whose ``step``
returns the classifier's reward and termination and an ``info`` holding only the classifier's
output; the env under it is made with its success termination switched off (so an episode
cannot end *because* it succeeded); the corrections' rewards and terminal flags are replaced by
the classifier's before the prior or the replay sees them. The true success is read in three
places only, none of them the learner: the labelling of the classifier's data (the human's
labels), the audit of the classifier's online claims (``Audit``), and evaluation on held-out
seeds, which runs on the task's sparse env where true success ends an episode.

The stand-in human who intervenes (``--interventions``) watches the scene, not the reward: it
reads ``ClassifierReward.operator_info``, the env's own info, as a person at the robot would.

Data (HIL-SERL's recipe): positives are the success states of the corrections (expert episodes
run to the time limit, so the puck sits on the goal for many steps); negatives are their other
states plus rollouts of random actions and of the prior, 2-3x more than the positives. How they
are put together around the prior is ``hilserl.experiment.classifier_stage``.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from hilserl.core.evaluate import begin_episode
from hilserl.core.io import RunFileError, safe_torch_load
from hilserl.learners.classifier import SOURCES, Labelled, SuccessClassifier
from hilserl.tasks import TaskSpec

MISTAKES_CAP = 50_000  # online states the audit keeps where the classifier was wrong
ONLINE_FILE = "classifier_online.pt"  # a run's online mistakes, for a second-round classifier


def training_spec(spec: TaskSpec) -> TaskSpec:
    """The task as the learner runs it in classifier mode: success never ends an episode."""
    if not spec.success_termination:
        raise ValueError(
            f"task {spec.name!r} cannot run --reward classifier: its spec names no "
            "success_termination env argument (the learner's env must not end on true success)"
        )
    return spec.with_(kwargs=dict(spec.kwargs) | {spec.success_termination: False})


def rollouts(spec: TaskSpec, act, seeds, radius: float, source: str, episode0: int, stop=None
             ) -> Labelled:  # fmt: skip
    """Labelled states (each step's next observation and its true success) of ``act(obs)``;
    ``stop()`` is called every step (it raises to stop the run)."""
    env = spec.make_env(radius)
    obs_l, lab_l, ep_l = [], [], []
    for i, s in enumerate(seeds):
        obs, _ = env.reset(seed=int(s))
        begin_episode(act)
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(np.asarray(act(obs), dtype=np.float32))
            obs_l.append(obs)
            lab_l.append(spec.read_success(info, radius))
            ep_l.append(episode0 + i)
            done = term or trunc
            if stop is not None:
                stop()
    env.close()
    n = len(lab_l)
    return Labelled(
        np.asarray(obs_l, np.float32), np.asarray(lab_l, bool), np.asarray(ep_l, np.int64),
        np.full(n, SOURCES.index(source), np.int8),
    )  # fmt: skip


def corrections_labelled(corr: dict) -> Labelled:
    """The corrections' next states with their per-step labels (``corr["label"]``)."""
    n = corr["next_obs"].shape[0]
    ends = ((corr["terminated"] + corr["truncated"]) > 0).numpy() if n else np.zeros(0, bool)
    episode = np.concatenate([[0], np.cumsum(ends)[:-1]]).astype(np.int64) if n else ends
    return Labelled(
        corr["next_obs"].numpy(), corr["label"].bool().numpy(), episode,
        np.full(n, SOURCES.index("corrections"), np.int8),
    )  # fmt: skip


def relabel(corr: dict, clf: SuccessClassifier, tau: float, oracle: bool = False) -> dict:
    """The corrections with the classifier's reward and terminal flags (what the learner sees);
    ``oracle``: with their true labels instead."""
    pred = (
        corr["label"].bool()
        if oracle
        else torch.as_tensor(clf.prob(corr["next_obs"].numpy()) > tau)
    )
    out = dict(corr)
    out["reward"] = pred.float()
    out["terminated"] = pred.to(corr["terminated"].dtype)
    return out


def load_mistakes(path: Path, obs_dim: int) -> tuple[np.ndarray, np.ndarray]:
    """A run's ``classifier_online.pt``, checked: (N, obs_dim) finite states, N labels in
    {0, 1}. Returns (states float32, labels bool)."""
    ck = safe_torch_load(path)
    obs, label = (ck.get("obs"), ck.get("label")) if isinstance(ck, dict) else (None, None)
    if not (torch.is_tensor(obs) and torch.is_tensor(label)):
        raise RunFileError(f"{path} is not a hilserl classifier audit file")
    n = label.shape[0] if label.ndim == 1 else -1
    if obs.ndim == 0 or obs.shape[0] != n or (n and (obs.ndim != 2 or obs.shape[1] != obs_dim)):
        raise RunFileError(f"{path}: states of shape {tuple(obs.shape)} and labels of shape "
                           f"{tuple(label.shape)}; the task's states are {obs_dim}-d")  # fmt: skip
    if obs.is_complex() or not torch.isfinite(obs.double()).all():
        raise RunFileError(f"{path}: non-finite states")
    if n and not bool(((label == 0) | (label == 1)).all()):
        raise RunFileError(f"{path}: labels other than 0 and 1")
    return obs.reshape(n, obs_dim).numpy().astype(np.float32), label.bool().numpy()


def online_extra(run_dirs, obs_dim: int, kind: str = "all") -> Labelled:
    """The states finished runs' classifiers got wrong online, with their true labels (``kind``
    "false_positives": only the failure states they called successes)."""
    parts = []
    for k, d in enumerate(run_dirs):
        path = Path(d) / ONLINE_FILE
        if not path.is_file():
            raise RunFileError(f"--classifier-extra: {d} has no {ONLINE_FILE} (not a finished "
                               "--reward classifier run)")  # fmt: skip
        obs, label = load_mistakes(path, obs_dim)
        if kind == "false_positives":
            obs, label = obs[~label], label[~label]
        if len(label) == 0:
            continue  # that classifier made no mistakes (of that kind) online
        n = len(label)
        # every state its own "episode": they come from many, and all go to training
        ep = np.arange(n, dtype=np.int64) + 10**9 * (k + 1)
        parts.append(Labelled(obs, label, ep, np.full(n, SOURCES.index("online"), np.int8)))
    return Labelled.concat(parts) if parts else None


class Audit:
    """What the classifier claimed online against the true success (the learner never sees it):
    per-step confusion counts, episodes it ended and how many of those on a false positive,
    flushed at each evaluation; and the states it got wrong, for a second round."""

    KEYS = ("tp", "fp", "fn", "tn", "pred_ends", "fp_ends", "episodes")

    def __init__(self):
        self.total = dict.fromkeys(self.KEYS, 0)
        self.interval = dict.fromkeys(self.KEYS, 0)
        self.mistakes_obs: list[np.ndarray] = []
        self.mistakes_label: list[bool] = []

    def step(self, obs: np.ndarray, pred: bool, true: bool, ended: bool) -> None:
        key = ("tp" if true else "fp") if pred else ("fn" if true else "tn")
        for d in (self.total, self.interval):
            d[key] += 1
            d["episodes"] += int(ended)
            d["pred_ends"] += int(pred)
            d["fp_ends"] += int(pred and not true)
        if pred != true and len(self.mistakes_label) < MISTAKES_CAP:
            self.mistakes_obs.append(np.asarray(obs, np.float32))
            self.mistakes_label.append(bool(true))

    def flush(self, curve: dict, step: int) -> None:
        curve.setdefault("steps", []).append(step)
        for k, v in self.interval.items():
            curve.setdefault(k, []).append(v)
        self.interval = dict.fromkeys(self.KEYS, 0)

    def state(self) -> dict:
        obs = np.stack(self.mistakes_obs) if self.mistakes_obs else np.zeros((0, 0), np.float32)
        return {
            "total": dict(self.total),
            "interval": dict(self.interval),
            "obs": torch.as_tensor(obs),
            "label": torch.as_tensor(np.asarray(self.mistakes_label, bool)),
        }

    def load(self, s: dict) -> None:
        self.total = {k: int(s["total"][k]) for k in self.KEYS}
        self.interval = {k: int(s["interval"][k]) for k in self.KEYS}
        self.mistakes_obs = list(s["obs"].numpy()) if s["obs"].numel() else []
        self.mistakes_label = [bool(b) for b in s["label"].tolist()]


class ClassifierReward(gym.Wrapper):
    """The learner's env in classifier mode: reward ``1[p(s') > tau]``, the episode ends on the
    first predicted success (or on the env's own non-success termination, or its time limit),
    and ``info`` holds only ``classifier_prob`` and ``predicted_success``. The env's own info is
    kept in ``operator_info`` for the human stand-in; its reward is dropped."""

    def __init__(self, env: gym.Env, clf: SuccessClassifier, tau: float, spec: TaskSpec,
                 radius: float, oracle: bool = False):  # fmt: skip
        super().__init__(env)
        self.oracle = oracle  # the control: the true success is the verdict
        self.clf, self.tau, self.task, self.radius = clf, float(tau), spec, float(radius)
        self.audit = Audit()
        self.operator_info: dict = {}

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.operator_info = info
        return obs, {}

    def step(self, action):
        obs, _, term, trunc, info = self.env.step(action)
        p = float(self.clf.prob(obs))
        true = self.task.read_success(info, self.radius)
        pred = true if self.oracle else p > self.tau
        self.operator_info = info
        done = bool(term or trunc or pred)
        self.audit.step(obs, pred, true, done)
        return (
            obs,
            float(pred),
            bool(term or pred),
            trunc,
            {
                "classifier_prob": p,
                "predicted_success": pred,
            },
        )


class LearnedReward:
    """What the online arms need of a classifier: a factory for the learner's env."""

    def __init__(self, spec: TaskSpec, clf: SuccessClassifier, tau: float, oracle: bool = False):
        self.spec, self.train_spec = spec, training_spec(spec)
        self.clf, self.tau, self.oracle = clf, float(tau), oracle

    def make_env(self, radius: float) -> ClassifierReward:
        return ClassifierReward(self.train_spec.make_env(radius), self.clf, self.tau, self.spec,
                                radius, self.oracle)  # fmt: skip


def claims(spec: TaskSpec, policy, clf, tau: float, seeds, radius: float) -> dict:
    """The classifier's claims about a policy on held-out seeds, against the truth: episodes it
    would have ended as successes, and how many of them truly were (the final policy's check)."""
    env = LearnedReward(spec, clf, tau).make_env(radius)
    claimed = true_claims = 0
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        begin_episode(policy)
        done = False
        while not done:
            obs, r, term, trunc, _ = env.step(policy.act(obs[None], deterministic=True)[0])
            done = term or trunc
        if r > 0:
            claimed += 1
            true_claims += int(spec.read_success(env.operator_info, radius))
    env.close()
    n = len(seeds)
    return {"episodes": n, "claimed": claimed, "claimed_true": true_claims}
