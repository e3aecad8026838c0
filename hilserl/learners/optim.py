"""Adam over one flat buffer: the module's parameters and gradients become views into two
contiguous tensors, so a step is five vectorised ops on ~140k floats instead of a loop (or
foreach launch) over every parameter tensor.

Same update as ``torch.optim.Adam`` (no weight decay, no amsgrad):
``m <- b1 m + (1 - b1) g``, ``v <- b2 v + (1 - b2) g^2``,
``p <- p - lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)``.
Measured on a 2-core CPU with [256, 256] nets it cuts the optimiser share of a SAC update from
~17% to ~2% (``benchmarks/speed.py``). Gradients accumulate in place into the flat buffer
(autograd adds into an existing ``.grad``), so ``zero_grad`` is one ``zero_()``.
"""

from __future__ import annotations

import math

import torch
from torch import nn


class FlatAdam:
    def __init__(self, params, lr: float = 3e-4, betas=(0.9, 0.999), eps: float = 1e-8):
        params = [p for p in params if p.requires_grad]
        if not params:
            raise ValueError("FlatAdam needs parameters")
        ref = params[0]
        n = sum(p.numel() for p in params)
        self.flat = torch.empty(n, dtype=ref.dtype, device=ref.device)
        self.grad = torch.zeros_like(self.flat)
        off = 0
        for p in params:
            k = p.numel()
            self.flat[off : off + k].copy_(p.detach().reshape(-1))
            p.data = self.flat[off : off + k].view_as(p)
            p.grad = self.grad[off : off + k].view_as(p)
            off += k
        self.params = params
        self._slices = []
        off = 0
        for p in params:
            self._slices.append((off, off + p.numel()))
            off += p.numel()
        self.lr, self.betas, self.eps = lr, betas, eps
        self.m = torch.zeros_like(self.flat)
        self.v = torch.zeros_like(self.flat)
        self._denom = torch.empty_like(self.flat)  # the step's scratch: no allocation per step
        self.t = 0

    def zero_grad(self) -> None:
        self.grad.zero_()

    @torch.no_grad()
    def _reattach(self) -> None:
        """``module.zero_grad()`` (set_to_none) detaches ``.grad`` from the flat buffer, after
        which autograd writes fresh tensors the step would never see; copy them back in."""
        for p, (lo, hi) in zip(self.params, self._slices, strict=True):
            view = self.grad[lo:hi]
            if p.grad is None:
                view.zero_()
            elif p.grad.data_ptr() != view.data_ptr():
                view.copy_(p.grad.reshape(-1))
            else:
                continue
            p.grad = view.view_as(p)

    @torch.no_grad()
    def step(self) -> None:
        self._reattach()
        self.t += 1
        b1, b2 = self.betas
        self.m.lerp_(self.grad, 1 - b1)
        self.v.mul_(b2).addcmul_(self.grad, self.grad, value=1 - b2)
        denom = torch.sqrt(self.v, out=self._denom).div_(math.sqrt(1 - b2**self.t)).add_(self.eps)
        self.flat.addcdiv_(self.m, denom, value=-self.lr / (1 - b1**self.t))

    def state_dict(self) -> dict:
        return {"m": self.m.clone(), "v": self.v.clone(), "t": self.t}

    def load_state_dict(self, s: dict) -> None:
        if s["m"].shape != self.m.shape:
            raise ValueError("optimiser state does not match the parameters")
        self.m.copy_(s["m"])
        self.v.copy_(s["v"])
        self.t = int(s["t"])


def flat_adam(module: nn.Module, lr: float) -> FlatAdam:
    return FlatAdam(module.parameters(), lr=lr)
