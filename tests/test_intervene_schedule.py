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


def test_a_run_counts_the_online_episodes_that_reach_the_goal(tmp_path):
    """Real push runs: with the expert driving every step of every episode, HIL-SERL's online
    episodes end at the goal (the expert's 0.98+), while scratch's random warm-up never does;
    the count is the true success, cumulative at each evaluation."""
    from eval.ablation import _episode_success
    from hilserl.api import run

    # the eager update: compiling push's preset would cost more than this short run trains
    m = run("pusher_push", tmp_path / "r", corr_episodes=4, prior_steps=100, hil_steps=600,
            scratch_steps=600, learning_starts=599, eval_interval=300, eval_episodes=2,
            test_episodes=2, interventions=True, intervene_mode="episode", intervene_after=0,
            intervene_steps=100, intervene_taper=10**6, quiet=True,
            parallel_arms=False, update="eager")  # fmt: skip
    hil, scratch = m["curves"]["hil"], m["curves"]["scratch"]
    assert hil["episodes"] == scratch["episodes"] == [0, 3, 6]
    assert hil["ep_successes"][0] == 0 and hil["ep_successes"][-1] >= 5
    assert scratch["ep_successes"] == [0, 0, 0]
    assert _episode_success([m]) == (
        (hil["ep_successes"][1], 3),
        (hil["ep_successes"][2] - hil["ep_successes"][1], 3),
    )


def test_episode_success_pools_the_first_and_last_intervals_over_seeds():
    from eval.ablation import _episode_success

    def run(k, n):
        return {"curves": {"hil": {"ep_successes": k, "episodes": n}}}

    runs = [run([0, 2, 5, 9], [0, 4, 8, 12]), run([0, 1, 1, 4], [0, 5, 10, 14])]
    assert _episode_success(runs) == ((3, 9), (7, 8))
    assert _episode_success([*runs, {"curves": {"hil": {"episodes": [0, 3]}}}]) is None


def test_after_zero_hands_the_expert_the_first_step():
    drove = _episode(_iv(after=0, steps=10), length=30)
    assert drove == [True] * 10 + [False] * 20
    assert not any(_episode(_iv(after=0, prob=0.0), length=30))
