"""HIL-SERL's learned reward, part one: a binary success classifier on the state observation.

HIL-SERL trains a classifier on labelled frames (a person marks which states are successes) and
gives online RL its thresholded output as a sparse reward. Here the frames are the task's state
observations, the classifier a small MLP (the networks' obs scale, ReLU, one logit), trained
with binary cross-entropy on balanced batches (half positives, half negatives, because
negatives outnumber positives several times) and judged on a held-out split made by episode,
so that near-identical neighbouring states never sit on both sides of it.

Labels are the human's: here the task's true success at that state, read where the data is
collected, never where the learner runs (``hilserl.experiment.learned_reward``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from hilserl.core.io import RunFileError, load_module
from hilserl.learners.nets import _scale, init_linear_, mlp_trunk

CLASSIFIER_FORMAT = "hilserl-classifier-v1"
SOURCES = ("corrections", "random", "prior", "online")  # where a labelled state came from


class SuccessClassifier(nn.Module):
    """``forward(obs) -> logit`` of P(success | state); ``prob`` for numpy batches or one obs."""

    def __init__(self, obs_dim: int, hidden=(256, 256), gen=None, obs_scale=None):
        super().__init__()
        gen = gen if gen is not None else torch.Generator().manual_seed(0)
        self.register_buffer("obs_scale", _scale(obs_scale, obs_dim))
        trunk, width = mlp_trunk(obs_dim, hidden, "relu", gen)
        head = nn.Linear(width, 1)
        init_linear_(head, gen)
        self.net = nn.Sequential(*trunk, head)
        self.obs_dim, self.hidden = obs_dim, tuple(int(h) for h in hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs / self.obs_scale).squeeze(-1)

    @torch.inference_mode()
    def prob(self, obs: np.ndarray) -> np.ndarray | float:
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        p = torch.sigmoid(self(x)).numpy().astype(np.float64)
        return float(p) if p.ndim == 0 else p


@dataclass
class Labelled:
    """Labelled states: ``obs`` (N, D), ``label`` (N,) bool, ``episode`` (N,) an id shared by the
    states of one episode (the held-out split is by episode), ``source`` (N,) an index into
    ``SOURCES``."""

    obs: np.ndarray
    label: np.ndarray
    episode: np.ndarray
    source: np.ndarray

    @classmethod
    def concat(cls, parts: list[Labelled]) -> Labelled:
        parts = [p for p in parts if len(p.label)]
        return cls(*(np.concatenate([getattr(p, k) for p in parts]) for k in cls.fields()))

    @staticmethod
    def fields() -> tuple[str, ...]:
        return ("obs", "label", "episode", "source")

    def take(self, mask: np.ndarray) -> Labelled:
        return Labelled(*(getattr(self, k)[mask] for k in self.fields()))

    def counts(self) -> dict:
        by = {SOURCES[s]: int((self.source == s).sum()) for s in np.unique(self.source)}
        return {"positives": int(self.label.sum()), "negatives": int((~self.label).sum())} | by


@dataclass(frozen=True)
class ClassifierConfig:
    hidden: tuple[int, ...] = (256, 256)
    steps: int = 3_000
    batch_size: int = 256
    lr: float = 3e-4
    holdout: float = 0.2  # fraction of episodes held out for the quality figures


def quality(clf: SuccessClassifier, data: Labelled, tau: float) -> dict:
    """Precision, recall and false-positive rate of ``prob > tau`` against the labels (None
    where undefined)."""
    pred = clf.prob(data.obs) > tau if len(data.label) else np.zeros(0, bool)
    y = data.label.astype(bool)
    tp, fp = int((pred & y).sum()), int((pred & ~y).sum())
    fn, tn = int((~pred & y).sum()), int((~pred & ~y).sum())
    return {
        "n": int(y.size),
        "positives": int(y.sum()),
        "tp": tp,
        "fp": fp,
        "fn": fn,
        "tn": tn,
        "precision": _ratio(tp, tp + fp),
        "recall": _ratio(tp, tp + fn),
        "fpr": _ratio(fp, fp + tn),
        "accuracy": _ratio(tp + tn, y.size),
    }


def _ratio(a: int, b: int) -> float | None:
    return a / b if b else None  # None, not NaN: it goes into JSON


def split(data: Labelled, fraction: float, gen: torch.Generator) -> tuple[Labelled, Labelled]:
    """(train, held-out) with ``fraction`` of the episodes held out (by episode id)."""
    episodes = np.unique(data.episode)
    order = torch.randperm(len(episodes), generator=gen, device=gen.device).cpu().numpy()
    held = set(episodes[order[: int(round(fraction * len(episodes)))]].tolist())
    mask = np.isin(data.episode, list(held))
    return data.take(~mask), data.take(mask)


def train_classifier(
    data: Labelled, cfg: ClassifierConfig, gen: torch.Generator, obs_scale=None
) -> SuccessClassifier:
    """BCE on balanced batches (half positives, half negatives), Adam; deterministic in ``gen``."""
    y = torch.as_tensor(data.label.astype(bool))
    x = torch.as_tensor(data.obs, dtype=torch.float32)
    pos, neg = torch.nonzero(y).squeeze(1), torch.nonzero(~y).squeeze(1)
    if len(pos) == 0 or len(neg) == 0:
        raise ValueError(
            f"the classifier needs both positives and negatives, got {len(pos)} and {len(neg)} "
            "(do the corrections reach the task's success?)"
        )
    clf = SuccessClassifier(x.shape[1], cfg.hidden, gen, obs_scale)
    opt = torch.optim.Adam(clf.parameters(), lr=cfg.lr)
    half = cfg.batch_size // 2
    target = torch.cat([torch.ones(half), torch.zeros(cfg.batch_size - half)])
    for _ in range(cfg.steps):
        ip = pos[torch.randint(len(pos), (half,), generator=gen, device=gen.device)]
        ineg = neg[
            torch.randint(len(neg), (cfg.batch_size - half,), generator=gen, device=gen.device)
        ]
        loss = F.binary_cross_entropy_with_logits(clf(x[torch.cat([ip, ineg])]), target)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return clf.eval()


def classifier_checkpoint(clf: SuccessClassifier, tau: float, extra: dict | None = None) -> dict:
    """Tensors and plain metadata only (loadable with ``weights_only``)."""
    return {
        "format": CLASSIFIER_FORMAT,
        "obs_dim": clf.obs_dim,
        "hidden": list(clf.hidden),
        "tau": float(tau),
        "state_dict": {k: v.detach().cpu().clone() for k, v in clf.state_dict().items()},
        **(extra or {}),
    }


def load_classifier(
    path: str | Path, expect_obs_dim: int | None = None
) -> tuple[SuccessClassifier, float]:
    """``(classifier, tau)`` from ``classifier_checkpoint`` output, refusing foreign, mismatched
    or non-finite files with one line."""

    def check(ck: dict) -> None:
        if expect_obs_dim is not None and ck.get("obs_dim") != expect_obs_dim:
            raise RunFileError(f"{path} classifies {ck.get('obs_dim')}-d states, the task's "
                               f"are {expect_obs_dim}-d")  # fmt: skip
        try:
            tau = float(ck["tau"])
        except (KeyError, TypeError, ValueError):
            raise RunFileError(f"{path}: no valid threshold tau") from None
        if not 0 < tau < 1:
            raise RunFileError(f"{path}: threshold tau {tau} is not in (0, 1)")

    def build(ck: dict) -> SuccessClassifier:
        return SuccessClassifier(int(ck["obs_dim"]), tuple(ck["hidden"]))

    clf, ck = load_module(path, CLASSIFIER_FORMAT, "success classifier", build, check)
    return clf, float(ck["tau"])
