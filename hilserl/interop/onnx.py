"""A trained actor out of the project: its deterministic action as an ONNX graph.

The graph takes a float32 batch of raw observations ``obs`` (N, obs_dim), observation scaling
included, and returns ``action`` (N, act_dim) = tanh(mean), the action every hilserl evaluation
grades. Export is checked against the torch actor before the file is kept (``pip install
'hilserl[onnx]'``: onnx for the export, onnxruntime for the check and for grading the file).
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from hilserl.core.io import atomic_write_bytes
from hilserl.learners.nets import Actor

TOLERANCE = 1e-5  # max abs difference against the torch actor, on VERIFY_N observations
VERIFY_N = 1_000


class DeterministicActor(nn.Module):
    def __init__(self, actor: Actor):
        super().__init__()
        self.actor = actor

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.actor.deterministic(obs)  # a residual's base, IBRL's choice included


def _require():
    try:
        import onnx  # noqa: F401
        import onnxruntime  # noqa: F401
    except ImportError:
        raise OSError(
            "ONNX export needs onnx and onnxruntime: pip install 'hilserl[onnx]'"
        ) from None


def to_onnx_bytes(actor: Actor) -> bytes:
    if getattr(actor, "chunk", 1) > 1:
        raise ValueError(
            f"this actor emits {actor.chunk}-step chunks (--chunk), run open-loop by "
            "hilserl's TorchPolicy; ONNX export covers single-step actors"
        )
    _require()
    module = DeterministicActor(actor.cpu().eval())
    buf = io.BytesIO()
    with warnings.catch_warnings():
        # the TorchScript exporter: the torch.export one needs onnxscript besides onnx
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module,
            (torch.zeros(1, actor.obs_dim),),
            buf,
            input_names=["obs"],
            output_names=["action"],
            dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}},
            dynamo=False,
        )
    return buf.getvalue()


def max_abs_difference(actor: Actor, model: bytes, obs: np.ndarray) -> float:
    import onnxruntime as ort

    session = ort.InferenceSession(model, providers=["CPUExecutionProvider"])
    got = session.run(None, {"obs": obs.astype(np.float32)})[0]
    with torch.no_grad():
        want = actor.deterministic(torch.as_tensor(obs, dtype=torch.float32)).numpy()
    return float(np.abs(got - want).max())


def export_actor(actor: Actor, out: str | Path, obs: np.ndarray) -> float:
    """Write the actor's ONNX graph to ``out`` (atomically) once it agrees with the torch actor
    on ``obs`` to within TOLERANCE; returns the max abs difference measured."""
    model = to_onnx_bytes(actor)
    diff = max_abs_difference(actor, model, obs)
    if not diff <= TOLERANCE:
        raise ValueError(f"the ONNX graph differs from the actor by {diff:.2e} > {TOLERANCE:g}")
    atomic_write_bytes(out, model)
    return diff


def task_observations(spec, n: int = VERIFY_N, seed: int = 0) -> np.ndarray:
    """``n`` observations the task really produces: random-action rollouts from fresh resets."""
    env = spec.make_env()
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = []
    while len(out) < n:
        out.append(obs)
        obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        if term or trunc:
            obs, _ = env.reset()
    env.close()
    return np.stack(out).astype(np.float32)
