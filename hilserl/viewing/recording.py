"""Rerun recording of a run: prior losses, eval curves, final rates and eval-rollout arms.

``RerunRecorder`` owns one ``rerun.RecordingStream`` (application id ``hilserl``) that streams to a
``.rrd`` file; nothing touches rerun's global or thread-default recording, so several recorders
(or tests) can run in one process. Open the file with ``rerun serl.rrd``.

Entity paths and timelines:

    prior/critic_loss, prior/actor_loss          Scalars      timeline prior_step
    eval/{arm}/distance, eval/{arm}/success_rate  Scalars      timeline online_step
    final/{arm}/success_rate                      Scalars      static (or online_step if given)
    final/summary                                 TextDocument static, markdown table
    arm/{arm}/links                               LineStrips3D timeline rollout_frame
    arm/{arm}/target, fingertip, puck (push)      Points3D     timeline rollout_frame

A rerun stream's time cursor is sticky (every ``set_time`` applies to all later logs on the
thread), so each method clears it first: a prior loss never carries a stale ``online_step``.
Rerun adds its own ``log_time`` timeline to every row.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import rerun as rr
from rerun.chunk import RrdReader

from hilserl.core.evaluate import begin_episode

__all__ = ["APPLICATION_ID", "RerunRecorder", "arm_positions", "read_entity_paths"]

APPLICATION_ID = "hilserl"

# colours of assets/pusher_reach.xml, so the 3D view reads like the video
_LINK_RGB = (51, 115, 179)
_TIP_RGB = (26, 191, 77)
_TARGET_RGB = (230, 38, 38)
_LINK_RADIUS = 0.01  # capsule radius in the MJCF (m)
_TIP_RADIUS = 0.01
_TARGET_RADIUS = 0.009
_PUCK_RGB = (230, 160, 40)
_PUCK_RADIUS = 0.02


def arm_positions(env: Any) -> dict[str, np.ndarray]:
    """World positions (3,) of the shoulder, elbow, fingertip and target (reach's ``target`` or
    push's ``goal`` body) of an arm task, and of the ``puck`` where there is one.

    Reads body and site frames, which are current after ``reset`` and ``step`` (the env refreshes
    the kinematics); ``env`` may be wrapped.
    """
    data, model = env.unwrapped.data, env.unwrapped.model
    pos = {
        "shoulder": data.body("body0").xpos.copy(),
        "elbow": data.body("body1").xpos.copy(),
        "fingertip": data.site("fingertip").xpos.copy(),
    }
    for key, names in (("target", ("target", "goal")), ("puck", ("puck",))):
        for name in names:
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) >= 0:
                pos[key] = data.body(name).xpos.copy()
                break
    return pos


class RerunRecorder:
    """Streams a run's figures to a ``.rrd`` file; use as a context manager or call ``close()``."""

    def __init__(self, path: str | os.PathLike, recording_id: str | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
        self._rec.save(self.path)  # must precede the first log, or those rows go to a buffer
        self._closed = False

    # ---- training curves --------------------------------------------------------------------
    def _at(self, timeline: str, step: int) -> rr.RecordingStream:
        if self._closed:
            raise RuntimeError(f"recorder for {self.path} is closed")
        self._rec.reset_time()
        self._rec.set_time(timeline, sequence=int(step))
        return self._rec

    def log_prior(self, step: int, critic_loss: float, actor_loss: float) -> None:
        rec = self._at("prior_step", step)
        rec.log("prior/critic_loss", rr.Scalars(float(critic_loss)))
        rec.log("prior/actor_loss", rr.Scalars(float(actor_loss)))

    def log_eval(self, arm: str, step: int, dist: float, success_rate: float) -> None:
        rec = self._at("online_step", step)
        # a list of parts is escaped by rerun, so an arm name cannot add path levels
        rec.log(["eval", arm, "distance"], rr.Scalars(float(dist)))
        rec.log(["eval", arm, "success_rate"], rr.Scalars(float(success_rate)))

    def log_diag(self, arm: str, step: int, diag: Mapping[str, float]) -> None:
        """The online learner's diagnostics (means since the previous evaluation)."""
        rec = self._at("online_step", step)
        for k, v in diag.items():
            rec.log(["train", arm, k], rr.Scalars(float(v)))

    def log_final(self, rates: Mapping[str, float], step: int | None = None) -> None:
        """Final success rate per arm (static, or at ``online_step = step``) and a summary table."""
        if step is None:
            if self._closed:
                raise RuntimeError(f"recorder for {self.path} is closed")
            rec, static = self._rec, True
        else:
            rec, static = self._at("online_step", step), False
        for arm, rate in rates.items():
            rec.log(["final", arm, "success_rate"], rr.Scalars(float(rate)), static=static)
        table = "\n".join(f"| {arm} | {float(rate):.3f} |" for arm, rate in rates.items())
        summary = f"| arm | final success rate |\n| --- | --- |\n{table}\n"
        rec.log(
            "final/summary",
            rr.TextDocument(summary, media_type=rr.MediaType.MARKDOWN),
            static=static,
        )

    # ---- the arm ----------------------------------------------------------------------------
    def log_arm(self, arm: str, step: int, positions: Mapping[str, Any]) -> None:
        """One rollout frame: ``positions`` has ``shoulder``, ``elbow``, ``fingertip``, ``target``
        (3-vectors, metres), as ``arm_positions`` returns."""
        rec = self._at("rollout_frame", step)
        chain = np.stack([positions[k] for k in ("shoulder", "elbow", "fingertip")]).astype(
            np.float32
        )
        rec.log(
            ["arm", arm, "links"],
            rr.LineStrips3D([chain], radii=_LINK_RADIUS, colors=_LINK_RGB),
        )
        rec.log(
            ["arm", arm, "fingertip"],
            rr.Points3D([positions["fingertip"]], radii=_TIP_RADIUS, colors=_TIP_RGB),
        )
        rec.log(
            ["arm", arm, "target"],
            rr.Points3D([positions["target"]], radii=_TARGET_RADIUS, colors=_TARGET_RGB),
        )
        if "puck" in positions:
            rec.log(
                ["arm", arm, "puck"],
                rr.Points3D([positions["puck"]], radii=_PUCK_RADIUS, colors=_PUCK_RGB),
            )

    def log_rollout(self, arm: str, env: Any, policy: Any, seed: int) -> float:
        """Run one deterministic episode of ``policy`` on ``env`` from ``reset(seed=seed)``, log
        every frame (the reset state is frame 0) and return the final distance."""
        obs, info = env.reset(seed=int(seed))
        begin_episode(policy)
        frame, dist = 0, float(info.get("distance", np.nan))
        self.log_arm(arm, frame, arm_positions(env))
        done = False
        while not done:
            action = np.asarray(policy.act(obs, deterministic=True), dtype=np.float32)
            obs, _, terminated, truncated, info = env.step(action.reshape(env.action_space.shape))
            frame, done = frame + 1, terminated or truncated
            dist = float(info.get("distance", np.nan))
            self.log_arm(arm, frame, arm_positions(env))
        return dist

    # ---- lifetime ---------------------------------------------------------------------------
    def close(self) -> None:
        """Flush and finalise the file (footer written); idempotent."""
        if self._closed:
            return
        self._rec.flush()
        self._rec.disconnect()
        self._closed = True

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_entity_paths(rrd_path: str | os.PathLike) -> set[str]:
    """Entity paths with data in the first recording of an ``.rrd`` file, without the leading
    ``/`` and without rerun's own ``__`` entities (``__properties``)."""
    paths = {chunk.entity_path.lstrip("/") for chunk in RrdReader(rrd_path).stream()}
    return {p for p in paths if not p.startswith("__")}
