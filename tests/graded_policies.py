"""Policies written outside the package, graded as ``--policy tests.graded_policies:X`` (the
tests run from the repo root, which the CLI puts on sys.path)."""

import os

import numpy as np

_actor = None


def from_checkpoint(obs):
    """The actor checkpoint named by $HILSERL_TEST_ACTOR, behind the one-observation interface."""
    global _actor
    if _actor is None:
        from hilserl.core.policies import TorchPolicy, load_actor

        _actor = TorchPolicy(load_actor(os.environ["HILSERL_TEST_ACTOR"]))
    return _actor.act(np.asarray(obs)[None])[0]


class Still:
    """An object with an ``act`` method: never moves."""

    def act(self, obs):
        return np.zeros(2, np.float32)


still = Still()


def nan_at_step_2(obs, _calls=[0]):  # noqa: B006  (a call counter on purpose)
    """NaN from step 2 on, graded on 3 episodes in lockstep (3 calls a step)."""
    _calls[0] += 1
    return np.full(2, np.nan) if _calls[0] > 2 * 3 else np.zeros(2)


def wrong_shape(obs):
    return np.zeros(3)


def raises(obs):
    raise RuntimeError("my policy broke")
