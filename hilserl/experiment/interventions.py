"""The stand-in human: when to hand control to the expert during online training.

The rule reads the task's progress signal (``TaskSpec.progress``, lower is better), not the graded
metric: on push the puck-goal distance is flat through the whole approach, even under the
expert, so a stall rule on it would misfire.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, Protocol

from hilserl.core.seeding import stream_seed


class Mark(IntEnum):
    """What an operator's key says of the episode (a script never marks one)."""

    NONE = 0
    SUCCESS = 1  # it ends there, terminated; on a sparse task with reward 1
    FAILURE = 2  # it ends there, terminated
    RESET = 3  # it is cut there, truncated


class Intervening(Protocol):
    """What the online loop asks of whoever may take over: the scripted stand-in, a person in a
    live window (``hilserl.viewing.human``), or nobody (``NoIntervener``)."""

    closed: bool  # a live operator closed the window: the run stops, keeping what it has

    def reset(self) -> None: ...
    def should_intervene(self) -> bool: ...
    def act(self, obs) -> Any: ...
    def observe(self, progress: float, metric: float, was_expert: bool) -> None: ...
    def mark(self) -> Mark: ...
    def hud(self, **status) -> None: ...
    def close(self) -> None: ...
    def state(self) -> dict: ...
    def load(self, s: dict) -> None: ...


@dataclass
class Intervener:
    """When the policy has not improved the progress signal for ``patience`` consecutive steps
    (and the metric is not already below ``min_metric``), the expert drives for ``steps`` steps,
    then hands back. State resets at every episode start."""

    patience: int
    steps: int
    min_metric: float
    best: float = float("inf")
    stall: int = 0
    left: int = 0
    expert: Any = field(default=None, repr=False)  # who drives when it intervenes
    closed = False  # a live operator's window can stop a run; a script never does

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
        if self.stall >= self.patience and metric > self.min_metric:
            self.left, self.stall = self.steps, 0

    def act(self, obs):
        return self.expert.act(obs)

    def mark(self) -> Mark:
        return Mark.NONE  # a script never marks an episode (see hilserl.viewing.human)

    def hud(self, **status) -> None:
        pass

    def close(self) -> None:
        pass

    def state(self) -> dict:
        return {"best": self.best, "stall": self.stall, "left": self.left}

    def load(self, s: dict) -> None:
        self.best, self.stall, self.left = float(s["best"]), int(s["stall"]), int(s["left"])


@dataclass
class EpisodeIntervener(Intervener):
    """HIL-SERL's operators' habit (``--intervene-mode episode``): the policy acts for the first
    ``after`` steps of an episode; then, in an episode drawn with probability ``prob`` tapering
    linearly to 0 over the first ``taper`` online steps, the expert drives for ``steps`` steps
    (through the hard part) and hands back, once per episode (``after`` 0: from the first step).
    Never while the task's metric is already below ``min_metric``. Each episode's draw is a
    function of (seed, episode index), so a resumed run draws what an uninterrupted one does."""

    after: int = 25
    prob: float = 1.0
    taper: int = 10_000
    seed: int = 0
    episode: int = 0
    ep_step: int = 0
    online: int = 0  # online steps observed so far (the taper's clock)
    chosen: bool | None = None  # this episode's draw, made on its first step

    def reset(self) -> None:
        self.episode, self.ep_step, self.left, self.chosen = self.episode + 1, 0, 0, None

    def chance(self) -> float:
        """The probability that the episode starting now gets a takeover."""
        return self.prob * max(0.0, 1.0 - self.online / max(self.taper, 1))

    def should_intervene(self) -> bool:
        if self.chosen is None:  # the episode's first step: its draw
            u = stream_seed(self.seed, f"intervene/episode{self.episode}") / 2.0**63
            self.chosen = u < self.chance()
            if self.chosen and self.after == 0:  # from the first step (no metric seen yet)
                self.left, self.chosen = self.steps, False
        return super().should_intervene()

    def observe(self, progress: float, metric: float, was_expert: bool) -> None:
        self.online += 1
        self.ep_step += 1
        if self.chosen and self.ep_step == self.after and metric > self.min_metric:
            self.left, self.chosen = self.steps, False

    def state(self) -> dict:
        keys = ("left", "episode", "ep_step", "online", "chosen")
        return {k: getattr(self, k) for k in keys}

    def load(self, s: dict) -> None:
        self.left, self.episode, self.ep_step = int(s["left"]), int(s["episode"]), int(s["ep_step"])
        self.online, self.chosen = int(s["online"]), s["chosen"]


class NoIntervener(Intervener):
    """Nobody takes over (the scratch arm, or HIL-SERL without --interventions)."""

    def __init__(self):
        super().__init__(patience=1, steps=0, min_metric=float("inf"))

    def should_intervene(self) -> bool:
        return False


def make_intervener(cfg, spec, env, out: str, seed: int = 0) -> Intervening:
    """The run's intervener: nobody (``--no-interventions``), the scripted stand-in (the task's
    expert behind the stall rule, or on HIL-SERL's per-episode schedule), or a person
    (``--intervener human``: a live window, or ``--human-replay RUN``'s recording). ``cfg``: the
    run config's interventions group; ``seed``: the training seed (the schedule's draws)."""
    if not cfg.interventions:
        return NoIntervener()
    if cfg.intervener != "human":
        common = (cfg.intervene_patience, cfg.intervene_steps, cfg.intervene_min_metric)
        if cfg.intervene_mode == "episode":
            return EpisodeIntervener(*common, expert=spec.make_expert(),
                                     after=cfg.intervene_after, prob=cfg.intervene_prob,
                                     taper=cfg.intervene_taper, seed=seed)  # fmt: skip
        return Intervener(*common, expert=spec.make_expert())
    from pathlib import Path

    from hilserl.core.io import RunFileError, safe_torch_load
    from hilserl.viewing.human import HumanIntervener

    recorded = None
    if cfg.human_replay:
        path = Path(cfg.human_replay) / INTERVENTIONS_FILE
        ck = safe_torch_load(path)
        if not isinstance(ck, dict) or "human" not in ck:
            raise RunFileError(f"{path} holds no recorded human session")
        recorded = ck["human"]
    shot = Path(out) / "viewer.png" if not recorded else None
    return HumanIntervener(env, cfg.human_speed, recorded, shot)


INTERVENTIONS_FILE = "interventions.pt"  # per online step: is_intervention, operator's action
