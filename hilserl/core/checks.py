"""Checks on configs: each numeric field's domain, the device, and ``FIELD=VALUE`` overrides.
Every failure is one ValueError line naming the flag, which the CLI prints as it is."""

from __future__ import annotations

import dataclasses


def literal_choices(kind) -> tuple | None:
    """The values of a ``Literal[...]`` annotation (also inside ``Literal[...] | None``)."""
    import typing

    if typing.get_origin(kind) is typing.Literal:
        return typing.get_args(kind)
    for arg in typing.get_args(kind):
        if typing.get_origin(arg) is typing.Literal:
            return typing.get_args(arg)
    return None


def check_choices(cfg) -> None:
    """Every ``Literal`` field holds one of its values: one ValueError line naming the flag."""
    import typing

    hints = typing.get_type_hints(type(cfg))
    for f in dataclasses.fields(cfg):
        choices = literal_choices(hints[f.name])
        v = getattr(cfg, f.name)
        if choices is not None and v is not None and v not in choices:
            shown = ", ".join(repr(c) if c == "" else str(c) for c in choices)
            raise ValueError(f"--{f.name.replace('_', '-')} must be one of {shown}, got {v!r}")


def check_device(device: str) -> None:
    """cpu, cuda or cuda:N, and only a CUDA device this torch build and machine have."""
    import re

    if device != "cpu" and not re.fullmatch(r"cuda(:\d+)?", device):
        raise ValueError(f"--device must be cpu, cuda or cuda:N, got {device!r}")
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise ValueError(f"--device {device}: this torch build or machine has no CUDA device")
        index = int(device.partition(":")[2] or 0)
        if index >= torch.cuda.device_count():
            raise ValueError(f"--device {device}: only {torch.cuda.device_count()} CUDA devices")


def check_compiler(update: str, device: str) -> None:
    """``--update compiled`` on a CPU has torch's inductor build C++: a compiler must work (it is
    found as inductor finds it: ``$CXX``, else g++). Checked before a run spends minutes."""
    if update != "compiled" or str(device).startswith("cuda"):
        return
    from torch._inductor import cpp_builder, exc

    try:
        cpp_builder.get_cpp_compiler()
    except (exc.InvalidCxxCompiler, OSError, RuntimeError):
        raise ValueError("--update compiled needs a working C++ compiler (g++, or the one $CXX "
                         "names): install one, or use --update eager") from None  # fmt: skip


def _in(v, domain) -> bool:
    lo, hi, *kind = domain
    kind = kind[0] if kind else "closed"
    if v != v or v in (float("inf"), float("-inf")):
        return False
    lo_ok = lo is None or (v > lo if kind in ("open", "lo-open") else v >= lo)
    hi_ok = hi is None or (v < hi if kind == "open" else v <= hi)
    return lo_ok and hi_ok


def _show(domain) -> str:
    lo, hi, *kind = domain
    kind = kind[0] if kind else "closed"
    left = "(" if kind in ("open", "lo-open") else "["
    right = ")" if kind == "open" else "]"
    if hi is None:
        return f"{'>' if left == '(' else '>='} {lo:g}"
    return f"in {left}{lo:g}, {hi:g}{right}"


def check_domains(cfg, prefix: str = "") -> None:
    """Every numeric field declares ``domain=(lo, hi[, open|lo-open])``; a value outside is one
    clear ValueError naming the flag and its domain."""
    for f in dataclasses.fields(cfg):
        domain = f.metadata.get("domain")
        v = getattr(cfg, f.name)
        if domain is None or v is None:
            continue
        if not _in(v, domain):
            name = f.name if prefix else "--" + f.name.replace("_", "-")
            raise ValueError(f"{prefix}{name} must be {_show(domain)}, got {v}")


def _parse_value(name: str, text: str, kind):
    if kind is bool:
        if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
            raise ValueError(f"--scratch-set {name}: not a boolean: {text!r}")
        return text.lower() in ("true", "1", "yes")
    if kind is list:
        return [int(t) for t in text.split(",")]
    if text.lower() == "none":
        return None
    try:
        v = kind(text)
    except ValueError:
        raise ValueError(f"--scratch-set {name}: not a {kind.__name__}: {text!r}") from None
    if isinstance(v, float) and (v != v or v in (float("inf"), float("-inf"))):
        raise ValueError(f"--scratch-set {name}: not a finite number: {text!r}")
    return v


def parse_overrides(items, cls, allowed) -> dict:
    """``["utd=2", "auto_alpha=true", "hidden=64,64"]`` -> typed values of ``cls``'s fields
    (only the ``allowed`` ones); one clear ValueError for anything else."""
    import typing

    hints = typing.get_type_hints(cls)
    out = {}
    for item in items:
        name, eq, text = str(item).partition("=")
        name = name.strip().replace("-", "_")
        if not eq or name not in allowed:
            raise ValueError(
                f"--scratch-set takes FIELD=VALUE with FIELD one of {', '.join(allowed)}"
                f"; got {item!r}"
            )
        kind = hints[name]
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        out[name] = _parse_value(name, text.strip(), args[0] if args else kind)
    return out
