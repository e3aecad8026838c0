"""HIL-SERL's learned reward (issue: the success classifier): training, files, the learner's env,
and runs in classifier mode -- the learner never sees the true reward, and a bad classifier
fails visibly in the metrics."""

import json

import numpy as np
import pytest
import torch

from hilserl import tasks
from hilserl.config import RunConfig
from hilserl.core.io import RunFileError, atomic_torch_save, safe_torch_load
from hilserl.experiment import learned_reward as L
from hilserl.experiment.runner import run
from hilserl.learners import classifier as C
from hilserl.tasks.pusher_push import PusherPushEnv


def _blobs(n=400, seed=0):
    """Two separable clouds: positives around +1 in the first coordinate, negatives around -1."""
    rng = np.random.default_rng(seed)
    label = rng.random(n) < 0.3
    obs = rng.normal(0, 0.3, (n, 4)).astype(np.float32)
    obs[:, 0] += np.where(label, 1.0, -1.0)
    episode = np.arange(n) // 10
    return C.Labelled(obs, label, episode, np.zeros(n, np.int8))


def _params(clf):
    return torch.cat([p.detach().flatten() for p in clf.parameters()])


def test_training_is_deterministic_under_a_seed_and_learns():
    data, cfg = _blobs(), C.ClassifierConfig(hidden=(16,), steps=400, batch_size=64, lr=3e-3)
    a = C.train_classifier(data, cfg, torch.Generator().manual_seed(3))
    b = C.train_classifier(data, cfg, torch.Generator().manual_seed(3))
    c = C.train_classifier(data, cfg, torch.Generator().manual_seed(4))
    assert torch.equal(_params(a), _params(b))
    assert not torch.equal(_params(a), _params(c))
    q = C.quality(a, _blobs(seed=1), 0.75)
    assert q["precision"] > 0.95 and q["recall"] > 0.9 and q["fpr"] < 0.05


def test_quality_counts_and_undefined_ratios():
    data = _blobs(50)
    always = C.SuccessClassifier(4, (4,))
    with torch.no_grad():
        always.net[-1].bias.fill_(50.0)
        always.net[-1].weight.zero_()
    q = C.quality(always, data, 0.75)
    pos = int(data.label.sum())
    assert (q["tp"], q["fp"], q["fn"]) == (pos, 50 - pos, 0) and q["fpr"] == 1.0
    empty = C.quality(always, data.take(~data.label), 0.75)
    assert empty["recall"] is None  # no positives: undefined, and JSON-safe


def test_split_is_by_episode():
    data = _blobs()
    train, held = C.split(data, 0.2, torch.Generator().manual_seed(0))
    assert not set(train.episode) & set(held.episode)
    assert len(held.label) == 80 and len(train.label) + len(held.label) == 400


def test_training_refuses_one_class():
    data = _blobs()
    with pytest.raises(ValueError, match="both positives and negatives"):
        C.train_classifier(data.take(~data.label), C.ClassifierConfig(steps=1), torch.Generator())


def test_checkpoint_round_trip_and_refusals(tmp_path):
    clf = C.SuccessClassifier(4, (8,), torch.Generator().manual_seed(0))
    path = tmp_path / "classifier.pt"
    atomic_torch_save(path, C.classifier_checkpoint(clf, 0.8))
    back, tau = C.load_classifier(path, expect_obs_dim=4)
    x = np.ones((3, 4), np.float32)
    assert tau == 0.8 and np.array_equal(back.prob(x), clf.prob(x))
    with pytest.raises(RunFileError, match="4-d states, the task's are 18-d"):
        C.load_classifier(path, expect_obs_dim=18)
    ck = safe_torch_load(path)
    ck["state_dict"]["net.0.weight"][0, 0] = float("nan")
    atomic_torch_save(path, ck)
    with pytest.raises(RunFileError, match="non-finite"):
        C.load_classifier(path)
    atomic_torch_save(path, {"format": "something-else"})
    with pytest.raises(RunFileError, match="not a hilserl success classifier"):
        C.load_classifier(path)


class _Const(C.SuccessClassifier):
    def __init__(self, p):
        super().__init__(18, (4,))
        self.p = p

    def prob(self, obs):
        obs = np.asarray(obs)
        return self.p if obs.ndim == 1 else np.full(len(obs), self.p)


def test_the_learners_env_gives_only_the_classifiers_reward_and_termination():
    spec = tasks.get("pusher_push_sparse")
    env = L.LearnedReward(spec, _Const(0.9), 0.75).make_env(spec.success_radius)
    assert env.unwrapped.terminate_on_success is False  # true success cannot end an episode
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.zeros(2, np.float32))
    assert (r, term) == (1.0, True)  # said success: rewarded, and the episode ends
    assert set(info) == {"classifier_prob", "predicted_success"}  # nothing of the true success
    assert "is_success" in env.operator_info  # the human stand-in still sees the scene
    assert env.audit.total["fp"] == 1 and env.audit.total["fp_ends"] == 1
    env = L.LearnedReward(spec, _Const(0.1), 0.75).make_env(spec.success_radius)
    env.reset(seed=0)
    assert env.step(np.zeros(2, np.float32))[1:3] == (0.0, False)


def test_classifier_mode_needs_a_task_that_can_run_it(tmp_path):
    with pytest.raises(ValueError, match="no 'sparse' reward"):
        run(RunConfig(env_id="pusher_reach", reward="classifier", smoke=True, out=str(tmp_path)))
    with pytest.raises(ValueError, match="--classifier-extra needs --reward classifier"):
        RunConfig(env_id="pusher_push", classifier_extra=["x"]).validate()
    with pytest.raises(ValueError, match="--reward must be"):
        RunConfig(env_id="pusher_push", reward="shaped").validate()


def _smoke(tmp_path, name, **kw):
    kw = {"reward": "classifier"} | kw
    cfg = RunConfig(env_id="pusher_push_sparse", smoke=True, arms="hil", quiet=True,
                    out=str(tmp_path / name), interventions=True, **kw)  # fmt: skip
    return run(cfg), tmp_path / name


SENTINEL = 12345.0


def test_the_learner_never_sees_the_true_reward(tmp_path, monkeypatch):
    real_step = PusherPushEnv.step

    def poisoned(self, action):  # the env's own reward is a number no classifier gives
        obs, _, term, trunc, info = real_step(self, action)
        return obs, SENTINEL, term, trunc, info

    monkeypatch.setattr(PusherPushEnv, "step", poisoned)
    m, out = _smoke(tmp_path, "clf")
    clf, tau = C.load_classifier(out / "classifier.pt", expect_obs_dim=18)
    snap = safe_torch_load(out / "state" / "hil.pt")
    rp = snap["replay"]
    n_corr, n_on = int(rp["n_corr"]), int(rp["n_online"])
    assert n_corr > 0 and n_on > 0
    data, online_capacity = rp["data"], m["hil_steps"]  # the online region is the last rows
    rows = torch.cat([data[:n_corr], data[data.shape[0] - online_capacity :][:n_on]])
    o, a = 18, 2  # columns: obs, action, reward, next_obs, terminated, truncated
    reward, next_obs = rows[:, o + a], rows[:, o + a + 1 : 2 * o + a + 1]
    assert not (reward == SENTINEL).any()
    # every reward in the replay, corrections' and online, is the classifier's verdict
    assert torch.equal(reward.bool(), torch.as_tensor(clf.prob(next_obs.numpy()) > tau))
    assert m["reward"] == "classifier" and m["classifier"]["tau"] == tau
    # evaluation still judged the true success (the sentinel never reached it either)
    assert m["hil_successes"] <= m["n_pooled"]


def _always(data, cfg, gen, obs_scale=None):
    clf = C.SuccessClassifier(data.obs.shape[1], cfg.hidden, gen, obs_scale)
    with torch.no_grad():
        clf.net[-1].weight.zero_()
        clf.net[-1].bias.fill_(20.0)
    return clf.eval()


def test_the_oracle_control_rewards_the_true_success(tmp_path):
    m, out = _smoke(tmp_path, "oracle", reward="oracle")
    corr = safe_torch_load(out / "corrections.pt")
    rp = safe_torch_load(out / "state" / "hil.pt")["replay"]
    n = corr["obs"].shape[0]
    assert torch.equal(rp["data"][:n, 20].bool(), corr["label"])  # reward column = true labels
    tot = m["classifier"]["online"]["hil"]["total"]
    assert tot["fp"] == tot["fn"] == 0 and m["classifier"]["oracle"] is True


def test_an_always_success_classifier_fails_visibly(tmp_path, monkeypatch):
    monkeypatch.setattr(C, "train_classifier", _always)
    m, out = _smoke(tmp_path, "always")
    c = m["classifier"]
    assert c["heldout"]["fpr"] == 1.0
    tot = c["online"]["hil"]["total"]
    assert tot["pred_ends"] == tot["episodes"] > 0  # every episode ended by the classifier
    assert tot["fp_end_share"] > 0.5
    assert any("false-positive rate" in w for w in c["warnings"])
    assert any("false positives" in w for w in c["warnings"])
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["classifier"]["warnings"] == c["warnings"]


def test_an_always_wrong_classifier_fails_visibly(tmp_path, monkeypatch):
    real = C.train_classifier

    def flipped(data, cfg, gen, obs_scale=None):
        clf = real(data, cfg, gen, obs_scale)
        with torch.no_grad():  # negate the logit: it says success exactly where it is not
            clf.net[-1].weight.neg_()
            clf.net[-1].bias.neg_()
        return clf

    monkeypatch.setattr(C, "train_classifier", flipped)
    m, _ = _smoke(tmp_path, "wrong")
    q = m["classifier"]["heldout"]
    assert q["fpr"] > 0.5 and m["classifier"]["warnings"]


def test_second_round_adds_the_online_mistakes(tmp_path, monkeypatch):
    with monkeypatch.context() as mp:  # a first round that is wrong on every failure state
        mp.setattr(C, "train_classifier", _always)
        _smoke(tmp_path, "round1")
    mistakes = safe_torch_load(tmp_path / "round1" / L.ONLINE_FILE)
    n, out1 = len(mistakes["label"]), tmp_path / "round1"
    assert n > 0 and not mistakes["label"].any()  # false positives, labelled failures
    m2, out2 = _smoke(tmp_path, "round2", classifier_extra=[str(out1)])
    assert m2["classifier"]["data"].get("online", 0) == n
    with pytest.raises(RunFileError, match="has no classifier_online.pt"):
        _smoke(tmp_path, "round3", classifier_extra=[str(tmp_path)])


def test_classifier_run_resumes_and_loads_its_classifier(tmp_path):
    m1, out = _smoke(tmp_path, "resume")
    (out / "metrics.json").unlink()  # as if stopped after the online phase's last snapshot
    cfg = RunConfig(env_id="pusher_push_sparse", reward="classifier", smoke=True, arms="hil",
                    quiet=True, out=str(out), interventions=True, resume=True)  # fmt: skip
    m2 = run(cfg)
    strip = lambda m: {k: v for k, v in m.items() if k != "wall_clock"}  # noqa: E731
    c1, c2 = m1.pop("classifier"), m2.pop("classifier")
    c1.pop("wall_s"), c2.pop("wall_s")
    assert strip(m1) == strip(m2) and c1["heldout"] == c2["heldout"]


def test_render_shows_the_classifier_beside_the_true_success(tmp_path, hilserl_cmd):
    import subprocess

    _, out = _smoke(tmp_path, "render")
    video = tmp_path / "v.mp4"
    args = ["render", "--run", out, "--policy", "hil", "--classifier", "--episodes", "1",
            "--size", "64", "--out", video]  # fmt: skip
    p = subprocess.run([*hilserl_cmd, *map(str, args)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert video.stat().st_size > 0
    p = subprocess.run([*hilserl_cmd, "render", "--classifier", "--out", str(tmp_path / "w.mp4")],
                       capture_output=True, text=True)  # fmt: skip
    assert p.returncode != 0 and "needs --run" in p.stderr and "Traceback" not in p.stderr


def test_online_extra_takes_all_mistakes_or_only_the_false_positives(tmp_path):
    obs = torch.arange(3 * 18, dtype=torch.float32).reshape(3, 18)
    atomic_torch_save(
        tmp_path / L.ONLINE_FILE, {"obs": obs, "label": torch.tensor([True, False, False])}
    )
    every = L.online_extra([tmp_path], 18)
    assert every.label.tolist() == [True, False, False]
    fps = L.online_extra([tmp_path], 18, "false_positives")
    assert fps.label.tolist() == [False, False] and np.array_equal(fps.obs, obs[1:].numpy())
    with pytest.raises(ValueError, match="classifier-extra-kind"):
        RunConfig(env_id="pusher_push", classifier_extra_kind="fn").validate()
