"""Seeding in one visible place: the seed layout and the independent streams derived from it.

Every source of randomness derives from a training seed and a stream name, and the env seed
ranges never overlap: correction episodes, the online training env, the two held-out eval
sets (validation picks checkpoints and draws the curve; test gives every reported success rate),
and the rollouts labelled for a success classifier (``--reward classifier``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import torch

CORR_SEED_BASE = 1_000_000  # correction episode i of training seed s: BASE + 10_000 s + i
CORR_SEEDS_PER_RUN = 10_000
TRAIN_SEED_BASE = 2_000_000  # online env of training seed s: BASE + s
EVAL_SEED_START = 3_000_000  # validation rollouts: the learning curve and best-checkpoint choice
TEST_SEED_START = 4_000_000  # test rollouts: every reported success rate (never used to select)
# --reward classifier: rollouts labelled for the classifier (random, then prior), 2 x corr_episodes
LABEL_SEED_BASE = 5_000_000_000


def stream_seed(seed: int, stream: str) -> int:
    """An independent 63-bit seed per (training seed, purpose), so streams never share draws."""
    words = [seed] + [ord(c) for c in stream]
    return int(np.random.SeedSequence(words).generate_state(1, np.uint64)[0] >> np.uint64(1))


def torch_gen(seed: int, stream: str, device: str | torch.device) -> torch.Generator:
    """A generator for one stream, on the device of the tensors it will fill: a draw on a CUDA
    tensor needs a CUDA generator, so the device is always stated (no default to forget)."""
    import torch  # here, so that the CLI checks its flags before paying for torch's import

    return torch.Generator(device=device).manual_seed(stream_seed(seed, stream))


def seed_sets(cfg) -> dict[str, range]:
    """The env seeds of one run (``cfg`` has seed, corr_episodes, eval/test starts, episodes)."""
    corr0 = CORR_SEED_BASE + CORR_SEEDS_PER_RUN * cfg.seed
    label0 = LABEL_SEED_BASE + 2 * CORR_SEEDS_PER_RUN * cfg.seed
    return {
        "corrections": range(corr0, corr0 + cfg.corr_episodes),
        "training": range(TRAIN_SEED_BASE + cfg.seed, TRAIN_SEED_BASE + cfg.seed + 1),
        "validation": range(cfg.eval_seed_start, cfg.eval_seed_start + cfg.eval_episodes),
        "test": range(cfg.test_seed_start, cfg.test_seed_start + _test_episodes(cfg)),
        "labelling": range(label0, label0 + 2 * cfg.corr_episodes),
    }


def _test_episodes(cfg) -> int:
    n = getattr(cfg, "test_episodes", None)  # a config from before the field: as validation
    return cfg.eval_episodes if n is None else n


def check_seed_sets(cfg) -> None:
    """Held-out eval seeds must never overlap correction or training seeds (or each other)."""
    if cfg.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {cfg.seed}")
    for name in ("eval_seed_start", "test_seed_start"):
        if getattr(cfg, name) < 0:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 0, got {getattr(cfg, name)}")
    sets = seed_sets(cfg)
    names = list(sets)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            ra, rb = sets[a], sets[b]
            if max(ra.start, rb.start) < min(ra.stop, rb.stop):
                raise ValueError(
                    f"{a} seeds [{ra.start}, {ra.stop}) overlap {b} seeds [{rb.start}, {rb.stop});"
                    " choose --eval-seed-start/--test-seed-start outside the other ranges"
                )
