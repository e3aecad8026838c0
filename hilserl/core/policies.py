"""Policies behind one call shape, ``act(obs, deterministic=True) -> action`` on a single
observation (D,) or a batch (N, D), so evaluation, rendering and the CLI treat the expert, a
random policy and learned actors alike. Also the actor checkpoint format and its validated
loader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from hilserl.core.io import ACTOR_FORMAT, RunFileError, load_module, read_json
from hilserl.learners.ibrl import ProposalPolicy
from hilserl.learners.nets import Actor, EnsembleCritic, ResidualActor

POLICY_NAMES = ("expert", "prior", "hil", "scratch", "random")


class RandomPolicy:
    """Uniform over the action box [-1, 1]^act_dim, from its own numpy Generator."""

    def __init__(self, act_dim: int, seed: int = 0):
        self.act_dim = int(act_dim)
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        shape = np.shape(obs)[:-1] + (self.act_dim,)
        return self.rng.uniform(-1.0, 1.0, shape).astype(np.float32)


class TorchPolicy:
    """A trained actor as a numpy policy.

    A Q-chunking actor (``actor.chunk`` H > 1) emits H actions at once, and they run open-loop:
    one forward pass every H calls, every row of a batch in lockstep (as the evaluator steps its
    episodes). ``reset()`` drops the chunk being run, so the next call plans afresh: at an
    episode's start, and after the expert has driven."""

    def __init__(self, actor: Actor, gen: torch.Generator | None = None):
        self.actor, self.gen = actor, gen
        self.device = next(actor.parameters()).device
        self.chunk = int(getattr(actor, "chunk", 1))
        self._plan: np.ndarray | None = None  # (N, H, act_dim): the chunk being run
        self._next = 0  # its next step

    @torch.inference_mode()
    def _forward(self, obs: np.ndarray, deterministic: bool) -> np.ndarray:
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        a = self.actor.deterministic(x) if deterministic else self.actor.sample(x, self.gen)
        return a.cpu().numpy()

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        if self.chunk == 1:
            return self._forward(obs, deterministic)
        obs = np.asarray(obs, dtype=np.float32)
        batch = obs if obs.ndim > 1 else obs[None]
        plan = self._plan
        if plan is None or self._next == self.chunk or plan.shape[0] != len(batch):
            self._plan = self._forward(batch, deterministic).reshape(len(batch), self.chunk, -1)
            self._next = 0
        action = self._plan[:, self._next]
        self._next += 1
        return action if obs.ndim > 1 else action[0]

    def reset(self) -> None:
        self._plan, self._next = None, 0

    def state(self) -> dict:
        """The chunk being run (a snapshot's part, so a resumed run goes on mid-chunk)."""
        plan = None if self._plan is None else torch.as_tensor(self._plan)
        return {"plan": plan, "next": self._next}

    def load(self, s: dict) -> None:
        self._plan = None if s["plan"] is None else s["plan"].numpy()
        self._next = int(s["next"])


def actor_checkpoint(actor: Actor, cfg, extra: dict | None = None) -> dict:
    """Everything needed to rebuild the actor: tensors plus plain metadata (weights_only-safe).
    A residual actor's base, and IBRL's proposal, have the run's architecture too (each is the
    run's prior); IBRL's critics are the run's ensemble."""
    ibrl, chunk = isinstance(actor, ProposalPolicy), int(getattr(actor, "chunk", 1))
    critics = {"n_critics": cfg.n_critics, "layer_norm": bool(cfg.layer_norm),
               "actor_q": actor.actor_q, "hidden": [int(h) for h in cfg.hidden],
               } if ibrl else None  # fmt: skip
    return {
        "format": ACTOR_FORMAT,
        "env_id": cfg.env_id,
        "obs_dim": actor.obs_dim,
        "act_dim": actor.act_dim // chunk,  # the env's; the network emits chunk of them
        "chunk": chunk,
        "hidden": list(cfg.actor_layers()),  # the actor's (IBRL's critics: under "ibrl")
        "activation": cfg.activation,
        "residual": isinstance(actor, ResidualActor),
        "ibrl": critics,
        "state_dict": {k: v.detach().cpu().clone() for k, v in actor.state_dict().items()},
        **(extra or {}),
    }


def load_actor(
    path: str | Path, expect_env_id: str | None = None, expect_dims: tuple | None = None
) -> Actor:
    """Rebuild an actor from ``actor_checkpoint`` output, refusing foreign or mismatched files."""

    def check(ck: dict) -> None:
        if expect_env_id is not None and not _same_task(ck.get("env_id"), expect_env_id):
            raise RunFileError(f"{path} was trained on {ck.get('env_id')!r}, not {expect_env_id!r}")
        dims = ck.get("obs_dim"), ck.get("act_dim")
        if expect_dims is not None and dims != tuple(expect_dims):
            raise RunFileError(
                f"{path} has obs/act dims {dims[0]}/{dims[1]}, the task {expect_dims}"
            )

    def build(ck: dict) -> Actor:
        dims = int(ck["obs_dim"]), int(ck["act_dim"])
        hidden, act, chunk = tuple(ck["hidden"]), ck["activation"], int(ck.get("chunk", 1))
        dims = dims[0], dims[1] * chunk  # the network's: --chunk's H env actions at once

        def actor() -> Actor:
            return Actor(*dims, hidden, act, chunk=chunk)

        if ck.get("residual"):
            return ResidualActor(actor(), hidden, act)
        if ck.get("ibrl"):
            q = ck["ibrl"]
            q_hidden = tuple(q.get("hidden", hidden))  # before --actor-hidden: the actor's
            n, ln = int(q["n_critics"]), bool(q["layer_norm"])
            critic = EnsembleCritic(*dims, n, q_hidden, act, ln)
            return ProposalPolicy(actor(), actor(), critic, q["actor_q"])
        return actor()

    return load_module(path, ACTOR_FORMAT, "actor checkpoint", build, check)[0]


def _same_task(trained_on, env_id: str) -> bool:
    from hilserl import tasks

    if trained_on == env_id:
        return True
    try:
        spec = tasks.get(env_id)
    except (Exception, SystemExit):
        return False
    return tasks.same_task(trained_on, spec)


def run_task(run_dir: str | Path):
    """The task a finished run was evaluated on (from its config.json; its --reward applied)."""
    from hilserl import tasks

    if not Path(run_dir).is_dir():
        raise RunFileError(f"run directory not found: {run_dir}")
    cfg_path = Path(run_dir) / "config.json"
    if not cfg_path.is_file():
        raise RunFileError(f"not a run directory (no config.json): {run_dir}")
    cfg = read_json(cfg_path)
    return tasks.get(cfg.get("env_id", "hilserl/PusherReach-v0")).with_reward(cfg.get("reward", ""))


def load_policy(name: str, run_dir: str | Path | None = None, seed: int = 0, task=None):
    """A policy by name: ``expert`` and ``random`` need only the task (``task``, else the run's);
    ``prior``, ``hil`` and ``scratch`` load ``<run_dir>/<name>_actor.pt`` (validated against the
    run's config)."""
    from hilserl import tasks

    if name not in POLICY_NAMES:
        raise ValueError(f"unknown policy {name!r}; choose from {', '.join(POLICY_NAMES)}")
    if name in ("expert", "random"):
        spec = tasks.get(task) if task is not None else None
        if spec is None:
            spec = run_task(run_dir) if run_dir is not None else tasks.get("pusher_reach")
        if name == "expert":
            return spec.make_expert()
        env = spec.make_env()
        act_dim = env.action_space.shape[0]
        env.close()
        return RandomPolicy(act_dim, seed)
    if run_dir is None:
        raise ValueError(f"policy {name!r} needs --run DIR (a finished `hilserl run` folder)")
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunFileError(f"run directory not found: {run_dir}")
    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        raise RunFileError(f"not a run directory (no config.json): {run_dir}")
    env_id = read_json(cfg_path).get("env_id", "hilserl/PusherReach-v0")
    return TorchPolicy(load_actor(run_dir / f"{name}_actor.pt", expect_env_id=env_id))
