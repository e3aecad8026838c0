"""Replay with a permanent corrections region and a circular online region.

One preallocated ``(capacity, width)`` tensor holds every transition as a row
``[obs | action | reward | next_obs | terminated | truncated]``, so a minibatch is one index
gather. Rows ``[0, corr_capacity)`` hold corrections (the expert's transitions, plus any live
interventions) and are never evicted; rows ``[corr_capacity, capacity)`` are a ring for the
policy's own online steps. ``terminated`` (a true end: no bootstrap) is stored apart from
``truncated`` (a time-out: bootstrap), as Stable-Baselines3 does.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class Batch(NamedTuple):
    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor


class Replay:
    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        corr_capacity: int,
        online_capacity: int,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ):
        if corr_capacity < 0 or online_capacity < 0 or corr_capacity + online_capacity == 0:
            raise ValueError("replay capacities must be >= 0 and not both zero")
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.width = 2 * obs_dim + act_dim + 3
        self.corr_capacity, self.online_capacity = corr_capacity, online_capacity
        self.data = torch.zeros(corr_capacity + online_capacity, self.width, device=device)
        self.n_corr = 0  # corrections stored
        self.n_online = 0  # online transitions stored (<= online_capacity)
        self.online_added = 0  # online transitions ever added (ring position)
        self.gen = torch.Generator(device=device).manual_seed(seed)
        self._out: torch.Tensor | None = None  # sample_utd's batches, reused from call to call

    def __len__(self) -> int:
        return self.n_corr + self.n_online

    def _rows(self, obs, action, reward, next_obs, terminated, truncated) -> torch.Tensor:
        cols = [obs, action, reward, next_obs, terminated, truncated]
        n = torch.as_tensor(obs).reshape(-1, self.obs_dim).shape[0]
        parts = [torch.as_tensor(c, dtype=torch.float32).reshape(n, -1) for c in cols]
        rows = torch.cat(parts, 1).to(self.data.device)
        if rows.shape[1] != self.width:
            raise ValueError(f"transition width {rows.shape[1]} != {self.width}")
        return rows

    def add_corrections(self, obs, action, reward, next_obs, terminated, truncated=None) -> None:
        """Append to the permanent region (batched). Raises when it is full."""
        if truncated is None:
            truncated = torch.zeros_like(torch.as_tensor(terminated, dtype=torch.float32))
        rows = self._rows(obs, action, reward, next_obs, terminated, truncated)
        if self.n_corr + len(rows) > self.corr_capacity:
            raise ValueError(f"corrections region full ({self.corr_capacity} rows)")
        self.data[self.n_corr : self.n_corr + len(rows)] = rows
        self.n_corr += len(rows)

    def add(self, obs, action, reward, next_obs, terminated, truncated) -> None:
        """Append one online transition to the ring, evicting the oldest online one when full."""
        if self.online_capacity == 0:
            raise ValueError("this replay has no online region")
        if isinstance(obs, np.ndarray):  # the online loop's case: one host row, one copy
            parts = [np.ravel(obs), np.ravel(action), [reward], np.ravel(next_obs),
                     [terminated], [truncated]]  # fmt: skip
            row = torch.from_numpy(np.concatenate(parts).astype(np.float32))
            if row.shape[0] != self.width:
                raise ValueError(f"transition width {row.shape[0]} != {self.width}")
        else:
            row = self._rows(obs, action, reward, next_obs, terminated, truncated)[0]
        self.data[self.corr_capacity + self.online_added % self.online_capacity] = row
        self.online_added += 1
        self.n_online = min(self.online_added, self.online_capacity)

    def _online_rows(self, idx: torch.Tensor) -> torch.Tensor:
        return self.corr_capacity + idx

    def sample_indices(self, batch_size: int, corr_fraction: float | None = None) -> torch.Tensor:
        """Row indices: uniform over everything stored, or (``corr_fraction`` set, RLPD's
        symmetric sampling at 0.5) that fraction from the corrections and the rest online."""
        g = self.gen
        if corr_fraction is None or self.n_corr == 0 or self.n_online == 0:
            if len(self) == 0:
                raise ValueError("cannot sample from an empty replay")
            i = torch.randint(len(self), (batch_size,), generator=g, device=self.data.device)
            return torch.where(i < self.n_corr, i, i - self.n_corr + self.corr_capacity)
        n_c = int(round(batch_size * corr_fraction))
        ic = torch.randint(self.n_corr, (n_c,), generator=g, device=self.data.device)
        io = torch.randint(self.n_online, (batch_size - n_c,), generator=g, device=self.data.device)
        return torch.cat([ic, self._online_rows(io)])

    def split(self, rows: torch.Tensor) -> Batch:
        o, a = self.obs_dim, self.act_dim
        obs, action, reward, next_obs, term, trunc = torch.split(rows, [o, a, 1, o, 1, 1], dim=1)
        return Batch(obs, action, reward.squeeze(1), next_obs, term.squeeze(1), trunc.squeeze(1))

    def sample(self, batch_size: int, corr_fraction: float | None = None) -> Batch:
        return self.split(self.data[self.sample_indices(batch_size, corr_fraction)])

    def sample_utd(
        self, k: int, batch_size: int, corr_fraction: float | None = None, corrections: int = 0
    ) -> tuple[list[Batch], list[Batch]]:
        """The ``k`` batches of one UTD-``k`` env step and ``corrections`` batches for the BC
        term (one per actor step), drawn in the order ``k`` calls of ``sample`` then
        ``corrections`` of ``sample_corrections`` would draw them, gathered in one
        ``index_select`` into a buffer kept between calls. The batches are views into it: valid
        until the next call."""
        idx = [self.sample_indices(batch_size, corr_fraction) for _ in range(k)]
        idx += [self._corr_indices(batch_size) for _ in range(int(corrections))]
        idx = torch.cat(idx)
        if self._out is None or self._out.shape[0] != idx.shape[0]:
            self._out = torch.empty(idx.shape[0], self.width, device=self.data.device)
        rows = torch.index_select(self.data, 0, idx, out=self._out)
        batches = [self.split(r) for r in rows.split(batch_size)]
        return batches[:k], batches[k:]

    def corrections(self) -> Batch:
        return self.split(self.data[: self.n_corr])

    def _corr_indices(self, batch_size: int) -> torch.Tensor:
        return torch.randint(
            self.n_corr, (batch_size,), generator=self.gen, device=self.data.device
        )

    def sample_corrections(self, batch_size: int) -> Batch:
        return self.split(self.data[self._corr_indices(batch_size)])

    def state_dict(self) -> dict:
        return {
            "data": self.data.clone(),
            "corr_capacity": self.corr_capacity,
            "n_corr": self.n_corr,
            "n_online": self.n_online,
            "online_added": self.online_added,
            "gen": self.gen.get_state(),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore; a smaller replay's state (``--extend``: a shorter budget's, its ring never
        wrapped) loads into this one's regions, so it samples as that replay would have."""
        data, n_corr, n_online = state["data"], int(state["n_corr"]), int(state["n_online"])
        same = state.get("corr_capacity", self.corr_capacity) == self.corr_capacity
        if same and data.shape == self.data.shape:
            self.data.copy_(data)
        else:
            old_corr = int(state.get("corr_capacity", -1))
            if (data.shape[1] != self.width or not n_corr <= old_corr <= self.corr_capacity
                    or data.shape[0] - old_corr > self.online_capacity
                    or int(state["online_added"]) != n_online):  # fmt: skip
                raise ValueError(f"replay shape {tuple(data.shape)} != {tuple(self.data.shape)}")
            self.data.zero_()
            self.data[:n_corr] = data[:n_corr]
            c = self.corr_capacity
            self.data[c : c + n_online] = data[old_corr : old_corr + n_online]
        self.n_corr, self.n_online = n_corr, n_online
        self.online_added = int(state["online_added"])
        self.gen.set_state(state["gen"])
