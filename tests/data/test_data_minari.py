"""Export to and import from Minari (skipped when the optional ``minari`` extra is not installed)."""

from __future__ import annotations

import numpy as np
import pytest
from datatools import make_dataset, make_trajectory

from safeil.cli import main
from safeil.data import SchemaError, read_dataset, write_dataset
from safeil.data.minari_io import export_minari, import_minari

minari = pytest.importorskip("minari")


@pytest.fixture
def dataset():
    return make_dataset(
        [make_trajectory(12, expert="expert-1", seed=3, rng_seed=1), make_trajectory(7, expert="expert-2", seed=None)],
        label_limit=25.0,
    )


def test_round_trip_through_minari_keeps_costs_and_provenance(tmp_path, dataset):
    location = export_minari(dataset, "safeil/test/mixture-v0", datasets_root=tmp_path)
    assert location == tmp_path.resolve() / "safeil/test/mixture-v0"
    loaded = import_minari("safeil/test/mixture-v0", datasets_root=tmp_path)
    assert loaded.env_id == "PointGoal1-v0"
    assert loaded.experts() == ["expert-1", "expert-2"]
    assert [t.seed for t in loaded.trajectories] == [3, None]
    assert loaded.metadata["original_metadata"] == {"label_limit": 25.0}
    for original, copy in zip(dataset.trajectories, loaded.trajectories, strict=True):
        for name, array in original.arrays().items():
            assert np.array_equal(getattr(copy, name), array), name


def test_minari_sees_costs_in_infos_with_the_reset_entry_first(tmp_path, dataset):
    export_minari(dataset, "safeil/test/infos-v0", datasets_root=tmp_path)
    exported = minari.MinariDataset(tmp_path / "safeil/test/infos-v0/data")
    episode = next(exported.iterate_episodes())
    assert exported.total_episodes == 2 and exported.total_steps == 19
    assert np.array_equal(episode.infos["cost"], np.concatenate([[0.0], dataset.trajectories[0].costs]))
    assert np.array_equal(episode.observations, dataset.trajectories[0].observations)
    metadata = next(iter(exported.storage.get_episode_metadata([0])))
    assert metadata["expert"] == "expert-1" and metadata["episode_cost"] == dataset.trajectories[0].episode_cost


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_minari_dataset_without_costs_cannot_be_imported(tmp_path, dataset):
    from minari.data_collector import EpisodeBuffer

    trajectory = dataset.trajectories[0]
    buffer = EpisodeBuffer(
        observations=trajectory.observations,
        actions=trajectory.actions,
        rewards=trajectory.rewards.tolist(),
        terminations=trajectory.terminations.tolist(),
        truncations=trajectory.truncations.tolist(),
        infos={"other": np.zeros(13)},
    )
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
        minari.create_dataset_from_buffers(
            "other/nocost-v0",
            [buffer],
            observation_space=dataset.observation_space,
            action_space=dataset.action_space,
            author="test",
            author_email="test@example.org",
            code_permalink="https://example.org",
        )
    with pytest.raises(
        SchemaError, match=r"minari:other/nocost-v0: trajectory 0 \(Minari episode 0\): .*no infos\['cost'\]"
    ):
        import_minari("other/nocost-v0", datasets_root=tmp_path, env_id="PointGoal1-v0")


def test_cli_export_and_import(tmp_path, dataset):
    source = write_dataset(dataset, tmp_path / "experts.h5")
    root = tmp_path / "minari"
    assert (
        main(["data", "export-minari", str(source), "--dataset-id", "safeil/cli/x-v0", "--datasets-root", str(root)])
        == 0
    )
    back = tmp_path / "back.h5"
    assert main(["data", "import-minari", "safeil/cli/x-v0", "--datasets-root", str(root), "--out", str(back)]) == 0
    assert np.array_equal(read_dataset(back).episode_costs(), dataset.episode_costs())
