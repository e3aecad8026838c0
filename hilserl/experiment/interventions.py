"""The stand-in human: when to hand control to the expert during online training.

The rule reads the task's progress signal (``TaskSpec.progress``, lower is better), not the graded
metric: on push the puck-goal distance is flat through the whole approach, even under the
expert, so a stall rule on it would misfire.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Intervener:
    """When the policy has not improved the progress signal for ``patience`` consecutive steps
    (and the metric is not already within ``min_dist``), the expert drives for ``steps`` steps,
    then hands back. State resets at every episode start."""

    patience: int
    steps: int
    min_dist: float
    best: float = float("inf")
    stall: int = 0
    left: int = 0

    def reset(self) -> None:
        self.best, self.stall, self.left = float("inf"), 0, 0

    def should_intervene(self) -> bool:
        if self.left > 0:
            self.left -= 1
            return True
        return False

    def observe(self, progress: float, metric: float, was_expert: bool) -> None:
        if progress < self.best - 1e-4:
            self.best, self.stall = progress, 0
        elif not was_expert:
            self.stall += 1
        if self.stall >= self.patience and metric > self.min_dist:
            self.left, self.stall = self.steps, 0

    def state(self) -> dict:
        return {"best": self.best, "stall": self.stall, "left": self.left}

    def load(self, s: dict) -> None:
        self.best, self.stall, self.left = float(s["best"]), int(s["stall"]), int(s["left"])
