"""The classifier's part of a ``--reward classifier`` run (and of its ``oracle`` control): the
data, two training rounds around the prior, the saved classifier, and what metrics.json says of
it (``classifier_metrics``), warnings included.

The prior needs rewards before it exists, so the classifier is trained twice: first on the
corrections and the random rollouts (its labels train the prior), then with the prior's
rollouts added (it gives the online reward). ``--classifier-extra RUN`` adds the states a
finished run's classifier got wrong online, with their true labels: the second round.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hilserl.core.io import RunFileError, safe_torch_load
from hilserl.experiment.learned_reward import (
    ONLINE_FILE,
    LearnedReward,
    claims,
    corrections_labelled,
    online_extra,
    relabel,
    rollouts,
    training_spec,
)
from hilserl.experiment.snapshot import check_fingerprint, fingerprint
from hilserl.learners.classifier import Labelled, SuccessClassifier
from hilserl.tasks import TaskSpec


def saved_info(path: Path, cfg) -> dict:
    """A saved classifier.pt's info, once its fingerprint says it is this run's and the info
    holds what the run reports of it (held-out quality, data counts)."""
    ck = safe_torch_load(path)
    check_fingerprint(ck, cfg, path)
    info = ck.get("info")
    need = {"heldout": ("precision", "recall", "fpr"), "data": ("positives", "negatives")}
    for key, inner in need.items():
        part = info.get(key) if isinstance(info, dict) else None
        if not isinstance(part, dict) or any(k not in part for k in inner):
            raise RunFileError(f"{path} is damaged (its info lacks {key}: "
                               f"{', '.join(inner)}); rerun with --force")  # fmt: skip
    return info


class ClassifierStage:
    """The classifier's part of a run: ``first`` (before the prior), ``second`` (after it);
    ``reward`` is then what the online arms are given. On ``--resume`` a saved classifier.pt
    is loaded (validated) instead of training anew."""

    FILE = "classifier.pt"

    def __init__(self, cfg, spec: TaskSpec, dims, seeds: dict, out: Path, stop=None):
        from hilserl.learners.classifier import ClassifierConfig

        self.cfg, self.spec, self.dims, self.out = cfg, spec, dims, Path(out)
        self.stop = stop  # called every rollout step: raises to stop the run
        self.train_spec = training_spec(spec)
        self.ccfg = ClassifierConfig(steps=cfg.classifier_steps)
        labelling = list(seeds["labelling"])
        half = len(labelling) // 2
        self.random_seeds, self.prior_seeds = labelling[:half], labelling[half:]
        self.info: dict = {"tau": cfg.classifier_tau}
        self.clf: SuccessClassifier | None = None
        self.wall = 0.0
        self.path = self.out / self.FILE
        self.loaded = cfg.resume and self.path.is_file()
        if self.loaded:  # before anything else runs: a foreign or damaged file is refused
            self.saved_info = saved_info(self.path, cfg)
        # the control: the same data, classifier and pipeline, but the true success rewards
        self.oracle = cfg.reward == "oracle"
        self.info["oracle"] = self.oracle

    def _fit(self, data: Labelled, stream: str) -> tuple[SuccessClassifier, dict]:
        from hilserl.core.seeding import torch_gen
        from hilserl.learners.classifier import quality, split, train_classifier

        gen = torch_gen(self.cfg.seed, stream, "cpu")  # the classifier trains on the CPU
        train, held = split(data, self.ccfg.holdout, gen)
        extra = online_extra(
            self.cfg.classifier_extra, self.dims.obs_dim, self.cfg.classifier_extra_kind
        )
        if extra is not None:  # the second round: earlier runs' online mistakes, all to training
            train = Labelled.concat([train, extra])
        clf = train_classifier(train, self.ccfg, gen, self.dims.obs_scale)
        if not all(bool(t.isfinite().all()) for t in clf.state_dict().values()):
            from hilserl.core.errors import NumericalFault

            raise NumericalFault(f"the success classifier ({stream}) has non-finite weights")
        tau = self.cfg.classifier_tau
        q = {"data": train.counts(), "heldout_data": held.counts()}
        return clf, q | {"heldout": quality(clf, held, tau), "train": quality(clf, train, tau)}

    def first(self, corr: dict) -> dict:
        """Corrections + random rollouts -> the first classifier; the corrections relabelled by
        it (for the prior)."""
        if self.loaded:
            return corr  # the prior is loaded from its state, the classifier below
        t = time.perf_counter()
        from hilserl.core.seeding import stream_seed

        rng = np.random.default_rng(stream_seed(self.cfg.seed, "classifier/random"))
        n, radius = self.dims.act_dim, self.cfg.success_radius
        rand = lambda o: rng.uniform(-1, 1, n)  # noqa: E731
        self.random = rollouts(self.train_spec, rand, self.random_seeds, radius, "random", 10**6,
                               self.stop)  # fmt: skip
        self.corr_data = corrections_labelled(corr)
        clf0, q = self._fit(Labelled.concat([self.corr_data, self.random]), "classifier/round0")
        self.info["first"] = q
        self.wall += time.perf_counter() - t
        return relabel(corr, clf0, self.cfg.classifier_tau, self.oracle)

    def second(self, corr: dict, prior) -> dict:
        """+ the prior's rollouts -> the classifier the online phase uses (saved); the
        corrections relabelled by it (for the replay)."""
        from hilserl.core.io import atomic_torch_save
        from hilserl.learners.classifier import classifier_checkpoint, load_classifier

        t = time.perf_counter()
        if self.loaded:
            self.clf, _ = load_classifier(self.path, self.dims.obs_dim)
            self.info |= self.saved_info
        else:
            act, radius = (lambda o: prior.act(o[None])[0]), self.cfg.success_radius
            act.reset = prior.reset  # --chunk: each rollout starts a fresh chunk
            prior_data = rollouts(
                self.train_spec, act, self.prior_seeds, radius, "prior", 2 * 10**6, self.stop
            )
            data = Labelled.concat([self.corr_data, self.random, prior_data])
            self.clf, q = self._fit(data, "classifier/round1")
            self.info |= q
            # the info is plain numbers: it travels in the weights_only checkpoint
            extra = {"info": self.info, "fingerprint": fingerprint(self.cfg)}
            atomic_torch_save(self.path, classifier_checkpoint(
                self.clf, self.cfg.classifier_tau, extra))  # fmt: skip
        self.wall += time.perf_counter() - t
        return relabel(corr, self.clf, self.cfg.classifier_tau, self.oracle)

    @property
    def reward(self) -> LearnedReward:
        return LearnedReward(self.spec, self.clf, self.cfg.classifier_tau, self.oracle)


# a run "fails visibly" past these: its metrics carry the warning and the run prints it
WARN_HELDOUT_FPR = 0.05
WARN_HELDOUT_RECALL = 0.5
WARN_FP_END_SHARE = 0.25


def classifier_metrics(stage: ClassifierStage, results: dict, finals: dict, test_seeds, out: Path
                       ) -> dict:  # fmt: skip
    """metrics.json's ``classifier``: data, held-out quality, the online audit per arm (totals
    and per interval), the final policies' claimed vs true successes on the test seeds, and
    warnings; writes the HIL-SERL arm's online mistakes to ``classifier_online.pt``."""
    from hilserl.core.io import atomic_torch_save

    m = dict(stage.info)
    online = {}
    for arm, r in results.items():
        tot = dict(r.audit["total"]) if r.audit is not None else {}
        ends = tot.get("pred_ends", 0)
        tot["fp_end_share"] = tot["fp_ends"] / ends if ends else None
        tot["fp_end_of_episodes"] = (
            tot["fp_ends"] / tot["episodes"] if tot.get("episodes") else None
        )
        online[arm] = {"total": tot, "curve": r.reward_audit}
    m["online"] = online
    m["test_claims"] = {
        arm: claims(stage.spec, pol, stage.clf, stage.cfg.classifier_tau, test_seeds,
                    stage.cfg.success_radius)
        for arm, pol in finals.items()
    }  # fmt: skip
    warnings = []
    q = m["heldout"] if not stage.oracle else {"fpr": 0.0, "recall": 1.0}  # its verdict is true
    if q["fpr"] is None or q["fpr"] > WARN_HELDOUT_FPR:
        warnings.append(f"held-out false-positive rate {q['fpr']} > {WARN_HELDOUT_FPR}")
    if q["recall"] is None or q["recall"] < WARN_HELDOUT_RECALL:
        warnings.append(f"held-out recall {q['recall']} < {WARN_HELDOUT_RECALL}")
    for arm, o in online.items():
        share = o["total"].get("fp_end_share")
        if share is not None and share > WARN_FP_END_SHARE:
            warnings.append(
                f"{arm}: {share:.0%} of the episodes the classifier ended were false positives "
                "(the learner is rewarded for failures)"
            )
        if o["total"].get("pred_ends", 0) == 0:
            warnings.append(f"{arm}: the classifier never predicted success online (no reward)")
    m["warnings"] = warnings
    if "hil" in results and results["hil"].audit is not None:
        a = results["hil"].audit
        atomic_torch_save(out / ONLINE_FILE, {"obs": a["obs"], "label": a["label"],
                                              "fingerprint": fingerprint(stage.cfg)})  # fmt: skip
    m["wall_s"] = round(stage.wall, 3)
    return m


def summary_line(info: dict) -> str:
    """One line on the classifier the online phase uses."""
    q, d = info["heldout"], info["data"]
    f = lambda v: "n/a" if v is None else f"{v:.3f}"  # noqa: E731
    return (
        f"classifier: {d['positives']} positives, {d['negatives']} negatives; held out: "
        f"precision {f(q['precision'])}, recall {f(q['recall'])}, false-positive rate "
        f"{f(q['fpr'])} (tau {info['tau']})"
        + (" -- oracle: the true success rewards" if info.get("oracle") else "")
    )
