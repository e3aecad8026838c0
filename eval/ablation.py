"""The online fine-tuning ablation: does a setting make the *online* policy better than the prior?

Each variant is a folder of finished runs (one per training seed), e.g. the output of
``hilserl sweep --out runs/ablation/<variant> ...``. Improvement is judged on the online policy
only: the final one, and the best checkpoint chosen after step 0 (never the prior itself).
Success is pooled over seeds and test episodes (each episode one Bernoulli draw; seed-to-seed
spread is in the per-seed columns) with a Wilson interval; the difference against the prior
alone is Newcombe's hybrid score interval on the pooled counts.
"""

from __future__ import annotations

import statistics
from pathlib import Path

import numpy as np

from eval.runs import check_comparable, find_runs, load_run
from eval.stats import (
    excludes_zero,
    iqm,
    newcombe_diff_interval,
    stratified_bootstrap,
    wilson_interval,
)

ABLATION_KEYS = ("hil_online_successes", "hil_online_best_metric", "hil_online_max_metric")


def load_variant(folder: Path, seeds: list[int] | None = None) -> list[dict]:
    """The finished runs under ``folder`` (only training seeds ``seeds``, when given)."""
    runs = []
    for d in find_runs([folder]):  # as every report finds them: symlinked seeds included
        run = load_run(d)
        if seeds and run["seed"] not in seeds:
            continue
        missing = [k for k in ABLATION_KEYS if k not in run]
        if missing:
            raise ValueError(f"{d}/metrics.json lacks {', '.join(missing)} (not an ablation run?)")
        runs.append(run)
    if not runs:
        among = f" of seeds {' '.join(map(str, seeds))}" if seeds else ""
        raise FileNotFoundError(f"no finished runs{among} under {folder}")
    check_comparable(runs)
    return sorted(runs, key=lambda r: r["seed"])


def _pooled(runs: list[dict], key: str) -> tuple[int, int]:
    return sum(r[key] for r in runs), sum(r["n_pooled"] for r in runs)


def _iv_rates(run: dict) -> tuple[float, float] | None:
    """The intervention rate (expert steps per online step) in the first and last eval interval."""
    c = run["curves"].get("hil") or {}
    iv, steps = c.get("interventions") or [], c.get("steps") or []
    if len(iv) < 2 or iv[-1] == 0:
        return None
    first = (iv[1] - iv[0]) / max(steps[1] - steps[0], 1)
    last = (iv[-1] - iv[-2]) / max(steps[-1] - steps[-2], 1)
    return first, last


def _episode_success(runs: list[dict]) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """HIL-SERL's online episodes that ended at the goal, whoever drove, in the first and the
    last eval interval, pooled over seeds as (successes, episodes); None for runs that predate
    the count."""
    out = [[0, 0], [0, 0]]
    for r in runs:
        c = r["curves"].get("hil") or {}
        k, n = c.get("ep_successes") or [], c.get("episodes") or []
        if len(k) < 2 or len(k) != len(n):
            return None
        for i, (a, b) in enumerate(((0, 1), (-2, -1))):
            out[i][0] += k[b] - k[a]
            out[i][1] += n[b] - n[a]
    return (tuple(out[0]), tuple(out[1])) if out[0][1] and out[1][1] else None


def variant_row(name: str, runs: list[dict]) -> dict:
    thr = runs[0]["threshold"]
    kp, n = _pooled(runs, "prior_successes")
    kf, _ = _pooled(runs, "hil_final_successes")
    ko, _ = _pooled(runs, "hil_online_successes")
    row = {
        "variant": name,
        "seeds": [r["seed"] for r in runs],
        "n": n,
        "prior": (kp, *wilson_interval(kp, n)),
        "final": (kf, *wilson_interval(kf, n)),
        "online_best": (ko, *wilson_interval(ko, n)),
        "final_vs_prior": newcombe_diff_interval(kf, n, kp, n),
        "online_vs_prior": newcombe_diff_interval(ko, n, kp, n),
        "mean_online_best_metric": statistics.fmean(r["hil_online_best_metric"] for r in runs),
        "mean_final_metric": statistics.fmean(r["hil_final_metric"] for r in runs),
        "steps_to_threshold": [r["hil_steps_to_threshold"] for r in runs],
        "worst_online_metric": max(r["hil_online_max_metric"] for r in runs),
        "collapsed_seeds": sum(r["hil_online_max_metric"] >= thr for r in runs),
        "interventions": sum(r.get("interventions", 0) for r in runs),
        "iv_rates": [x for x in map(_iv_rates, runs) if x is not None],
        "episode_success": _episode_success(runs),
        "hil_wall_s": statistics.fmean(r["wall_clock"]["hil"] for r in runs),
        "per_seed_final": [f"{r['hil_final_successes']}/{r['n_pooled']}" for r in runs],
        "seed_counts": {r["seed"]: (r["hil_final_successes"], r["n_pooled"]) for r in runs},
    }
    row["final_vs_prior_significant"] = excludes_zero(*row["final_vs_prior"])
    if all(r.get("scratch_successes") is not None for r in runs):
        ks, _ = _pooled(runs, "scratch_successes")
        row["scratch"] = (ks, *wilson_interval(ks, n))
        row["scratch_steps_to_threshold"] = [r["scratch_steps_to_threshold"] for r in runs]
    return row


def build(folders: list[Path], seeds: list[int] | None = None) -> list[dict]:
    return [variant_row(Path(f).name, load_variant(Path(f), seeds)) for f in folders]


def _succ(t) -> str:
    k, lo, hi = t
    return f"{k} [{lo:.2f},{hi:.2f}]"


def _steps(v) -> str:
    return "/".join("-" if s is None else f"{s // 1000}k" if s else "0" for s in v)


def _rates(rates) -> str:
    if not rates:
        return "-"
    first, last = (statistics.fmean(x[i] for x in rates) for i in (0, 1))
    return f"{first:.2f}->{last:.2f}"


def _episodes(v) -> str:
    if not v:
        return "-"
    (k0, n0), (k1, n1) = v
    return f"{k0}/{n0}->{k1}/{n1}"


COLUMNS = [
    ("variant", lambda r: r["variant"]),
    ("N", lambda r: str(r["n"])),
    ("prior", lambda r: _succ(r["prior"])),
    ("final online", lambda r: _succ(r["final"])),
    ("best online", lambda r: _succ(r["online_best"])),
    ("final - prior", lambda r: "[{:+.2f},{:+.2f}]".format(*r["final_vs_prior"])
     + ("*" if r["final_vs_prior_significant"] else "")),
    ("per seed", lambda r: " ".join(r["per_seed_final"])),
    ("best d", lambda r: f"{r['mean_online_best_metric']:.4f}"),
    ("final d", lambda r: f"{r['mean_final_metric']:.4f}"),
    ("worst d", lambda r: f"{r['worst_online_metric']:.3f}"),
    ("steps-to-thr", lambda r: _steps(r["steps_to_threshold"])),
    ("interv.", lambda r: str(r["interventions"])),
    ("iv rate first->last", lambda r: _rates(r["iv_rates"])),
    ("ep. success first->last", lambda r: _episodes(r.get("episode_success"))),
    ("HIL s", lambda r: f"{r['hil_wall_s']:.0f}"),
    ("scratch", lambda r: _succ(r["scratch"]) if "scratch" in r else "-"),
]  # fmt: skip

LEGEND = (
    "success at the success radius on held-out test seeds, pooled over seeds (k of N, Wilson 95%);"
    " final/best online = the last policy / the best checkpoint after step 0; final - prior ="
    " Newcombe 95% CI (* excludes zero); d = mean final distance (m); worst d = highest online"
    " eval distance on any seed (>= threshold is a collapse); steps-to-thr per seed; interv. ="
    " expert steps taken online, all seeds (each one an online sample); iv rate = expert steps per"
    " online step in the first and last eval interval, mean over seeds; ep. success = online"
    " episodes that ended at the goal, whoever drove, in the first and last eval interval, all"
    " seeds; HIL s ="
    " mean wall-clock of the online phase"
)


def to_text(rows: list[dict], markdown: bool = False) -> str:
    head = [c for c, _ in COLUMNS]
    body = [[f(r) for _, f in COLUMNS] for r in rows]
    text = _table(head, body, markdown) + "\n" + LEGEND + "\n"
    if len(rows) > 1:
        text += "\n" + comparison_text(rows, markdown)
    return text


def ranked(pooled: tuple[float, float], paired: tuple[float, float]) -> str:
    """``beats`` / ``loses`` where the pooled and the per-seed intervals of a difference both
    exclude zero on the same side, else ``no measurable difference``."""
    lo, hi = min(pooled[0], paired[0]), max(pooled[1], paired[1])
    return "beats" if lo > 0 else "loses" if hi < 0 else "no measurable difference"


def _counts_over(counts: dict, seeds) -> tuple[int, int]:
    """(successes, episodes) of per-seed ``counts`` pooled over ``seeds``."""
    return sum(counts[s][0] for s in seeds), sum(counts[s][1] for s in seeds)


def against_first(rows: list[dict], reps: int = 2000, seed: int = 0) -> list[dict]:
    """Each variant's final online success against the first variant's (the baseline), two ways:
    the pooled counts' difference over the seeds both ran (Newcombe; every test episode one draw, so
    it ignores how much seeds differ) and the mean of the per-seed differences over the same seeds,
    with a percentile bootstrap over them (seed-to-seed spread included, few seeds). A variant
    ``beats`` the baseline (or ``loses``) only when both intervals exclude zero on the same side; on
    fewer than two common seeds there is no per-seed interval, and the variant is not ranked. Also
    each variant's IQM of per-seed final success with its bootstrap interval."""
    base = rows[0]
    out = []
    for r in rows:
        mine, theirs = r["seed_counts"], base["seed_counts"]
        rate = {s: k / n for s, (k, n) in mine.items()}
        rate_b = {s: k / n for s, (k, n) in theirs.items()}
        common = sorted(set(mine) & set(theirs))
        d = np.array([rate[s] - rate_b[s] for s in common])
        # over the seeds both ran; with none in common, each over all of its own
        k, n = _counts_over(mine, common or mine)
        kb, nb = _counts_over(theirs, common or theirs)
        pooled = newcombe_diff_interval(k, n, kb, nb)
        # one seed has no seed-to-seed spread to resample: no per-seed interval, and no verdict
        paired = None
        if len(d) > 1:
            paired = stratified_bootstrap({"seeds": d}, np.mean, reps, seed=seed)
        few = "one seed" if len(d) == 1 else "no common seed"
        verdict = "-" if r is base else f"not ranked ({few})"
        if r is not base and paired is not None:
            verdict = ranked(pooled, paired[1:])
        scores = list(rate.values())
        out.append({
            "variant": r["variant"], "seeds": common, "pooled_diff": pooled,
            "pooled_point": k / n - kb / nb,
            "paired_diff": paired, "iqm": stratified_bootstrap({"seeds": scores}, iqm, reps,
                                                               seed=seed),
            "verdict": verdict,
        })  # fmt: skip
    return out


def comparison_text(rows: list[dict], markdown: bool = False) -> str:
    """``against_first`` as a table (the first row is the baseline itself)."""
    head = [
        "variant",
        "seeds",
        "final - baseline, pooled [Newcombe 95%]",
        "mean per-seed diff [bootstrap 95%]",
        "IQM over seeds [bootstrap 95%]",
        "verdict",
    ]
    body = []
    for c in against_first(rows):
        p, q, m = c["pooled_diff"], c["paired_diff"], c["iqm"]
        body.append([
            c["variant"], str(len(c["seeds"])),
            f"{c['pooled_point']:+.2f} [{p[0]:+.2f}, {p[1]:+.2f}]",
            "-" if q is None else f"{q[0]:+.2f} [{q[1]:+.2f}, {q[2]:+.2f}]",
            f"{m[0]:.2f} [{m[1]:.2f}, {m[2]:.2f}]", c["verdict"],
        ])  # fmt: skip
    title = f"each variant against the first ({rows[0]['variant']}), final online success:"
    legend = (
        "beats / loses: both intervals exclude zero on the same side; otherwise no measurable"
        " difference (both are over the seeds both variants ran: the pooled interval treats"
        " every test episode as a draw, the per-seed one resamples the seeds; on one seed there"
        " is nothing to resample: not ranked)"
    )
    return title + "\n" + _table(head, body, markdown) + "\n" + legend + "\n"


def _table(head: list[str], body: list[list[str]], markdown: bool) -> str:
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        return "\n".join(lines + ["| " + " | ".join(b) + " |" for b in body]) + "\n"
    widths = [max(len(x) for x in col) for col in zip(head, *body, strict=True)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join([fmt.format(*head), *(fmt.format(*b) for b in body)]) + "\n"
