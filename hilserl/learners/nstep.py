"""Multi-step backups (``--n-step N``): transitions that span up to N env steps.

A window of k <= N steps from ``s_t`` stores ``(s_t, a_t, R, s_{t+k}, d)`` with
``R = sum_i gamma^i r_{t+i}`` and ``d = 1 - gamma^(k-1)`` (``d = 1`` when the episode truly ends
inside the window), so the one-step target every learner computes, ``R + gamma (1 - d) V(s')``,
is the k-step target ``R + gamma^k V(s_{t+k})``: the replay's ``terminated`` column holds the
share of the bootstrap a row drops (0 for a one-step transition, 1 at a true end). Windows never
cross an episode's end; a time-out cuts them short and bootstraps from where it cut. N = 1 is
the ordinary one-step transition, row for row.

Q-chunking (``--chunk H``, Li, Zhou & Levine 2025) uses the same H-step windows with the
window's actions as the row's action: ``a_t .. a_{t+H-1}`` concatenated, the last one repeated
where an episode ends inside the window (those steps were never taken; the target drops or
bootstraps at the end, so their values are never read). The critic then scores the whole chunk
and its backup is H steps, with no off-policy correction: the chunk *is* the action.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch


def window(steps: list[tuple], gamma: float, chunk: int = 1) -> tuple:
    """One transition from consecutive steps ``(obs, action, reward, next_obs, term, trunc)``
    that start at the first one and stop at its first true end; with ``chunk`` > 1 its action
    is the first ``chunk`` steps' actions, concatenated (the last repeated to fill it)."""
    ret, k = 0.0, 0
    for k, (_, _, r, _, term, _) in enumerate(steps, 1):
        ret += gamma ** (k - 1) * float(r)
        if term:
            break
    obs, action = steps[0][0], steps[0][1]
    if chunk > 1:
        acts = [np.asarray(s[1], np.float32) for s in steps[: min(k, chunk)]]
        action = np.concatenate(acts + acts[-1:] * (chunk - len(acts)))
    _, _, _, nxt, term, trunc = steps[k - 1]
    done = 1.0 if term else 1.0 - gamma ** (k - 1)
    return obs, action, ret, nxt, done, trunc


class NStepStream:
    """The online side: steps go in one at a time, windows come out once they are full (or the
    episode ended). Each step carries a tag (here: was it the expert's), returned with the
    window it starts."""

    def __init__(self, n: int, gamma: float, chunk: int = 1):
        self.n, self.gamma, self.chunk = int(n), float(gamma), int(chunk)
        self.pending: deque = deque()

    def push(self, step: tuple, tag) -> list[tuple[tuple, object]]:
        self.pending.append((step, tag))
        out = []
        ended = bool(step[4] or step[5])
        while self.pending and (len(self.pending) >= self.n or ended):
            steps = [s for s, _ in list(self.pending)[: self.n]]
            out.append((window(steps, self.gamma, self.chunk), self.pending[0][1]))
            self.pending.popleft()
        return out

    def state(self) -> dict:
        """The steps still waiting for their window, as tensors (a snapshot's format)."""
        steps = [s for s, _ in self.pending]
        cols = [torch.as_tensor(np.asarray([s[j] for s in steps], np.float32)) for j in range(6)]
        return {"steps": cols, "tags": torch.as_tensor([bool(t) for _, t in self.pending])}

    def load(self, s: dict) -> None:
        c = [t.numpy() for t in s["steps"]]
        rows = zip(c[0], c[1], c[2].tolist(), c[3], c[4].tolist(), c[5].tolist(), strict=True)
        tags = s["tags"].tolist()
        self.pending = deque(
            ((o, a, r, nx, bool(te), bool(tr)), tag)
            for (o, a, r, nx, te, tr), tag in zip(rows, tags, strict=True)
        )


def episodes_to_windows(
    cols: dict[str, torch.Tensor], n: int, gamma: float, chunk: int = 1
) -> dict:
    """Corrections (full episodes, concatenated) as n-step windows (of chunks), row for row."""
    if n == 1 and chunk == 1:
        return cols
    keys = ("obs", "action", "reward", "next_obs", "terminated", "truncated")
    rows = list(zip(*(cols[k].numpy() for k in keys), strict=True))
    out: list[tuple] = []
    start = 0
    for i, row in enumerate(rows):
        if row[4] or row[5] or i == len(rows) - 1:  # an episode's last step
            ep = rows[start : i + 1]
            out += [window(ep[j : j + n], gamma, chunk) for j in range(len(ep))]
            start = i + 1
    stacked = [np.stack([np.asarray(o[j], np.float32) for o in out]) for j in range(6)]
    return dict(cols) | {k: torch.as_tensor(v) for k, v in zip(keys, stacked, strict=True)}
