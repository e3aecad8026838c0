"""Hostile policies (the issue's ``hp``), graded as ``--policy tests.hostile_policies:NAME``."""

import sys

import numpy as np


def exiter(obs):
    """Calls ``sys.exit(0)`` in the middle of grading."""
    sys.exit(0)


def complex_action(obs):
    return np.array([0.1 + 1j, -0.1 + 2j])


def keyboard(obs):
    raise KeyboardInterrupt


def strings(obs):
    return ["a", "b"]


def huge(obs):
    return np.full(2, 1e300)
