"""``benchmarks/imitation.py --env``: the demonstrations-only imitation rows (plain and chunked
BC), their comparison line, and its refusals."""

import pytest
import torch

from hilserl import tasks
from hilserl.experiment.build import Dims
from hilserl.learners.nstep import episodes_to_windows


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("imitation")


def test_chunked_bc_fits_each_steps_next_chunk(bench):
    """On two expert episodes, the chunked clone's outputs approach each step's next 3 actions
    (the windows), far closer than at its initialisation."""
    from hilserl.experiment.corrections import collect_corrections

    spec = tasks.get("pusher_reach")
    corr = collect_corrections(spec, [11, 12])
    dims = Dims.of(spec)
    cfg = {"hidden": [64, 64], "activation": "relu", "gamma": 0.97}
    w = episodes_to_windows(corr, 3, 0.97, 3)
    assert w["action"].shape == (corr["obs"].shape[0], 3 * dims.act_dim)

    def err(actor):
        with torch.no_grad():
            mean, _ = actor.dist_params(w["obs"])
        return float(((torch.tanh(mean) - w["action"]) ** 2).sum(-1).mean())

    before = err(bench.new_actor(cfg, dims, 0, chunk=3))
    actor = bench.chunked_bc(cfg, dims, 0, corr, 3, 400)
    assert actor.chunk == 3 and err(actor) < before / 3


def test_demos_only_run_prints_both_rows_and_the_comparison(bench, capsys):
    rc = bench.main(["--env", "pusher_reach", "--seeds", "0", "--chunk", "2", "--steps", "5",
                     "--episodes", "2", "--hidden", "32", "32"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    assert "BC (demonstrations)" in out and "BC, chunks of 2 (demonstrations)" in out
    # one seed: the comparison table is printed, and it ranks nothing
    assert "against the first (BC (demonstrations))" in out and "not ranked (one seed)" in out


@pytest.mark.parametrize("argv", [[], ["runs/x", "--env", "pusher_push"],
                                  ["--env", "pusher_push", "--chunk", "0"]])  # fmt: skip
def test_bad_arguments_are_one_line_errors(bench, argv, capsys):
    with pytest.raises(SystemExit) as e:
        bench.main(argv)
    assert e.value.code == 2 and "give a runs folder or --env" in capsys.readouterr().err
