"""The metrics schema of a run (``metrics.json``): every figure the ledgers and reports read."""

from __future__ import annotations

from eval.stats import newcombe_diff_interval, steps_to_threshold
from hilserl.config import ARMS
from hilserl.core.evaluate import EvalResult
from hilserl.experiment.kinds import KINDS, arm_config

# 2: "dist" became "metric" in every key (a task's graded metric can be anything)
SCHEMA = 2


def upgrade(m: dict) -> dict:
    """A metrics.json of any schema, in today's: schema 1 files get their keys renamed."""
    if m.get("schema", 1) >= SCHEMA:
        return m

    def fix(d):
        if isinstance(d, dict):
            return {("metric" if k == "dist" else k.replace("_dist", "_metric")): fix(v)
                    for k, v in d.items()}  # fmt: skip
        return d

    return fix(m) | {"schema": SCHEMA}


def eval_dict(r: EvalResult) -> dict:
    return {
        "metric": r.mean_metric,
        "success_rate": r.success_rate,
        "successes": r.successes,
        "n": r.n,
    }


def arm_settings(cfg, arm: str) -> str:
    """What an arm actually ran with, in words: the ledger prints it, so no reader has to guess
    which stabilizers each arm had (scratch has no corrections: no symmetric sampling, no BC)."""
    c = arm_config(cfg, arm)
    parts = [f"UTD {c.utd}", f"gamma {c.gamma:g}", f"E={c.n_critics}"]
    if c.actor_utd > 1:
        parts.append(f"actor UTD {c.actor_utd}")
    if c.target_subset:
        parts.append(f"target subset {c.target_subset}")
    if c.layer_norm:
        parts.append("LayerNorm")
    parts.append(f"auto-alpha from {c.alpha:g}" if c.auto_alpha else f"alpha {c.alpha:g}")
    parts.append(f"log-std init {c.log_std_init:g}")
    if KINDS[arm].primed:
        parts.append("prior (" + ("entropy-consistent " if c.prior_entropy else "")
                     + f"AWAC {c.awac_loss}) + corrections in replay")  # fmt: skip
        if c.symmetric:
            parts.append("symmetric sampling")
        if c.actor_objective == "sac_bc":
            parts.append(f"BC term {c.bc_weight:g} decaying over {c.bc_decay_steps:,}")
        elif c.actor_objective == "awac":
            parts.append("online AWAC actor")
        if c.interventions:
            parts.append(
                f"interventions (patience {c.intervene_patience}, {c.intervene_steps} steps)"
            )
    else:
        parts.append(f"{c.learning_starts:,} random warm-up steps")
    return ", ".join(parts)


def build_metrics(
    cfg, corr, prior_val, random_val, expert_val, results, tests, wall, prior_hist
) -> dict:
    thr = cfg.threshold
    m = {
        "schema": SCHEMA,
        "seed": cfg.seed,
        "env_id": cfg.env_id,
        "threshold": thr,
        "success_radius": cfg.success_radius,
        "corr_episodes": cfg.corr_episodes,
        "corr_transitions": int(corr["obs"].shape[0]),
        "expert_return": float(corr["episode_return"].mean()),
        # every success count is out of the test episodes (validation: the curve, the choice)
        "n_pooled": tests["prior"]["n"],
        "n_validation": cfg.eval_episodes,
        "hil_steps": cfg.hil_steps,
        "eval_interval": cfg.eval_interval,
        "scratch_steps": cfg.scratch_steps,
        "random_eval_metric": random_val.mean_metric,
        "expert_eval_metric": expert_val.mean_metric,
        "prior_eval_metric": prior_val.mean_metric,
        "prior_test_metric": tests["prior"]["metric"],
        "prior_success_rate": tests["prior"]["success_rate"],
        "prior_successes": tests["prior"]["successes"],
        "arms": list(results),
        "preset": cfg.preset,
        "arm_settings": {a: arm_settings(cfg, a) for a in results},
        "curves": {a: r.curve for a, r in results.items()},
        # critic loss, Q mean, actor loss, entropy, alpha, BC weight: means between evaluations
        "diagnostics": {a: r.diag for a, r in results.items()},
        "prior_history": prior_hist,
        "interventions": results["hil"].interventions if "hil" in results else 0,
        "online_episodes": {a: r.episodes for a, r in results.items()},
        "intervened_episodes": results["hil"].iv_episodes if "hil" in results else 0,
        "wall_clock": {k: round(v, 3) for k, v in wall.items()},
        "selection": "best checkpoint chosen on validation seeds; success rates on test seeds",
    }
    if cfg.swept:
        m["swept"] = {"flag": cfg.swept, "value": getattr(cfg, cfg.swept.replace("-", "_"))}
    k_prior, n = tests["prior"]["successes"], tests["prior"]["n"]
    for arm in ARMS:
        if arm not in results:  # arm not run (--arms): its figures are absent, not invented
            m |= {f"{arm}_{k}": None for k in ("steps_to_threshold", "best_metric", "best_step",
                  "success_rate", "successes", "final_metric", "final_success_rate",
                  "final_successes", "online_best_metric", "online_max_metric")}  # fmt: skip
            continue
        r = results[arm]
        b, f, o = tests[f"{arm}_best"], tests[f"{arm}_final"], tests[f"{arm}_online"]
        online = [d for s, d in zip(r.curve["steps"], r.curve["metric"], strict=True) if s > 0]
        f_lo, f_hi = newcombe_diff_interval(f["successes"], n, k_prior, n)
        o_lo, o_hi = newcombe_diff_interval(o["successes"], n, k_prior, n)
        m |= {
            f"{arm}_steps_to_threshold": steps_to_threshold(
                r.curve["steps"], r.curve["metric"], thr
            ),
            f"{arm}_online_best_step": r.online_best_step,
            f"{arm}_online_successes": o["successes"],
            f"{arm}_online_success_rate": o["success_rate"],
            f"{arm}_online_test_metric": o["metric"],
            # the online policy against the prior alone: does fine-tuning improve it?
            f"{arm}_final_vs_prior_ci": [f_lo, f_hi],
            f"{arm}_online_vs_prior_ci": [o_lo, o_hi],
            f"{arm}_best_metric": r.best_metric,
            f"{arm}_best_step": r.best_step,
            f"{arm}_test_metric": b["metric"],
            f"{arm}_success_rate": b["success_rate"],
            f"{arm}_successes": b["successes"],
            f"{arm}_final_metric": f["metric"],
            f"{arm}_final_success_rate": f["success_rate"],
            f"{arm}_final_successes": f["successes"],
            f"{arm}_online_best_metric": min(online) if online else None,
            f"{arm}_online_max_metric": max(online) if online else None,
        }
    if "hil" in results and "scratch" in results:
        lo, hi = newcombe_diff_interval(m["hil_successes"], n, m["scratch_successes"], n)
        m |= {"diff_ci_lo": lo, "diff_ci_hi": hi, "gap_significant": bool(lo > 0 or hi < 0)}
    else:
        m |= {"diff_ci_lo": None, "diff_ci_hi": None, "gap_significant": None}
    return m
