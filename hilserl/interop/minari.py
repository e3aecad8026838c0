"""Corrections as Minari datasets (the Farama standard for offline RL data), both ways.

``export_corrections`` writes the dict ``collect_corrections`` returns (a run's
``corrections.pt``) as a Minari dataset, ``load_corrections`` reads a Minari dataset (ours or
anyone's) back into that dict. Minari is an optional extra, ``pip install 'hilserl[minari]'``,
imported only when these are called::

    spec = hilserl.tasks.get("pusher_reach")
    corr = hilserl.core.io.safe_torch_load("runs/seed0/corrections.pt")
    export_corrections(corr, spec, "hilserl/pusher_reach-expert-v0", root="datasets")
    assert load_corrections("hilserl/pusher_reach-expert-v0", spec, root="datasets")  # == corr

A Minari episode holds the observations plus the final next observation, actions, rewards,
terminations and truncations; its seed, return, final metric and success are in the episode's
metadata. Datasets are written in Minari's ``arrow`` format.
"""

from __future__ import annotations

import contextlib
import os
import re
import warnings
from pathlib import Path

import numpy as np
import torch

from hilserl.core.io import RunFileError
from hilserl.experiment.corrections import COLUMNS, corrections_dict
from hilserl.tasks.spec import TaskSpec

ALGORITHM = "hilserl scripted expert"
DATA_FORMAT = "arrow"  # minari's default, hdf5, would need h5py besides
# Minari's ids: (namespace/)name-v(version); we insist on a namespace and a version
DATASET_ID = re.compile(r"^[-_\w][-_\w/]*[-_\w]/[-_\w]+?-v\d+$")
_QUIET = r"`(code_permalink|author_email|eval_env)` is set to None"  # optional metadata


def _minari():
    try:
        import minari
    except ImportError:
        raise ImportError("Minari is not installed: pip install 'hilserl[minari]'") from None
    return minari


@contextlib.contextmanager
def _datasets_root(root: str | Path):
    """Minari finds its datasets folder through MINARI_DATASETS_PATH only; point it at root."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def _check_id(dataset_id: str) -> None:
    if not DATASET_ID.match(dataset_id):
        raise ValueError(
            f"bad Minari dataset id {dataset_id!r}: use 'namespace/name-v0', e.g. "
            "'hilserl/pusher_reach-expert-v0'"
        )


def _check_shapes(what: str, obs: tuple, act: tuple, spec: TaskSpec, env) -> None:
    want = (env.observation_space.shape, env.action_space.shape)
    if (obs, act) != want:
        raise ValueError(
            f"{what} has observations {obs} and actions {act}; task {spec.name} "
            f"({spec.env_id}) has {want[0]} and {want[1]}"
        )


def episode_bounds(corr: dict) -> list[tuple[int, int]]:
    """(start, end) rows of each episode: an episode ends at a terminated or truncated row."""
    done = (corr["terminated"] > 0) | (corr["truncated"] > 0)
    ends = (torch.nonzero(done).flatten() + 1).tolist()
    n_rows, n_eps = int(corr["obs"].shape[0]), len(corr["episode_return"])
    if not ends or ends[-1] != n_rows or len(ends) != n_eps:
        raise ValueError(
            f"corrections do not split into {n_eps} episodes: {len(ends)} terminated or truncated "
            f"rows, the last at {ends[-1] if ends else None} of {n_rows}"
        )
    return list(zip([0, *ends[:-1]], ends, strict=True))


def export_corrections(corr: dict, spec: TaskSpec, dataset_id: str, root: str | Path) -> Path:
    """Write ``corr`` as the Minari dataset ``dataset_id`` under the datasets folder ``root``;
    returns the dataset's folder. Refuses to overwrite one (``FileExistsError``)."""
    minari = _minari()
    from minari.data_collector.episode_buffer import EpisodeBuffer

    _check_id(dataset_id)
    path = Path(root) / dataset_id
    if path.exists():
        raise FileExistsError(f"Minari dataset {dataset_id!r} already exists at {path}")
    obs, nxt, act = (corr[k].numpy() for k in ("obs", "next_obs", "action"))
    env = spec.make_env()  # its EnvSpec (id, entry point, kwargs, time limit) goes in metadata
    try:
        _check_shapes("the corrections", obs.shape[1:], act.shape[1:], spec, env)
        buffers, extras = [], []
        for i, (s, e) in enumerate(episode_bounds(corr)):
            if not np.array_equal(obs[s + 1 : e], nxt[s : e - 1]):
                raise ValueError(f"episode {i}: next_obs does not continue into obs")
            buffers.append(
                EpisodeBuffer(
                    id=i,
                    seed=int(corr["seeds"][i]),
                    observations=np.concatenate([obs[s:e], nxt[e - 1 : e]]).astype(
                        env.observation_space.dtype
                    ),
                    actions=act[s:e].astype(env.action_space.dtype),
                    rewards=corr["reward"][s:e].numpy().astype(np.float64),
                    terminations=corr["terminated"][s:e].numpy() > 0,
                    truncations=corr["truncated"][s:e].numpy() > 0,
                )
            )
            extras.append({"episode_return": float(corr["episode_return"][i]),
                           "final_metric": float(corr["final_metric"][i]),
                           "success": bool(corr["success"][i])})  # fmt: skip
        with _datasets_root(root), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=_QUIET)
            ds = minari.create_dataset_from_buffers(
                dataset_id, buffers, env=env, algorithm_name=ALGORITHM, author="hilserl",
                description=f"hilserl corrections: scripted-expert episodes on {spec.name}",
                data_format=DATA_FORMAT,
            )  # fmt: skip
    finally:
        env.close()
    metric = spec.metric if isinstance(spec.metric, str) else getattr(spec.metric, "__name__", "")
    ds.storage.update_metadata({"hilserl_task": spec.name, "hilserl_metric": str(metric)})
    ds.storage.update_episode_metadata(extras, range(len(buffers)))
    return path


def _local_folder(ref: str | Path, root) -> Path:
    """The folder a dataset reference names: itself, or an id under the datasets folder (root,
    else $MINARI_DATASETS_PATH, else Minari's ~/.minari/datasets). hilserl never downloads."""
    p = Path(ref)
    if p.is_dir():
        return p
    if not DATASET_ID.match(str(ref)):
        raise RunFileError(f"--corrections-from {ref}: no such dataset folder (nor a Minari "
                           "dataset id, 'namespace/name-v0')")  # fmt: skip
    base = root or os.environ.get("MINARI_DATASETS_PATH") or Path.home() / ".minari" / "datasets"
    if not (Path(base) / str(ref)).is_dir():
        raise RunFileError(
            f"--corrections-from {ref}: no such Minari dataset in {base} (hilserl "
            "never downloads one: give its folder, or MINARI_DATASETS_PATH)"
        )
    return Path(base) / str(ref)


def _open(ref: str | Path, root):
    folder = _local_folder(ref, root)
    minari = _minari()
    data = folder / "data" if (folder / "data").is_dir() else folder
    try:
        return minari.MinariDataset(data)
    # json's errors among them (they name no file); a metadata.json that parses to a list or a
    # number fails inside Minari with an AttributeError or TypeError
    except (ValueError, AttributeError, TypeError, KeyError) as e:
        raise RunFileError(f"{data / 'metadata.json'}: not a readable Minari dataset "
                           f"({str(e).splitlines()[0][:120] if str(e) else type(e).__name__})"
                           ) from None  # fmt: skip


def check_dataset(ref: str | Path, spec: TaskSpec, root=None) -> None:
    """--corrections-from REF, before the run writes anything: a local dataset whose spaces are
    the task's."""
    ds = _open(ref, root)
    env = spec.make_env()
    env.close()
    _check_shapes(f"dataset {ref!s}", ds.observation_space.shape, ds.action_space.shape, spec, env)


def _last_info(spec: TaskSpec, infos: dict):
    """(final metric, success) from an episode's last step info, when the dataset has them."""
    try:
        info = {k: v[-1] for k, v in infos.items() if not isinstance(v, dict)}
        return spec.read_metric(info), spec.read_success(info)
    except (KeyError, IndexError, TypeError, ValueError):
        return float("nan"), False


def load_corrections(
    ref: str | Path, spec: TaskSpec, episodes: int | None = None, root: str | Path | None = None
) -> dict:
    """A Minari dataset (an id under ``root``, else Minari's datasets folder; or a dataset's
    folder) as ``collect_corrections``' dict: its first ``episodes`` episodes, or all."""
    ds = _open(ref, root)
    env = spec.make_env()
    env.close()
    _check_shapes(f"dataset {ref!s}", ds.observation_space.shape, ds.action_space.shape, spec, env)
    n = ds.total_episodes
    if episodes is not None and not 1 <= episodes <= n:
        raise ValueError(f"asked for {episodes} episodes; dataset {ref!s} has {n}")
    idx = ds.episode_indices[: n if episodes is None else episodes]
    metas = list(ds.storage.get_episode_metadata(idx))
    cols: dict[str, list] = {k: [] for k in COLUMNS}
    returns, finals, wins, seeds = [], [], [], []
    for ep, meta in zip(ds.iterate_episodes(idx), metas, strict=True):
        o = np.asarray(ep.observations)
        for k, v in zip(cols, (o[:-1], ep.actions, ep.rewards, o[1:], ep.terminations,
                               ep.truncations), strict=True):  # fmt: skip
            cols[k].append(np.asarray(v))
        final, win = _last_info(spec, ep.infos)
        returns.append(meta.get("episode_return", float(np.sum(ep.rewards, dtype=np.float64))))
        finals.append(meta.get("final_metric", meta.get("final_dist", final)))
        wins.append(meta.get("success", win))
        seeds.append(meta.get("seed", -1))
    return corrections_dict({k: np.concatenate(v) for k, v in cols.items()}, returns, finals,
                            wins, seeds)  # fmt: skip
