"""The ablation report's comparison against the first variant: a difference counts only when
both the pooled and the per-seed interval say so."""

from eval.ablation import against_first, comparison_text


def _row(name, per_seed, n=100):
    return {"variant": name, "seed_counts": {s: (v, n) for s, v in per_seed.items()}}


BASE = _row("base", {0: 50, 1: 55, 2: 45, 3: 52, 4: 48})


def test_a_clear_gain_on_every_seed_beats():
    better = _row("better", {0: 80, 1: 85, 2: 78, 3: 83, 4: 79})
    c = against_first([BASE, better])
    assert c[0]["verdict"] == "-" and c[1]["verdict"] == "beats"
    assert c[1]["pooled_point"] > 0.25 and c[1]["paired_diff"][1] > 0


def test_a_clear_loss_loses():
    worse = _row("worse", {0: 20, 1: 22, 2: 18, 3: 25, 4: 21})
    assert against_first([BASE, worse])[1]["verdict"] == "loses"


def test_one_lucky_seed_is_no_difference():
    # pooled, +0.08 over 500 episodes each looks like something; per seed, it is one seed
    lucky = _row("lucky", {0: 90, 1: 55, 2: 45, 3: 52, 4: 48})
    c = against_first([BASE, lucky])[1]
    assert c["pooled_diff"][0] > 0  # the pooled interval alone would call it a win
    assert c["paired_diff"][1] <= 0 and c["verdict"] == "no measurable difference"


def test_only_common_seeds_are_paired_and_the_table_names_the_baseline():
    partial = _row("partial", {0: 60, 1: 65})
    c = against_first([BASE, partial])[1]
    assert c["seeds"] == [0, 1]
    # pooled over seeds 0 and 1 too: 125/200 against 105/200, not against all five of BASE's
    assert abs(c["pooled_point"] - (125 - 105) / 200) < 1e-12
    assert abs(c["pooled_point"] - (125 / 200 - 250 / 500)) > 0.02  # what all five gave
    text = comparison_text([BASE, partial])
    assert "against the first (base)" in text and "partial" in text


def test_one_seed_each_is_not_ranked_however_large_the_gap():
    """A per-seed interval over one seed is a point: the pooled interval alone would call a
    one-seed screen a win, though another seed may differ by as much."""
    c = against_first([_row("base", {0: 52}), _row("screen", {0: 67})])[1]
    assert c["pooled_diff"][0] > 0 and c["paired_diff"] is None
    assert c["verdict"] == "not ranked (one seed)"
    assert "not ranked" in comparison_text([_row("base", {0: 52}), _row("screen", {0: 67})])
