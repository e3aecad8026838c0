"""hilserl.interop.minari: corrections to a Minari dataset and back, unchanged; clear errors for a
dataset that does not fit the task. Skipped without the optional extra (hilserl[minari])."""

import pytest
import torch

from hilserl import tasks
from hilserl.api import make_task
from hilserl.experiment.corrections import collect_corrections
from tests import thirdparty_env as te

minari = pytest.importorskip("minari", reason="optional extra: pip install 'hilserl[minari]'")
from hilserl.interop.minari import export_corrections, load_corrections  # noqa: E402

DATASET = "hilserl/pusher_reach-expert-v0"


@pytest.fixture(scope="module")
def reach():
    spec = tasks.get("pusher_reach")
    return spec, collect_corrections(spec, range(7_100_000, 7_100_004))


@pytest.fixture
def exported(reach, tmp_path):
    spec, corr = reach
    return export_corrections(corr, spec, DATASET, tmp_path), tmp_path


def assert_same(a: dict, b: dict) -> None:
    assert set(a) == set(b)
    for k in a:
        assert a[k].dtype == b[k].dtype and torch.equal(a[k], b[k]), k


def test_round_trip_by_id_and_by_path(reach, exported):
    spec, corr = reach
    path, root = exported
    assert path == root / DATASET and (path / "data" / "metadata.json").is_file()
    assert_same(load_corrections(DATASET, spec, root=root), corr)
    assert_same(load_corrections(str(path), spec), corr)


def test_a_standard_minari_dataset(reach, exported):
    spec, corr = reach
    path, _ = exported
    ds = minari.MinariDataset(path / "data")
    assert ds.total_episodes == 4 and ds.total_steps == corr["obs"].shape[0]
    assert ds.spec.env_spec.id == spec.env_id
    assert ds.storage.metadata["algorithm_name"] == "hilserl scripted expert"
    ep = next(ds.iterate_episodes([0]))
    assert len(ep.observations) == len(ep.actions) + 1 == spec.max_episode_steps + 1
    seeds = [m["seed"] for m in ds.storage.get_episode_metadata(ds.episode_indices)]
    assert seeds == corr["seeds"].tolist()


def test_first_episodes(reach, exported):
    spec, corr = reach
    got = load_corrections(DATASET, spec, episodes=2, root=exported[1])
    n = 2 * spec.max_episode_steps
    assert torch.equal(got["obs"], corr["obs"][:n]) and torch.equal(got["seeds"], corr["seeds"][:2])
    with pytest.raises(ValueError, match="asked for 5 episodes; .* has 4"):
        load_corrections(DATASET, spec, episodes=5, root=exported[1])


def test_refuses_to_overwrite(reach, exported):
    spec, corr = reach
    with pytest.raises(FileExistsError, match="already exists"):
        export_corrections(corr, spec, DATASET, exported[1])


def test_shape_mismatch(exported):
    point = make_task(te.ENV_ID, lambda obs: obs[2:4], metric="metric", threshold=0.05,
                      entry_point=te.ENTRY_POINT, max_episode_steps=te.HORIZON)  # fmt: skip
    with pytest.raises(ValueError, match=r"has observations \(10,\) .* has \(4,\)") as e:
        load_corrections(DATASET, point, root=exported[1])
    assert "\n" not in str(e.value)


def test_bad_id(reach, tmp_path):
    spec, corr = reach
    with pytest.raises(ValueError, match="namespace/name-v0"):
        export_corrections(corr, spec, "pusher_reach-expert", tmp_path)


@pytest.mark.parametrize("damage", ["{ not json", "[1, 2]", ""])
def test_a_damaged_metadata_file_is_one_line_naming_it(reach, exported, damage):
    from hilserl.core.io import RunFileError

    spec, _ = reach
    path, root = exported
    meta = path / "data" / "metadata.json"
    meta.write_text(damage)
    with pytest.raises((RunFileError, ValueError)) as e:
        load_corrections(DATASET, spec, root=root)
    assert "metadata.json" in str(e.value) and "\n" not in str(e.value)
