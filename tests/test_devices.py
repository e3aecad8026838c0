"""The code paths that differ by device, checked on a CPU-only machine.

A GPU run fails where a random draw on a CUDA tensor uses a CPU generator, or where a learner
tensor is made on the host and then meets CUDA tensors in one op (``stack``, ``cat``). Neither
shows on a CPU, so these tests read the source: every draw from a generator names its device,
every ``torch_gen`` call states one, and the learner modules make no tensor without one.
"""

from __future__ import annotations

import ast
from pathlib import Path

import torch

from hilserl.core.seeding import torch_gen

PACKAGE = Path(__file__).resolve().parents[1] / "hilserl"
DRAWS = {"randn", "rand", "randint", "randperm", "normal", "bernoulli", "multinomial"}
CREATORS = {"tensor", "zeros", "ones", "empty", "full", "arange", "linspace", "eye"}
# the modules whose tensors live on the learner's device (--device)
LEARNER = [
    "learners/sac.py", "learners/awac.py", "learners/replay.py", "learners/optim.py",
    "experiment/online.py",
]  # fmt: skip


def _torch_calls(path: Path, names: set[str]):
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Call) or not isinstance(node.func, ast.Attribute):
            continue
        f = node.func
        if isinstance(f.value, ast.Name) and f.value.id == "torch" and f.attr in names:
            yield node, {k.arg for k in node.keywords}


def _where(path: Path, node: ast.Call) -> str:
    return f"{path.relative_to(PACKAGE.parent)}:{node.lineno}"


def test_every_draw_from_a_generator_names_its_device():
    bad = [
        _where(p, node)
        for p in sorted(PACKAGE.rglob("*.py"))
        for node, kw in _torch_calls(p, DRAWS)
        if "generator" in kw and "device" not in kw
    ]
    assert not bad, f"draws without device=: {bad}"


def test_every_torch_gen_call_states_its_device():
    bad = []
    for p in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(p.read_text())):
            if not (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "torch_gen"):
                continue
            if len(node.args) < 3 and "device" not in {k.arg for k in node.keywords}:
                bad.append(_where(p, node))
    assert not bad, f"torch_gen without a device: {bad}"


def test_learner_modules_make_every_tensor_on_a_stated_device():
    bad = [
        _where(PACKAGE / m, node)
        for m in LEARNER
        for node, kw in _torch_calls(PACKAGE / m, CREATORS)
        if "device" not in kw
    ]
    assert not bad, f"tensors made without device=: {bad}"


def test_the_source_check_finds_a_planted_fault(tmp_path):
    # the checks above must be able to fail: a planted CPU draw on a CUDA-bound tensor is found
    p = tmp_path / "planted.py"
    p.write_text("import torch\nx = torch.randn(3, generator=g)\ny = torch.zeros(3)\n")
    draws = [n for n, kw in _torch_calls(p, DRAWS) if "generator" in kw and "device" not in kw]
    made = [n for n, kw in _torch_calls(p, CREATORS) if "device" not in kw]
    assert [n.lineno for n in draws] == [2] and [n.lineno for n in made] == [3]


def test_torch_gen_makes_a_generator_on_the_device_asked():
    g = torch_gen(0, "s", "cpu")
    assert g.device == torch.device("cpu")
    assert torch.equal(
        torch.rand(4, generator=g), torch.rand(4, generator=torch_gen(0, "s", "cpu"))
    )
