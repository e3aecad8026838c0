"""Ledgers over training seeds, computed from saved runs only (never training, never writing).

Every interval here is recomputed from the saved success counts with
``eval.stats``; the intervals a run wrote itself are never read back.
"""

from __future__ import annotations

import csv
import io
import json
import statistics

from eval.runs import ARM_NAMES, ARMS, check_comparable, group_runs, measured_on
from eval.stats import (
    excludes_zero,
    newcombe_diff_interval,
    stratified_bootstrap,
    wilson_interval,
)
from hilserl.config import ARMS as ONLINE_ARMS

# ----------------------------------------------------------------------------- the ledger


def _success(k: int, n: int, prefix: str = "") -> dict:
    lo, hi = wilson_interval(k, n)  # recomputed from counts, never read from the run's file
    return {f"{prefix}successes": k, f"{prefix}success_rate": k / n,
            f"{prefix}ci_lo": lo, f"{prefix}ci_hi": hi}  # fmt: skip


def _censored_median(values: list[int | None]) -> float | None:
    # a seed that never clears counts as "beyond any budget", not as missing
    median = statistics.median(float("inf") if v is None else v for v in values)
    return None if median == float("inf") else median


def _arm_row(run: dict, arm: str) -> dict:
    n, prior = run["n_pooled"], run["prior_eval_metric"]
    if arm == "prior":  # zero online samples: start, best and final are the same policy
        steps = 0 if prior < run["threshold"] else None
        budget = best_step = 0
        best = prior
        # hilserl runs pick "best" on validation seeds and measure "final" on test seeds
        final = run.get("prior_test_metric", prior)
        k = k_final = run["prior_successes"]
    else:
        keys = ("steps_to_threshold", "steps", "best_metric", "best_step", "final_metric")
        steps, budget, best, best_step, final = (run[f"{arm}_{key}"] for key in keys)
        k, k_final = run[f"{arm}_successes"], run[f"{arm}_final_successes"]
    return {"seed": run["seed"], "arm": arm, "steps_to_threshold": steps, "budget": budget,
            "n": n, **_success(k, n), "best_metric": best, "best_step": best_step,
            "final_metric": final, **_success(k_final, n, "final_"),
            "expert_steps": _expert_steps(run, arm), "run_dir": run.get("run_dir")}  # fmt: skip


def _expert_steps(run: dict, arm: str) -> int:
    """Human effort: the expert's steps an arm learned from, demonstrations plus interventions
    (the scratch arm: none)."""
    if arm == "scratch":
        return 0
    live = int(run.get("interventions") or 0) if arm == "hil" else 0
    return int(run.get("corr_transitions") or 0) + live


def _vs_prior_row(run: dict, arm: str, after: int) -> dict:
    """An arm's final online policy against the prior alone (test seeds, Newcombe), and the
    worst validation eval after ``after`` online steps against the prior's (step 0)."""
    n, k_prior, k = run["n_pooled"], run["prior_successes"], run[f"{arm}_final_successes"]
    lo, hi = newcombe_diff_interval(k, n, k_prior, n)
    c = run["curves"][arm]
    later = [sr for st, sr in zip(c["steps"], c["success_rate"], strict=True) if st > after]
    prior_sr = c["success_rate"][0] if c["steps"] and c["steps"][0] == 0 else None
    return {"seed": run["seed"], "arm": arm, "final_successes": k, "prior_successes": k_prior,
            "n": n, "diff": (k - k_prior) / n, "ci_lo": lo, "ci_hi": hi,
            "excludes_zero": excludes_zero(lo, hi), "after": after,
            "worst_later_eval": min(later) if later else None,
            "prior_eval": prior_sr if arm == "hil" else None}  # fmt: skip


def _diff_row(run: dict) -> dict:
    n, k_hil, k_scratch = run["n_pooled"], run["hil_successes"], run["scratch_successes"]
    lo, hi = newcombe_diff_interval(k_hil, n, k_scratch, n)
    return {"seed": run["seed"], "hil_successes": k_hil, "scratch_successes": k_scratch, "n": n,
            "diff": (k_hil - k_scratch) / n, "ci_lo": lo, "ci_hi": hi,
            "excludes_zero": excludes_zero(lo, hi)}  # fmt: skip


def _ablation_row(rows: list[dict], arm: str) -> dict:
    # pooling counts every eval episode of every seed as one Bernoulli draw; the spread between
    # seeds is in the per-seed rows, not in this interval
    rows = [r for r in rows if r["arm"] == arm]
    k, k_final, n = (sum(r[key] for r in rows) for key in ("successes", "final_successes", "n"))
    steps = [r["steps_to_threshold"] for r in rows]
    return {"arm": arm, "seeds": len(rows), "n": n, **_success(k, n),
            "mean_best_metric": statistics.fmean(r["best_metric"] for r in rows),
            **_success(k_final, n, "final_"),
            "mean_final_metric": statistics.fmean(r["final_metric"] for r in rows),
            "median_steps_to_threshold": _censored_median(steps),
            "cleared": sum(s is not None for s in steps),
            "mean_expert_steps": statistics.fmean(r["expert_steps"] for r in rows),
            **_iqm([r["final_success_rate"] for r in rows])}  # fmt: skip


def _iqm(rates: list[float]) -> dict:
    """The seeds' final success rates as rliable aggregates them: IQM, stratified bootstrap."""
    point, lo, hi = stratified_bootstrap({"task": rates})
    return {"final_iqm": point, "final_iqm_lo": lo, "final_iqm_hi": hi}


def _summary(ablation: dict, rows: list[dict], diffs: list[dict]) -> str:
    parts = []
    for arm in ONLINE_ARMS:
        if arm not in ablation:
            continue
        ab, name = ablation[arm], ARM_NAMES[arm]
        of = f"{ab['cleared']}/{ab['seeds']}"
        at = {r["steps_to_threshold"] for r in rows if r["arm"] == arm}
        if len(at) == 1 and None not in at:
            parts.append(f"{name} clears at {at.pop():,} on {of} seeds")
        else:
            parts.append(f"{name} median {_steps(ab['median_steps_to_threshold'])} ({of} cleared)")
    if not diffs:
        return "; ".join(parts)
    hits = [d for d in diffs if d["excludes_zero"]]
    against = sum(d["diff"] < 0 for d in hits)
    gap = f"success gap (HIL - scratch) excludes zero on {len(hits)}/{len(diffs)} seeds"
    return "; ".join([*parts, gap + (f" ({against} in scratch's favour)" if against else "")])


def build_ledger(runs: list[dict]) -> dict:
    """Per seed x arm rows, per-seed HIL - scratch difference CIs, the ablation and a summary line,
    one group per swept value (a single group when the runs are not a sweep)."""
    if not runs:
        raise ValueError("no finished runs to build a ledger from")
    groups = []
    for swept, group in group_runs(runs):
        seeds = [r["seed"] for r in group]
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"a seed appears twice: {[r.get('run_dir') for r in group]}")
        check_comparable(group)
        env_id, threshold, radius = (group[0][k] for k in ("env_id", "threshold", "success_radius"))
        labels = {r.get("label") for r in group}
        # an arm a run did not run (--arms) has no rows, rather than invented ones
        arms = [a for a in ARMS if a == "prior" or all(a in r["curves"] for r in group)]
        rows = [_arm_row(r, arm) for r in group for arm in arms]
        both = "hil" in arms and "scratch" in arms
        diffs = [_diff_row(r) for r in group] if both else []
        after = group[0].get("eval_interval") or 0  # the first eval is allowed to dip
        vs_prior = [_vs_prior_row(r, a, after) for r in group for a in arms if a != "prior"]
        ablation = {arm: _ablation_row(rows, arm) for arm in arms}
        settings = {a: group[0].get("arm_settings", {}).get(a) for a in arms if a != "prior"}
        if group[0].get("reward"):
            settings["reward"] = _reward_line(group[0])
        settings["measured on"] = measured_on(group)
        groups.append({"swept": swept, "label": labels.pop() if len(labels) == 1 else None,
                       "env_id": env_id, "threshold": threshold, "success_radius": radius,
                       "seeds": seeds, "rows": rows, "diffs": diffs, "vs_prior": vs_prior,
                       "ablation": list(ablation.values()),
                       "settings": {a: v for a, v in settings.items() if v},
                       "classifier": [_classifier_row(r) for r in group if r.get("classifier")],
                       "summary": _summary(ablation, rows, diffs)})  # fmt: skip
    return {"groups": groups, "unfinished": []}


# ----------------------------------------------------------------------------- renderers


def _steps(value: float | None) -> str:
    return "not reached" if value is None else f"{value:,.0f}"


def _ci(r: dict, prefix: str = "") -> str:
    k, lo, hi = (r[f"{prefix}{key}"] for key in ("successes", "ci_lo", "ci_hi"))
    return f"{k}/{r['n']} {k / r['n']:.2f} [{lo:.2f}, {hi:.2f}]"


# (title, [(column header, cell formatter)]) for each view of a group
VIEWS = {
    "rows": ("per seed (best checkpoint; final = the online policy at the end of the run)", [
        ("seed", lambda r: str(r["seed"])),
        ("arm", lambda r: ARM_NAMES[r["arm"]]),
        ("samples to threshold", lambda r: _steps(r["steps_to_threshold"])),
        ("success k/N [95% CI]", _ci),
        ("best dist (m) @ step", lambda r: f"{r['best_metric']:.4f} @ {r['best_step']:,}"),
        ("final success k/N [95% CI]", lambda r: _ci(r, "final_")),
        ("final dist (m)", lambda r: f"{r['final_metric']:.4f}"),
        ("expert steps", lambda r: f"{r['expert_steps']:,}"),
    ]),
    "diffs": ("success difference HIL - scratch, best checkpoints (Newcombe hybrid score)", [
        ("seed", lambda d: str(d["seed"])),
        ("HIL", lambda d: f"{d['hil_successes']}/{d['n']}"),
        ("scratch", lambda d: f"{d['scratch_successes']}/{d['n']}"),
        ("diff", lambda d: f"{d['diff']:+.2f}"),
        ("95% CI", lambda d: f"[{d['ci_lo']:+.2f}, {d['ci_hi']:+.2f}]"),
        ("excludes 0", lambda d: "yes" if d["excludes_zero"] else "no"),
    ]),
    "vs_prior": ("final online policy - prior alone, test seeds (Newcombe); worst validation "
                 "eval after the first one, against the prior's", [
        ("seed", lambda d: str(d["seed"])),
        ("arm", lambda d: ARM_NAMES[d["arm"]]),
        ("final", lambda d: f"{d['final_successes']}/{d['n']}"),
        ("prior", lambda d: f"{d['prior_successes']}/{d['n']}"),
        ("diff", lambda d: f"{d['diff']:+.2f}"),
        ("95% CI", lambda d: f"[{d['ci_lo']:+.2f}, {d['ci_hi']:+.2f}]"),
        ("excludes 0", lambda d: "yes" if d["excludes_zero"] else "no"),
        ("worst eval after first / prior's", lambda d: _worst(d)),
    ]),
    "ablation": ("ablation, pooled over seeds", [
        ("arm", lambda a: ARM_NAMES[a["arm"]]),
        ("success k/N [95% CI]", _ci),
        ("mean best dist (m)", lambda a: f"{a['mean_best_metric']:.4f}"),
        ("final success k/N [95% CI]", lambda a: _ci(a, "final_")),
        ("mean final dist (m)", lambda a: f"{a['mean_final_metric']:.4f}"),
        ("final success IQM over seeds [95% CI]",
         lambda a: f"{a['final_iqm']:.2f} [{a['final_iqm_lo']:.2f}, {a['final_iqm_hi']:.2f}]"),
        ("median samples to threshold", lambda a: _steps(a["median_steps_to_threshold"])),
        ("cleared", lambda a: f"{a['cleared']}/{a['seeds']}"),
        ("expert steps (mean)", lambda a: f"{a['mean_expert_steps']:,.0f}"),
    ]),
    "classifier": ("learned reward (HIL-SERL arm): classifier quality on held-out states; "
                   "online episodes it ended and how many on a false positive; its claims on "
                   "the final policy's test episodes against the true success", [
        ("seed", lambda c: str(c["seed"])),
        ("pos/neg", lambda c: f"{c['positives']}/{c['negatives']}"),
        ("precision", lambda c: _f3(c["precision"])),
        ("recall", lambda c: _f3(c["recall"])),
        ("FPR", lambda c: _f3(c["fpr"])),
        ("ended / of them FP", lambda c: f"{c['pred_ends']} / {c['fp_ends']}"),
        ("online episodes", lambda c: str(c["episodes"])),
        ("test: claimed (true) / true success",
         lambda c: f"{c['claimed']} ({c['claimed_true']}) / {c['true_final']} of {c['claims_n']}"),
        ("warnings", lambda c: str(c["warnings"])),
    ]),
}  # fmt: skip


def _reward_line(r: dict) -> str:
    if r["reward"] == "oracle":
        return (
            "the true success through the classifier pipeline (oracle: the control for "
            "--reward classifier); evaluation on the sparse env"
        )
    if r["reward"] != "classifier":
        return "the env's reward" if r["reward"] == "env" else f"the env's {r['reward']} reward"
    tau = r["classifier"]["tau"]
    return (f"a success classifier's (tau {tau}); evaluation on the true success, the sparse "
            "env")  # fmt: skip


def _classifier_row(r: dict) -> dict:
    c = r["classifier"]
    q, tot = c["heldout"], c["online"].get("hil", {}).get("total", {})
    claims = c["test_claims"].get("hil", {})
    return {"seed": r["seed"], "precision": q["precision"], "recall": q["recall"],
            "fpr": q["fpr"], "positives": c["data"]["positives"],
            "negatives": c["data"]["negatives"], "pred_ends": tot.get("pred_ends"),
            "fp_ends": tot.get("fp_ends"), "episodes": tot.get("episodes"),
            "claimed": claims.get("claimed"), "claimed_true": claims.get("claimed_true"),
            "claims_n": claims.get("episodes"),
            "true_final": r.get("hil_final_successes"),
            "warnings": len(c.get("warnings", []))}  # fmt: skip


def _f3(v) -> str:
    return "n/a" if v is None else f"{v:.3f}"


def _worst(d: dict) -> str:
    w = d["worst_later_eval"]
    shown = "-" if w is None else f"{w:.2f}"
    return shown if d["prior_eval"] is None else f"{shown} / {d['prior_eval']:.2f}"


def _tables(group: dict):
    for key, (title, columns) in VIEWS.items():
        if group.get(key):
            yield title, [h for h, _ in columns], [[f(r) for _, f in columns] for r in group[key]]


def _settings(group: dict) -> list[str]:
    return [f"{ARM_NAMES.get(a, a)}: {v}" for a, v in group.get("settings", {}).items()]


def _title(group: dict) -> str:
    swept, label = group["swept"], group["label"]
    head = "".join(f"{x}: " for x in (swept and f"--{swept['flag']} {swept['value']}", label) if x)
    return (f"{head}{group['env_id']}, threshold {group['threshold']} m, "
            f"success radius {group['success_radius']} m, seeds {group['seeds']}")  # fmt: skip


def to_terminal(ledger: dict) -> str:
    """Aligned plain-text tables, one block per group, its summary line last."""
    lines = []
    for group in ledger["groups"]:
        lines += [_title(group), *_settings(group), ""]
        for title, header, body in _tables(group):
            widths = [max(map(len, col)) for col in zip(header, *body, strict=True)]
            fmt = "  ".join(f"{{:<{w}}}" for w in widths)
            lines += [title, fmt.format(*header), fmt.format(*("-" * w for w in widths))]
            lines += [fmt.format(*row).rstrip() for row in body] + [""]
        lines += [group["summary"], ""]
    lines += [f"not counted: {reason}" for reason in ledger["unfinished"]]
    return "\n".join(lines).rstrip() + "\n"


def to_markdown(ledger: dict) -> str:
    """GitHub Markdown: a heading per group, a table per view, the summary line in bold."""
    lines = []
    for group in ledger["groups"]:
        lines += [f"## {_title(group)}", ""]
        lines += [f"- {x}" for x in _settings(group)] + ([""] if group.get("settings") else [])
        for title, header, body in _tables(group):
            table = [header, ["---"] * len(header), *body]
            lines += [f"**{title}**", ""] + ["| " + " | ".join(r) + " |" for r in table] + [""]
        lines += [f"**{group['summary']}**", ""]
    lines += [f"- not counted: {reason}" for reason in ledger["unfinished"]]
    return "\n".join(lines).rstrip() + "\n"


def to_csv(ledger: dict) -> str:
    """One line per group x seed x arm; each carries its seed's HIL - scratch difference CI."""
    out, fields = io.StringIO(), None
    for group in ledger["groups"]:
        swept, diffs = group["swept"] or {}, {d["seed"]: d for d in group["diffs"]}
        none = {"diff": None, "ci_lo": None, "ci_hi": None, "excludes_zero": None}
        for row in group["rows"]:
            d = diffs.get(row["seed"], none)
            record = {"swept_flag": swept.get("flag"), "swept_value": swept.get("value"),
                      "label": group["label"], "threshold": group["threshold"], **row,
                      "diff": d["diff"], "diff_ci_lo": d["ci_lo"], "diff_ci_hi": d["ci_hi"],
                      "diff_excludes_zero": d["excludes_zero"]}  # fmt: skip
            if fields is None:
                fields = csv.DictWriter(out, fieldnames=list(record), lineterminator="\n")
                fields.writeheader()
            fields.writerow(record)
    return out.getvalue()


def to_json(ledger: dict) -> str:
    return json.dumps(ledger, indent=2) + "\n"
