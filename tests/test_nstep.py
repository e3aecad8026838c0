"""--n-step N: windows of up to N steps whose one-step target is the N-step target."""

import numpy as np
import pytest
import torch

from hilserl.config import RunConfig
from hilserl.experiment.snapshot import fingerprint
from hilserl.learners.nstep import NStepStream, episodes_to_windows, window

G = 0.9


def _episode(T: int, end: str = "trunc", seed: int = 0):
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(T + 1, 3)).astype(np.float32)
    steps = []
    for t in range(T):
        last = t == T - 1
        steps.append((obs[t], rng.normal(size=2).astype(np.float32), float(rng.normal()),
                      obs[t + 1], last and end == "term", last and end == "trunc"))  # fmt: skip
    return steps


def _target(row, v_next: float) -> float:
    """The one-step target every learner computes: r + gamma (1 - d) V(s')."""
    _, _, r, _, d, _ = row
    return r + G * (1.0 - d) * v_next


def test_a_window_is_the_k_step_target():
    steps = _episode(6, "trunc")
    row = window(steps[:3], G)
    expect = sum(G**i * steps[i][2] for i in range(3))
    assert row[2] == pytest.approx(expect)
    assert np.array_equal(row[3], steps[2][3])  # bootstraps from s_{t+3}
    assert _target(row, 2.0) == pytest.approx(expect + G**3 * 2.0)


def test_a_window_stops_at_a_true_end_and_does_not_bootstrap():
    steps = _episode(2, "term")
    row = window(steps, G)  # 2 steps, the second a true end
    assert row[4] == 1.0 and _target(row, 123.0) == pytest.approx(steps[0][2] + G * steps[1][2])


def test_one_step_windows_are_the_transitions_themselves():
    steps = _episode(5)
    for s in steps:
        w = window([s], G)
        assert w[2] == s[2] and w[4] == 0.0 and np.array_equal(w[3], s[3])
    cols = {"obs": torch.zeros(3, 1)}
    assert episodes_to_windows(cols, 1, G) is cols


def test_the_stream_gives_the_windows_of_the_whole_episode_and_resumes_exactly():
    steps = _episode(7, "trunc") + _episode(4, "term", seed=1)
    keys = ("obs", "action", "reward", "next_obs", "terminated", "truncated")
    cols = {k: torch.as_tensor(np.asarray([s[j] for s in steps], np.float32))
            for j, k in enumerate(keys)}  # fmt: skip
    whole = episodes_to_windows(cols, 3, G)
    stream, out = NStepStream(3, G), []
    for i, s in enumerate(steps):
        if i == 5:  # a snapshot and a restore in the middle of a window changes nothing
            st = stream.state()
            stream = NStepStream(3, G)
            stream.load(st)
        out += [w for w, _ in stream.push(s, tag=i)]
    assert len(out) == len(steps) and not stream.pending
    got = torch.as_tensor(np.asarray([w[2] for w in out], np.float32))
    assert torch.allclose(got, whole["reward"]) and (whole["terminated"][-1] == 1.0)
    d = whole["terminated"][:5]  # full 3-step windows inside the first episode
    assert torch.allclose(1 - d, torch.full_like(d, G**2))


def test_n_step_1_is_the_old_run():
    """n_step=1 hashes as a config from before the flag: the same run, resumable."""
    a = RunConfig(env_id="pusher_push").resolved()
    assert a.n_step == 1
    import dataclasses

    d = dataclasses.asdict(a)
    d.pop("n_step")
    assert fingerprint(a) == fingerprint(RunConfig(**d).resolved())


def test_an_n_step_run_learns_end_to_end(tmp_path):
    from hilserl.api import run

    m = run("pusher_push", tmp_path / "n3", smoke=True, quiet=True, n_step=3, arms="hil",
            parallel_arms=False)  # fmt: skip
    assert np.isfinite(m["hil_final_metric"])
