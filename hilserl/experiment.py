"""The experiment: corrections -> AWAC prior -> online SAC, HIL-SERL arm vs from-scratch arm.

``run(RunConfig)`` does the whole job and returns the metrics dict it writes. Both arms go
through the *same* ``train_arm`` loop; they differ only in their starting weights and the
replay's initial contents (and the scratch arm's random warm-up). Phases save their state into
``<out>/state/`` (each arm at every eval point), so an interrupted run resumes where it stopped
and reaches the same numbers as an uninterrupted one.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import multiprocessing as mp
import os
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from eval.stats import newcombe_diff_interval, steps_to_threshold, wilson_interval
from hilserl.awac import AWACConfig, train_prior
from hilserl.config import RunConfig, seed_sets
from hilserl.env import ACT_DIM, OBS_DIM, OBS_SCALE
from hilserl.evaluate import EvalResult, Evaluator
from hilserl.io import (
    RunFileError,
    atomic_torch_save,
    atomic_write_json,
    read_json,
    safe_torch_load,
)
from hilserl.nets import Actor, EnsembleCritic
from hilserl.policies import RandomPolicy, TorchPolicy, actor_checkpoint
from hilserl.replay import Replay
from hilserl.sac import SAC, SACConfig
from hilserl.system import tune_malloc
from scripted_expert import ScriptedExpert

ARMS = ("hil", "scratch")


class NumericalFault(RuntimeError):
    """A loss or action went non-finite; training stopped."""


class Interrupted(RuntimeError):
    """SIGINT/SIGTERM arrived; the run stopped at a safe point."""


# ---- seeding -----------------------------------------------------------------------------------
def stream_seed(seed: int, stream: str) -> int:
    """An independent 63-bit seed per (training seed, purpose), so streams never share draws."""
    words = [seed] + [ord(c) for c in stream]
    return int(np.random.SeedSequence(words).generate_state(1, np.uint64)[0] >> np.uint64(1))


def torch_gen(seed: int, stream: str, device: str = "cpu") -> torch.Generator:
    return torch.Generator(device=device).manual_seed(stream_seed(seed, stream))


# ---- corrections -------------------------------------------------------------------------------
def collect_corrections(env_id: str, seeds, success_radius: float = 0.05) -> dict:
    """Expert episodes, one seed each: ``(obs, action, reward, next_obs, terminated, truncated)``
    as float32 tensors, plus per-episode return and final distance."""
    env = gym.make(env_id, success_radius=success_radius)
    expert = ScriptedExpert()
    cols: dict[str, list] = {
        k: [] for k in ("obs", "action", "reward", "next_obs", "terminated", "truncated")
    }
    returns, finals = [], []
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        ret, done = 0.0, False
        while not done:
            a = expert.act(obs)
            nxt, r, term, trunc, info = env.step(a)
            for k, v in zip(cols, (obs, a, r, nxt, term, trunc), strict=True):
                cols[k].append(v)
            ret += r
            obs, done = nxt, term or trunc
        returns.append(ret)
        finals.append(info["distance"])
    env.close()
    out = {k: torch.as_tensor(np.asarray(v), dtype=torch.float32) for k, v in cols.items()}
    out["episode_return"] = torch.tensor(returns, dtype=torch.float64)
    out["final_dist"] = torch.tensor(finals, dtype=torch.float64)
    out["seeds"] = torch.tensor(list(seeds), dtype=torch.int64)
    return out


# ---- networks ----------------------------------------------------------------------------------
def make_nets(cfg: RunConfig, stream: str) -> tuple[Actor, EnsembleCritic]:
    gen = torch_gen(cfg.seed, stream)
    hidden = tuple(cfg.hidden)
    actor = Actor(OBS_DIM, ACT_DIM, hidden, cfg.activation, cfg.log_std_init, gen, OBS_SCALE)
    critic = EnsembleCritic(
        OBS_DIM, ACT_DIM, cfg.n_critics, hidden, cfg.activation, cfg.layer_norm, gen, OBS_SCALE
    )
    return actor.to(cfg.device), critic.to(cfg.device)


def sac_config(cfg: RunConfig) -> SACConfig:
    return SACConfig(
        batch_size=cfg.batch_size,
        actor_lr=cfg.lr,
        critic_lr=cfg.lr,
        gamma=cfg.gamma,
        tau=cfg.tau,
        alpha=cfg.alpha,
        auto_alpha=cfg.auto_alpha,
        target_entropy=cfg.target_entropy,
        target_subset=cfg.target_subset,
        actor_q=cfg.actor_q,
        actor_objective=cfg.actor_objective,
        awac_beta=cfg.awac_beta,
        awac_max_weight=cfg.awac_max_weight,
        bc_weight=cfg.bc_weight,
        bc_decay_steps=cfg.bc_decay_steps,
    )


def make_replay(
    cfg: RunConfig, arm: str, corr: dict | None, online_capacity: int, extra_corr: int = 0
) -> Replay:
    """A replay for one phase: the corrections pre-loaded (when given) in its permanent region,
    with ``extra_corr`` spare rows there for live interventions."""
    n = corr["obs"].shape[0] if corr is not None else 0
    rp = Replay(
        OBS_DIM,
        ACT_DIM,
        n + extra_corr,
        online_capacity,
        seed=stream_seed(cfg.seed, f"{arm}/replay"),
        device=cfg.device,
    )
    if corr is not None:
        rp.add_corrections(
            *(
                corr[k].to(cfg.device)
                for k in ("obs", "action", "reward", "next_obs", "terminated", "truncated")
            )
        )
    return rp


def build_prior(cfg: RunConfig, corr: dict, on_step=None):
    """AWAC on the corrections alone. Returns (actor, critic, critic_target, loss history)."""
    actor, critic = make_nets(cfg, "prior/init")
    hist: dict[str, list] = {"step": [], "critic_loss": [], "actor_loss": []}

    def log(step: int, info: dict) -> None:
        _check_finite(info, "prior", step)
        hist["step"].append(step)
        hist["critic_loss"].append(float(info["critic_loss"]))
        hist["actor_loss"].append(float(info["actor_loss"]))
        if on_step is not None:
            on_step(step, info)

    awac = AWACConfig(
        steps=cfg.prior_steps,
        batch_size=cfg.batch_size,
        actor_lr=cfg.lr,
        critic_lr=cfg.lr,
        gamma=cfg.gamma,
        tau=cfg.tau,
        beta=cfg.awac_beta,
        max_weight=cfg.awac_max_weight,
    )
    actor, critic, critic_target = train_prior(
        make_replay(cfg, "prior", corr, 0),
        actor,
        critic,
        awac,
        torch_gen(cfg.seed, "prior/sample"),
        log,
    )
    return actor, critic, critic_target, hist


# ---- env state (for resume) --------------------------------------------------------------------
def env_state(env) -> dict:
    u = env.unwrapped
    return {
        "qpos": torch.tensor(u.data.qpos.copy()),
        "qvel": torch.tensor(u.data.qvel.copy()),
        "mocap": torch.tensor(u.data.mocap_pos.copy()),
        "t": u._t,
        "rng": u.np_random.bit_generator.state,
    }


def restore_env_state(env, s: dict) -> None:
    import mujoco

    u = env.unwrapped
    if u._np_random is None:
        env.reset(seed=0)  # creates the Generator whose state is overwritten next
    u.np_random.bit_generator.state = s["rng"]
    u.data.qpos[:] = s["qpos"].numpy()
    u.data.qvel[:] = s["qvel"].numpy()
    u.data.mocap_pos[:] = s["mocap"].numpy()
    u._t = int(s["t"])
    mujoco.mj_forward(u.model, u.data)


# ---- interventions -----------------------------------------------------------------------------
@dataclass
class Intervener:
    """The rule for the stand-in human: when the policy has not brought the fingertip closer for
    ``patience`` consecutive steps (and is not already within ``min_dist``), the expert drives for
    ``steps`` steps, then hands back. State resets at every episode start."""

    patience: int
    steps: int
    min_dist: float
    best: float = float("inf")
    stall: int = 0
    left: int = 0

    def reset(self) -> None:
        self.best, self.stall, self.left = float("inf"), 0, 0

    def should_intervene(self) -> bool:
        if self.left > 0:
            self.left -= 1
            return True
        return False

    def observe(self, dist: float, was_expert: bool) -> None:
        if dist < self.best - 1e-4:
            self.best, self.stall = dist, 0
        elif not was_expert:
            self.stall += 1
        if self.stall >= self.patience and dist > self.min_dist:
            self.left, self.stall = self.steps, 0

    def state(self) -> dict:
        return {"best": self.best, "stall": self.stall, "left": self.left}

    def load(self, s: dict) -> None:
        self.best, self.stall, self.left = float(s["best"]), int(s["stall"]), int(s["left"])


# ---- the online loop ---------------------------------------------------------------------------
@dataclass
class ArmResult:
    curve: dict = field(
        default_factory=lambda: {"steps": [], "dist": [], "success_rate": [], "interventions": []}
    )
    best_dist: float = float("inf")
    best_step: int = -1
    best_actor: dict | None = None
    online_best_dist: float = float("inf")  # best after step 0: the online policy, never the prior
    online_best_step: int = -1
    online_best_actor: dict | None = None
    final_actor: dict | None = None
    interventions: int = 0
    wall: float = 0.0


def _check_finite(info: dict, phase: str, step: int) -> None:
    vals = torch.stack([v.float().reshape(()) for v in info.values()])
    if not torch.isfinite(vals).all():
        bad = [k for k, v in info.items() if not torch.isfinite(v).all()]
        raise NumericalFault(f"non-finite {', '.join(bad)} in phase {phase} at step {step}")


def train_arm(
    arm: str,
    cfg: RunConfig,
    sac: SAC,
    replay: Replay,
    evaluator: Evaluator,
    budget: int,
    learning_starts: int,
    state_path: Path,
    hooks,
) -> ArmResult:
    """One online arm: act, store, update, and evaluate every ``eval_interval`` steps."""
    env = gym.make(cfg.env_id, success_radius=cfg.success_radius)
    rng = np.random.default_rng(stream_seed(cfg.seed, f"{arm}/warmup"))
    expert = ScriptedExpert()
    intervener = Intervener(cfg.intervene_patience, cfg.intervene_steps, cfg.intervene_min_dist)
    use_iv = cfg.interventions and arm == "hil"
    res, start = ArmResult(), 0
    policy = TorchPolicy(sac.actor, sac.gen)
    t0 = time.perf_counter()

    def evaluate(step: int) -> None:
        r = evaluator(TorchPolicy(sac.actor))
        c = res.curve
        c["steps"].append(step)
        c["dist"].append(r.mean_dist)
        c["success_rate"].append(r.success_rate)
        c["interventions"].append(res.interventions)
        if r.mean_dist < res.best_dist:  # strict: ties keep the earlier (cheaper) checkpoint
            res.best_dist, res.best_step = r.mean_dist, step
            res.best_actor = copy.deepcopy(sac.actor.state_dict())
        if step > 0 and r.mean_dist < res.online_best_dist:
            res.online_best_dist, res.online_best_step = r.mean_dist, step
            res.online_best_actor = copy.deepcopy(sac.actor.state_dict())
        hooks.on_eval(arm, step, r)

    def save(step: int, obs: np.ndarray, done: bool) -> None:
        snap = {
            "step": step,
            "done": done,
            "obs": torch.as_tensor(obs),
            "sac": sac.state_dict(),
            "replay": replay.state_dict(),
            "env": env_state(env),
            "rng": rng.bit_generator.state,
            "intervener": intervener.state(),
            "result": dataclasses.asdict(res) | {"wall": res.wall + time.perf_counter() - t0},
        }
        atomic_torch_save(state_path, snap)

    if cfg.resume and state_path.is_file():
        snap = safe_torch_load(state_path)
        sac.load_state_dict(snap["sac"])
        replay.load_state_dict(snap["replay"])
        restore_env_state(env, snap["env"])
        obs = snap["obs"].numpy()
        rng.bit_generator.state = snap["rng"]
        intervener.load(snap["intervener"])
        res = ArmResult(**snap["result"])
        start = int(snap["step"])
        if snap["done"]:
            env.close()
            return res
    else:
        obs, _ = env.reset(seed=seed_sets(cfg)["training"].start)
        evaluate(0)
        save(0, obs, False)

    bar = hooks.progress(arm, budget, start)
    for step in range(start + 1, budget + 1):
        hooks.check_interrupt()
        by_expert = use_iv and intervener.should_intervene()
        if by_expert:
            action = expert.act(obs)
            res.interventions += 1
        elif step <= learning_starts:
            action = rng.uniform(-1.0, 1.0, ACT_DIM).astype(np.float32)
        else:
            action = policy.act(obs[None], deterministic=False)[0]
            if not np.isfinite(action).all():
                raise NumericalFault(f"non-finite action in phase {arm} at step {step}")
        nxt, reward, term, trunc, info = env.step(action)
        replay.add(obs, action, reward, nxt, term, trunc)
        if by_expert:  # HIL-SERL keeps intervention data in both buffers
            replay.add_corrections(obs, action, reward, nxt, term, trunc)
        if use_iv:
            intervener.observe(info["distance"], by_expert)
        obs = nxt
        if term or trunc:
            obs, _ = env.reset()
            intervener.reset()

        if step > learning_starts:
            corr_frac = 0.5 if cfg.symmetric else None
            for k in range(cfg.utd):
                batch = replay.sample(cfg.batch_size, corr_frac)
                corr_batch = None
                if cfg.actor_objective == "sac_bc" and replay.n_corr > 0 and k == cfg.utd - 1:
                    corr_batch = replay.sample_corrections(cfg.batch_size)
                info_u = sac.update(batch, update_actor=k == cfg.utd - 1, corr_batch=corr_batch)
        if step % cfg.eval_interval == 0 or step == budget:
            if step > learning_starts:
                _check_finite(info_u, arm, step)
            evaluate(step)
            save(step, obs, False)
            bar.update(step - bar.n)
            bar.set_postfix(dist=f"{res.curve['dist'][-1]:.3f}")
    bar.close()
    res.final_actor = copy.deepcopy(sac.actor.state_dict())
    save(budget, obs, True)
    res.wall += time.perf_counter() - t0
    env.close()
    return res


# ---- hooks: progress, interrupts, rerun --------------------------------------------------------
class Hooks:
    """Side channels of a run: progress bars, the optional Rerun recording, signal handling."""

    def __init__(self, cfg: RunConfig, out: Path):
        self.cfg = cfg
        self.quiet = cfg.quiet or not sys.stderr.isatty()
        self.stop = False
        self.rec = None
        self.children: list = []  # process pools to stop on interrupt
        if cfg.rerun:
            from hilserl.recording import RerunRecorder

            self.rec = RerunRecorder(out / "serl.rrd")

    def progress(self, desc: str, total: int, initial: int = 0):
        from tqdm import tqdm

        return tqdm(
            total=total,
            initial=initial,
            desc=f"{desc:>11}",
            disable=self.quiet,
            file=sys.stderr,
            leave=False,
            dynamic_ncols=True,
        )

    def on_prior(self, step: int, info: dict) -> None:
        if self.rec is not None:
            self.rec.log_prior(step, float(info["critic_loss"]), float(info["actor_loss"]))

    def on_eval(
        self, arm: str, step: int, r: EvalResult, success_rate: float | None = None
    ) -> None:
        if self.rec is not None:
            rate = r.success_rate if success_rate is None else success_rate
            self.rec.log_eval(arm, step, r.mean_dist, rate)

    def check_interrupt(self) -> None:
        if self.stop:
            raise Interrupted("interrupted")

    def stop_children(self) -> None:
        """SIGTERM each child (it stops at its next step, its last eval state kept), then wait."""
        for pool in self.children:
            for proc in list((pool._processes or {}).values()):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGTERM)
            pool.shutdown(wait=True, cancel_futures=True)
        self.children.clear()

    def install_signals(self):
        def handler(signum, frame):
            self.stop = True

        old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return lambda: [signal.signal(s, h) for s, h in old.items()]


def say(cfg: RunConfig, msg: str) -> None:
    print(msg, flush=True)


# ---- the whole run -----------------------------------------------------------------------------
def _eval_dict(r: EvalResult) -> dict:
    return {"dist": r.mean_dist, "success_rate": r.success_rate, "successes": r.successes, "n": r.n}


def run(config: RunConfig) -> dict:
    """Run (or resume) one seed's experiment and write its artefacts. Returns metrics."""
    cfg = config.resolved()
    cfg.validate()
    out = Path(cfg.out)
    if (out / "metrics.json").exists() and not cfg.force:
        raise FileExistsError(f"{out} holds a finished run; pass --force to overwrite it")
    if cfg.resume and not (out / "config.json").is_file():
        raise RunFileError(f"nothing to resume in {out} (no config.json)")
    if cfg.resume:
        old = read_json(out / "config.json")
        keep = {"resume", "force", "quiet", "video", "rerun", "out", "parallel_arms"}
        diff = sorted(
            k
            for k, v in dataclasses.asdict(cfg).items()
            if k not in keep and k in old and old[k] != v
        )
        if diff:
            raise ValueError(
                f"--resume with settings that differ from the run's: {', '.join(diff)}"
            )
    elif out.exists() and (out / "state").exists() and not cfg.force:
        raise FileExistsError(f"{out} holds an unfinished run; pass --resume or --force")
    state = out / "state"
    state.mkdir(parents=True, exist_ok=True)
    if cfg.force and not cfg.resume:
        for p in state.glob("*.pt"):
            p.unlink()
    atomic_write_json(out / "config.json", dataclasses.asdict(cfg))

    tune_malloc()
    torch.set_num_threads(cfg.torch_threads)
    torch.manual_seed(
        stream_seed(cfg.seed, "global")
    )  # nothing should draw from it; belt and braces
    hooks = Hooks(cfg, out)
    restore_signals = hooks.install_signals()
    wall: dict[str, float] = {}
    t_run = time.perf_counter()
    try:
        metrics = _run(cfg, out, state, hooks, wall)
    except (Interrupted, KeyboardInterrupt):
        hooks.stop_children()
        kept = sorted(p.name for p in out.iterdir() if p.is_file())
        raise Interrupted(
            f"interrupted; kept {', '.join(kept) or 'nothing'} and state in {state}; "
            f"continue with: hilserl run --out {out} --resume (same flags)"
        ) from None
    finally:
        hooks.stop_children()
        restore_signals()
        if hooks.rec is not None:
            hooks.rec.close()
    # elapsed time of the invocation that finished the run (phases overlap with --parallel-arms)
    metrics["wall_clock"]["total"] = round(time.perf_counter() - t_run, 3)
    atomic_write_json(out / "metrics.json", metrics)
    return metrics


def scratch_arm(cfg: RunConfig, hooks: Hooks, val: Evaluator) -> ArmResult:
    """The from-scratch arm: fresh networks, empty replay, random warm-up. Needs neither the
    corrections nor the prior, so it can run beside them."""
    actor, critic = make_nets(cfg, "scratch/init")
    sac = SAC(
        actor,
        critic,
        copy.deepcopy(critic),
        sac_config(cfg),
        torch_gen(cfg.seed, "scratch/sample", cfg.device),
    )
    replay = make_replay(cfg, "scratch", None, cfg.scratch_steps)
    return train_arm(
        "scratch",
        cfg,
        sac,
        replay,
        val,
        cfg.scratch_steps,
        cfg.learning_starts,
        Path(cfg.out) / "state" / "scratch.pt",
        hooks,
    )


def _scratch_worker(cfg_dict: dict) -> ArmResult:
    """Child-process entry of ``--parallel-arms``: same config, same streams, same numbers."""
    cfg = RunConfig(**cfg_dict)
    tune_malloc()
    torch.set_num_threads(cfg.torch_threads)
    hooks = Hooks(dataclasses.replace(cfg, quiet=True, rerun=False), Path(cfg.out))
    hooks.install_signals()
    val = Evaluator(cfg.env_id, seed_sets(cfg)["validation"], cfg.success_radius)
    return scratch_arm(cfg, hooks, val)


def _run(cfg: RunConfig, out: Path, state: Path, hooks: Hooks, wall: dict) -> dict:
    seeds = seed_sets(cfg)
    scratch_job = None
    if cfg.parallel_arms and "scratch" in cfg.arm_list():
        # a second process from the start: it shares nothing with corrections -> prior -> HIL
        pool = ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn"))
        hooks.children.append(pool)
        scratch_job = pool.submit(_scratch_worker, dataclasses.asdict(cfg))
    # -- corrections
    t = time.perf_counter()
    corr_path = out / "corrections.pt"
    if cfg.resume and corr_path.is_file():
        corr = safe_torch_load(corr_path)
    else:
        corr = collect_corrections(cfg.env_id, seeds["corrections"], cfg.success_radius)
        atomic_torch_save(corr_path, corr)
    wall["corrections"] = time.perf_counter() - t
    n_tr = corr["obs"].shape[0]
    expert_return = float(corr["episode_return"].mean())
    say(
        cfg,
        f"corrections: {cfg.corr_episodes} episodes, {n_tr} transitions, expert return "
        f"{expert_return:.3f}, final distance {float(corr['final_dist'].mean()):.4f} m",
    )

    def fresh_replay(arm: str, online_capacity: int, with_corr: bool) -> Replay:
        extra = cfg.hil_steps if (cfg.interventions and arm == "hil") else 0
        return make_replay(cfg, arm, corr if with_corr else None, online_capacity, extra)

    val = Evaluator(cfg.env_id, seeds["validation"], cfg.success_radius)
    test = Evaluator(cfg.env_id, seeds["test"], cfg.success_radius)
    t = time.perf_counter()
    random_val = val(RandomPolicy(stream_seed(cfg.seed, "random-eval")))
    expert_val = val(ScriptedExpert())
    wall["eval_baselines"] = time.perf_counter() - t

    # -- AWAC prior
    t = time.perf_counter()
    prior_path = state / "prior.pt"
    actor, critic = make_nets(cfg, "prior/init")
    if cfg.resume and prior_path.is_file():
        snap = safe_torch_load(prior_path)
        actor.load_state_dict(snap["actor"])
        critic.load_state_dict(snap["critic"])
        critic_target = copy.deepcopy(critic)
        critic_target.load_state_dict(snap["critic_target"])
        prior_hist = snap["history"]
        wall["prior"] = float(snap["wall"])
    else:
        bar = hooks.progress("prior", cfg.prior_steps)

        def on_step(step: int, info: dict) -> None:
            hooks.check_interrupt()
            hooks.on_prior(step, info)
            bar.update(step - bar.n)

        actor, critic, critic_target, prior_hist = build_prior(cfg, corr, on_step)
        bar.close()
        wall["prior"] = time.perf_counter() - t
        atomic_torch_save(
            prior_path,
            {
                "actor": actor.state_dict(),
                "critic": critic.state_dict(),
                "critic_target": critic_target.state_dict(),
                "history": prior_hist,
                "wall": wall["prior"],
            },
        )
    atomic_torch_save(out / "prior_actor.pt", actor_checkpoint(actor, cfg))
    prior_val = val(TorchPolicy(actor))
    prior_test = test(TorchPolicy(actor))
    say(
        cfg,
        f"prior: eval distance {prior_val.mean_dist:.4f} m, test success "
        f"{prior_test.successes}/{prior_test.n} (AWAC, {cfg.prior_steps} steps, "
        f"{wall['prior']:.1f} s)",
    )

    # -- the two online arms, one loop (train_arm); scratch may already be running beside us
    results: dict[str, ArmResult] = {}
    if "hil" in cfg.arm_list():  # primed actor and critics; corrections pre-loaded; no warm-up
        a, c, ct = copy.deepcopy(actor), copy.deepcopy(critic), copy.deepcopy(critic_target)
        sac = SAC(a, c, ct, sac_config(cfg), torch_gen(cfg.seed, "hil/sample", cfg.device))
        results["hil"] = train_arm(
            "hil",
            cfg,
            sac,
            fresh_replay("hil", cfg.hil_steps, True),
            val,
            cfg.hil_steps,
            0,
            state / "hil.pt",
            hooks,
        )
    if "scratch" in cfg.arm_list():
        if scratch_job is None:
            results["scratch"] = scratch_arm(cfg, hooks, val)
        else:
            results["scratch"] = scratch_job.result()
            for s, d, sr in zip(
                *(results["scratch"].curve[k] for k in ("steps", "dist", "success_rate")),
                strict=True,
            ):
                hooks.on_eval("scratch", s, EvalResult(np.array([d]), np.zeros(1), 1.0), sr)
    for arm, r in results.items():
        wall[arm] = r.wall

    # -- test-set evaluation of each arm's best and final policy
    t = time.perf_counter()
    tests: dict[str, dict] = {"prior": _eval_dict(prior_test)}
    for arm, r in results.items():
        for which, sd in (
            ("best", r.best_actor),
            ("final", r.final_actor),
            ("online", r.online_best_actor),
        ):
            pol, _ = make_nets(cfg, "eval/shell")
            pol.load_state_dict(sd)
            tests[f"{arm}_{which}"] = _eval_dict(test(TorchPolicy(pol)))
            if which == "online":
                continue
            if which == "best":
                atomic_torch_save(
                    out / f"{arm}_actor.pt",
                    actor_checkpoint(pol, cfg, {"online_step": r.best_step}),
                )
            else:
                atomic_torch_save(
                    out / f"{arm}_final_actor.pt",
                    actor_checkpoint(
                        pol,
                        cfg,
                        {"online_step": cfg.hil_steps if arm == "hil" else cfg.scratch_steps},
                    ),
                )
    wall["final_eval"] = time.perf_counter() - t
    val.close()
    test.close()

    m = build_metrics(
        cfg, corr, prior_val, random_val, expert_val, results, tests, wall, prior_hist
    )
    if hooks.rec is not None:
        rates = {"prior": tests["prior"]["success_rate"]}
        rates |= {arm: tests[f"{arm}_best"]["success_rate"] for arm in results}
        hooks.rec.log_final(rates)
        for arm in results:
            pol, _ = make_nets(cfg, "eval/shell")
            pol.load_state_dict(results[arm].best_actor)
            env = gym.make(cfg.env_id, success_radius=cfg.success_radius)
            hooks.rec.log_rollout(arm, env, TorchPolicy(pol), seeds["test"].start)
            env.close()
    from eval.plots import plot_run_curve

    plot_run_curve(m, out / "curve.png")
    if cfg.video:
        from hilserl.policies import load_policy
        from hilserl.render import render_rollouts

        pols = {n: load_policy(n, out) for n in results}
        render_rollouts(pols, list(seeds["test"])[:3], out / "video.mp4")
    return m


def build_metrics(
    cfg, corr, prior_val, random_val, expert_val, results, tests, wall, prior_hist
) -> dict:
    thr = cfg.threshold
    m = {
        "seed": cfg.seed,
        "env_id": cfg.env_id,
        "threshold": thr,
        "success_radius": cfg.success_radius,
        "corr_episodes": cfg.corr_episodes,
        "corr_transitions": int(corr["obs"].shape[0]),
        "expert_return": float(corr["episode_return"].mean()),
        "n_pooled": cfg.eval_episodes,
        "hil_steps": cfg.hil_steps,
        "scratch_steps": cfg.scratch_steps,
        "random_eval_dist": random_val.mean_dist,
        "expert_eval_dist": expert_val.mean_dist,
        "prior_eval_dist": prior_val.mean_dist,
        "prior_test_dist": tests["prior"]["dist"],
        "prior_success_rate": tests["prior"]["success_rate"],
        "prior_successes": tests["prior"]["successes"],
        "arms": list(results),
        "curves": {a: r.curve for a, r in results.items()},
        "prior_history": prior_hist,
        "interventions": results["hil"].interventions if "hil" in results else 0,
        "wall_clock": {k: round(v, 3) for k, v in wall.items()},
        "selection": "best checkpoint chosen on validation seeds; success rates on test seeds",
    }
    if cfg.swept:
        m["swept"] = {"flag": cfg.swept, "value": getattr(cfg, cfg.swept.replace("-", "_"))}
    k_prior, n = tests["prior"]["successes"], tests["prior"]["n"]
    for arm in ARMS:
        if arm not in results:  # arm not run (--arms): its figures are absent, not invented
            m |= {f"{arm}_{k}": None for k in ("steps_to_threshold", "best_dist", "best_step",
                  "success_rate", "successes", "final_dist", "final_success_rate",
                  "final_successes", "online_best_dist", "online_max_dist")}  # fmt: skip
            continue
        r = results[arm]
        b, f, o = tests[f"{arm}_best"], tests[f"{arm}_final"], tests[f"{arm}_online"]
        online = [d for s, d in zip(r.curve["steps"], r.curve["dist"], strict=True) if s > 0]
        f_lo, f_hi = newcombe_diff_interval(f["successes"], n, k_prior, n)
        o_lo, o_hi = newcombe_diff_interval(o["successes"], n, k_prior, n)
        m |= {
            f"{arm}_steps_to_threshold": steps_to_threshold(r.curve["steps"], r.curve["dist"], thr),
            f"{arm}_online_best_step": r.online_best_step,
            f"{arm}_online_successes": o["successes"],
            f"{arm}_online_success_rate": o["success_rate"],
            f"{arm}_online_test_dist": o["dist"],
            # the online policy against the prior alone: does fine-tuning improve it?
            f"{arm}_final_vs_prior_ci": [f_lo, f_hi],
            f"{arm}_online_vs_prior_ci": [o_lo, o_hi],
            f"{arm}_best_dist": r.best_dist,
            f"{arm}_best_step": r.best_step,
            f"{arm}_test_dist": b["dist"],
            f"{arm}_success_rate": b["success_rate"],
            f"{arm}_successes": b["successes"],
            f"{arm}_final_dist": f["dist"],
            f"{arm}_final_success_rate": f["success_rate"],
            f"{arm}_final_successes": f["successes"],
            f"{arm}_online_best_dist": min(online) if online else None,
            f"{arm}_online_max_dist": max(online) if online else None,
        }
    if "hil" in results and "scratch" in results:
        lo, hi = newcombe_diff_interval(m["hil_successes"], n, m["scratch_successes"], n)
        m |= {"diff_ci_lo": lo, "diff_ci_hi": hi, "gap_significant": bool(lo > 0 or hi < 0)}
    else:
        m |= {"diff_ci_lo": None, "diff_ci_hi": None, "gap_significant": None}
    return m


def format_summary(m: dict) -> str:
    """The headline and the ablation, as printed at the end of ``hilserl run``."""
    n = m["n_pooled"]

    def sts(v, arm=""):
        if arm and m[f"{arm}_successes"] is None:
            return "not run"
        return "not reached" if v is None else f"{v:,}"

    def succ(k):
        lo, hi = wilson_interval(k, n)
        return f"{k:>2}/{n} = {k / n:.2f} [{lo:.2f}, {hi:.2f}]"

    def row(name, arm):
        if m[f"{arm}_successes"] is None:
            return f"  {name:<24}(not run)"
        return (
            f"  {name:<24}{succ(m[f'{arm}_successes']):<28}"
            f"{m[f'{arm}_best_dist']:>10.4f}{m[f'{arm}_final_dist']:>12.4f}"
        )

    def ci(key):
        v = m.get(key)
        return "n/a" if v is None else f"[{v[0]:+.2f}, {v[1]:+.2f}]"

    if m["diff_ci_lo"] is None:
        diff = "  difference HIL - scratch: n/a (one arm not run)"
    else:
        sig = m["gap_significant"]
        diff = (
            f"  difference HIL - scratch: [{m['diff_ci_lo']:+.2f}, {m['diff_ci_hi']:+.2f}] "
            f"({'significant' if sig else 'not significant'}: "
            f"{'excludes' if sig else 'includes'} zero)"
        )
    hil_online = (
        ""
        if m["hil_successes"] is None
        else f"  HIL-SERL online policy vs prior alone: final {ci('hil_final_vs_prior_ci')}, "
        f"best after step 0 {ci('hil_online_vs_prior_ci')}; worst online eval "
        f"{m['hil_online_max_dist']:.4f} m"
    )
    lines = [
        f"headline (seed {m['seed']}, threshold {m['threshold']:.2f} m): samples-to-threshold "
        f"HIL-SERL {sts(m['hil_steps_to_threshold'], 'hil')}, "
        f"scratch {sts(m['scratch_steps_to_threshold'], 'scratch')}",
        f"random policy {m['random_eval_dist']:.3f} m, expert {m['expert_eval_dist']:.4f} m "
        f"(validation seeds)",
        "",
        f"ablation (success at {m['success_radius']:.2f} m on {n} test seeds, Wilson 95% CI)",
        f"  {'arm':<24}{'success':<28}{'best dist':>10}{'final dist':>12}",
        f"  {'prior alone (0 online)':<24}{succ(m['prior_successes']):<28}"
        f"{m['prior_eval_dist']:>10.4f}{m['prior_test_dist']:>12.4f}",
        row("scratch", "scratch"),
        row("HIL-SERL", "hil"),
        "  final online policy success: "
        + ", ".join(
            f"{name} {m[f'{arm}_final_successes']}/{n}"
            for name, arm in (("HIL-SERL", "hil"), ("scratch", "scratch"))
            if m[f"{arm}_final_successes"] is not None
        ),
        diff,
        hil_online,
        "",
        "wall-clock: " + ", ".join(f"{k} {v:.1f} s" for k, v in m["wall_clock"].items()),
    ]
    return "\n".join(lines)
