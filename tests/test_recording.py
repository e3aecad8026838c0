"""Rerun recording: the .rrd file reads back with the promised entities and timelines."""

from __future__ import annotations

import pytest
from rerun.chunk import RrdReader

from hilserl.tasks.pusher_reach import MAX_EPISODE_STEPS as EPISODE_STEPS
from hilserl.tasks.pusher_reach import SPEC
from hilserl.viewing.recording import (
    APPLICATION_ID,
    RerunRecorder,
    arm_positions,
    read_entity_paths,
)
from scripted_expert import ScriptedExpert

ARMS = ("hil", "scratch")


@pytest.fixture(scope="module")
def rrd(tmp_path_factory):
    path = tmp_path_factory.mktemp("rrd") / "serl.rrd"
    env = SPEC.make_env()
    try:
        with RerunRecorder(path) as rec:
            for step in range(3):
                rec.log_prior(step, critic_loss=1.0 / (step + 1), actor_loss=-0.1 * step)
            for arm in ARMS:
                for step in (0, 500, 1000):
                    rec.log_eval(arm, step, dist=0.1, success_rate=0.5)
            final = rec.log_rollout("hil", env, ScriptedExpert(), seed=5)
            rec.log_final({"hil": 0.9, "scratch": 0.3})
    finally:
        env.close()
    return path, final


def _chunks(path):
    """entity path -> (timelines, rows, static) over the file's chunks."""
    out: dict[str, tuple[set[str], int, bool]] = {}
    for chunk in RrdReader(path).stream():
        timelines, rows, static = out.get(chunk.entity_path.lstrip("/"), (set(), 0, True))
        out[chunk.entity_path.lstrip("/")] = (
            timelines | set(chunk.timeline_names),
            rows + chunk.num_rows,
            static and chunk.is_static,
        )
    return out


def test_entity_paths(rrd):
    path, _ = rrd
    expected = {"prior/critic_loss", "prior/actor_loss", "final/summary"}
    for arm in ARMS:
        expected |= {f"eval/{arm}/distance", f"eval/{arm}/success_rate"}
        expected |= {f"final/{arm}/success_rate"}
    expected |= {"arm/hil/links", "arm/hil/target", "arm/hil/fingertip"}
    assert read_entity_paths(path) == expected


def test_one_recording_of_this_application(rrd):
    path, _ = rrd
    (recording,) = RrdReader(path).recordings()
    assert recording.application_id == APPLICATION_ID


def test_timelines_do_not_leak_between_methods(rrd):
    path, _ = rrd
    chunks = _chunks(path)
    assert chunks["prior/critic_loss"][0] - {"log_time"} == {"prior_step"}
    assert chunks["eval/scratch/distance"][0] - {"log_time"} == {"online_step"}
    assert chunks["arm/hil/links"][0] - {"log_time"} == {"rollout_frame"}
    assert chunks["final/hil/success_rate"][2]  # static


def test_rollout_logs_every_frame(rrd):
    path, final = rrd
    chunks = _chunks(path)
    assert chunks["prior/actor_loss"][1] == 3
    assert chunks["eval/hil/success_rate"][1] == 3
    for part in ("links", "target", "fingertip"):
        assert chunks[f"arm/hil/{part}"][1] == EPISODE_STEPS + 1  # reset state + one per step
    assert final < 0.01  # the expert's episode, as logged


def test_arm_positions_match_the_env():
    env = SPEC.make_env()
    env.reset(seed=2)
    pos = arm_positions(env)
    assert pos["fingertip"][:2] == pytest.approx(env.unwrapped.fingertip())
    assert pos["target"][:2] == pytest.approx(env.unwrapped.target())
    assert float(((pos["elbow"] - pos["shoulder"]) ** 2).sum() ** 0.5) == pytest.approx(0.10)
    env.close()


def test_closed_recorder_refuses_logs(tmp_path):
    rec = RerunRecorder(tmp_path / "x.rrd")
    rec.close()
    rec.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        rec.log_prior(0, 0.0, 0.0)
