"""--intervene-mode episode: HIL-SERL's operators' schedule (policy first, one takeover per
episode in a tapering share of episodes), deterministic and resumable."""

import pytest

from hilserl.experiment.interventions import EpisodeIntervener, Intervener


class _Expert:
    def act(self, obs):
        return obs


def _iv(**kw):
    base = {"patience": 5, "steps": 30, "min_metric": 0.03, "expert": _Expert(), "after": 25,
            "prob": 1.0, "taper": 10**9, "seed": 0}  # fmt: skip
    return EpisodeIntervener(**(base | kw))


def _episode(iv, length=100, metric=0.1):
    """Who drove each step of one episode (the loop's order: ask, act, observe), then reset."""
    drove = []
    for _ in range(length):
        e = iv.should_intervene()
        drove.append(e)
        iv.observe(progress=1.0, metric=metric, was_expert=e)
    iv.reset()
    return drove


def test_the_policy_acts_first_then_the_expert_drives_once_and_hands_back():
    drove = _episode(_iv())
    assert drove[:25] == [False] * 25
    assert drove[25:55] == [True] * 30
    assert drove[55:] == [False] * 45


def test_no_takeover_once_the_task_is_done_or_after_the_taper():
    assert not any(_episode(_iv(), metric=0.01))  # already below --intervene-min-metric
    iv = _iv(taper=250)
    counts = [sum(_episode(iv)) for _ in range(6)]  # online steps 0, 100, 200, ... at each start
    assert counts[0] == 30 and counts[3:] == [0, 0, 0]


def test_the_share_of_episodes_follows_prob_and_the_seed():
    iv = _iv(prob=0.4)
    share = sum(any(_episode(iv, length=40)) for _ in range(500)) / 500
    assert share == pytest.approx(0.4, abs=0.06)
    one, again, other = (_iv(prob=0.5, seed=k) for k in (1, 1, 2))
    draws = [[any(_episode(iv, 30)) for _ in range(60)] for iv in (one, again, other)]
    assert draws[0] == draws[1] and draws[0] != draws[2]  # a seed's draws are its own


def _steps(iv, n):
    drove = []
    for _ in range(n):
        drove.append(iv.should_intervene())
        iv.observe(progress=1.0, metric=0.1, was_expert=drove[-1])
    return drove


def test_a_restored_intervener_continues_exactly():
    ref, run = _iv(prob=0.5, taper=3000), _iv(prob=0.5, taper=3000)
    whole = [_episode(ref, 70) for _ in range(20)]
    assert sum(map(any, whole[:6])) >= 1 and any(whole[6][26:30])  # the cut falls in a takeover
    first = [_episode(run, 70) for _ in range(6)]
    half = _steps(run, 28)  # cut mid-episode, mid-takeover
    resumed = _iv(prob=0.5, taper=3000)
    resumed.load(run.state())
    rest = _steps(resumed, 42)
    resumed.reset()
    later = [_episode(resumed, 70) for _ in range(13)]
    assert first + [half + rest] + later == whole


def test_the_stall_rule_is_still_the_default():
    from hilserl.config import RunConfig

    cfg = RunConfig(env_id="pusher_push").resolved()
    assert cfg.intervene_mode == "stall"
    from hilserl import tasks
    from hilserl.experiment.interventions import make_intervener

    cfg = RunConfig(env_id="pusher_push", interventions=True).resolved()
    assert type(make_intervener(cfg.iv, tasks.get("pusher_push"), None, "")) is Intervener
    cfg = RunConfig(env_id="pusher_push", intervene_mode="episode").resolved()
    iv = make_intervener(cfg.iv, tasks.get("pusher_push"), None, "", seed=3)
    assert isinstance(iv, EpisodeIntervener) and (iv.after, iv.seed) == (25, 3)
