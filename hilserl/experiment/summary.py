"""The printed summary of a run: a pure function of its metrics."""

from __future__ import annotations

from eval.stats import wilson_interval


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
            f"{m[f'{arm}_best_metric']:>10.4f}{m[f'{arm}_final_metric']:>12.4f}"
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
        f"{m['hil_online_max_metric']:.4f} m"
    )
    lines = [
        f"headline (seed {m['seed']}, threshold {m['threshold']:.2f} m): samples-to-threshold "
        f"HIL-SERL {sts(m['hil_steps_to_threshold'], 'hil')}, "
        f"scratch {sts(m['scratch_steps_to_threshold'], 'scratch')}",
        f"random policy {m['random_eval_metric']:.3f} m, expert {m['expert_eval_metric']:.4f} m "
        f"(validation seeds)",
        "",
        f"ablation (success at {m['success_radius']:.2f} m on {n} test seeds, Wilson 95% CI)",
        f"  {'arm':<24}{'success':<28}{'best dist':>10}{'final dist':>12}",
        f"  {'prior alone (0 online)':<24}{succ(m['prior_successes']):<28}"
        f"{m['prior_eval_metric']:>10.4f}{m['prior_test_metric']:>12.4f}",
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
