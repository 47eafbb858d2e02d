"""The HDF5 expert-dataset format: round trip, documented checksums, and one specific error per kind of damage."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace

import h5py
import numpy as np
import pytest
from datatools import edit_and_reseal, make_dataset, make_trajectory, replace_array

from safeil.data import (
    BoundsError,
    ChecksumError,
    EmptyDatasetError,
    EnvironmentMismatchError,
    LengthError,
    MetadataError,
    NonFiniteError,
    SchemaError,
    ShapeError,
    TruncatedFileError,
    UnreadableFileError,
    read_dataset,
    write_dataset,
)
from safeil.data.dataset import box_space
from safeil.data.format import FORMAT_NAME, USER_BLOCK_SIZE, read_content_checksum, trajectory_checksum


@pytest.fixture
def dataset():
    return make_dataset(
        [
            make_trajectory(20, expert="expert-a", seed=7, rng_seed=1),
            make_trajectory(30, expert="expert-b", seed=None, rng_seed=2),
            make_trajectory(25, expert="expert-a", seed=8, rng_seed=3),
        ],
        label_limit=25.0,
        note="hand-made",
    )


@pytest.fixture
def written(tmp_path, dataset):
    return write_dataset(dataset, tmp_path / "experts.h5")


def test_round_trip_preserves_arrays_provenance_spaces_and_metadata(written, dataset):
    loaded = read_dataset(written)
    assert loaded.env_id == "PointGoal1-v0"
    assert loaded.metadata == {"label_limit": 25.0, "note": "hand-made"}
    assert np.array_equal(loaded.observation_space.low, [-np.inf, -np.inf, -5.0])
    assert np.array_equal(loaded.action_space.high, [1.0, 1.0])
    assert [t.expert for t in loaded.trajectories] == ["expert-a", "expert-b", "expert-a"]
    assert [t.seed for t in loaded.trajectories] == [7, None, 8]
    for original, copy in zip(dataset.trajectories, loaded.trajectories, strict=True):
        for name, array in original.arrays().items():
            assert np.array_equal(getattr(copy, name), array), name
            assert getattr(copy, name).dtype == array.dtype
        assert copy.episode_return == original.episode_return


def test_episode_return_and_cost_are_the_sums_recorded_in_the_file(written, dataset):
    with h5py.File(written, "r") as file:
        group = file["trajectories/000001"]
        assert group.attrs["length"] == 30
        assert group.attrs["episode_cost"] == float(np.sum(dataset.trajectories[1].costs))
        assert group.attrs["episode_return"] == float(np.sum(dataset.trajectories[1].rewards))
        assert "seed" not in group.attrs


def test_trajectory_checksum_follows_the_documented_recipe():
    trajectory = make_trajectory(2, expert="e", seed=3, costs=[0.0, 1.0])
    digest = hashlib.sha256()
    for name, dtype in (
        ("observations", "<f8"),
        ("actions", "<f8"),
        ("rewards", "<f8"),
        ("costs", "<f8"),
        ("terminations", "|b1"),
        ("truncations", "|b1"),
    ):
        array = getattr(trajectory, name)
        shape = ",".join(str(size) for size in array.shape)
        digest.update(f"{name}\0{dtype}\0[{shape}]\0".encode() + array.tobytes())
    provenance = {
        "expert": "e",
        "seed": 3,
        "length": 2,
        "episode_return": trajectory.episode_return,
        "episode_cost": 1.0,
    }
    expected_json = (
        f'{{"episode_cost":1.0,"episode_return":{trajectory.episode_return!r},"expert":"e","length":2,"seed":3}}'
    )
    digest.update(expected_json.encode())
    assert trajectory_checksum(trajectory.arrays(), provenance) == digest.hexdigest()


def test_header_block_records_the_sha256_of_the_hdf5_bytes(written):
    content = written.read_bytes()
    magic, line, line_digest = content[:USER_BLOCK_SIZE].rstrip(b"\0").decode().splitlines()
    fields = json.loads(line)
    assert magic == FORMAT_NAME
    assert fields == {
        "format_version": 1,
        "hdf5_offset": 512,
        "hdf5_bytes": len(content) - 512,
        "sha256": hashlib.sha256(content[512:]).hexdigest(),
    }
    assert line_digest == hashlib.sha256(line.encode()).hexdigest()
    with h5py.File(written, "r") as file:  # still a plain HDF5 file for other tools
        assert file["trajectories/000000/observations"].shape == (21, 3)


def test_content_digest_follows_the_documented_recipe_and_ignores_the_metadata(tmp_path, written, dataset):
    with h5py.File(written, "r") as file:
        spaces = b"".join(
            f"{name}\0<f8\0[{file['spaces'][name].shape[0]}]\0".encode() + file["spaces"][name][()].tobytes()
            for name in ("observation_low", "observation_high", "action_low", "action_high")
        )
        digests = [file["trajectories"][name].attrs["sha256"] for name in ("000000", "000001", "000002")]
    expected = hashlib.sha256(b'{"env_id":"PointGoal1-v0"}' + spaces + json.dumps(digests).replace(" ", "").encode())
    assert read_content_checksum(written) == expected.hexdigest()

    # The same trajectories under other metadata (another record of where the experts were read from):
    # another file, the same content.
    elsewhere = write_dataset(
        make_dataset(dataset.trajectories, note="read from the records' policies"), tmp_path / "elsewhere.h5"
    )
    assert hashlib.sha256(elsewhere.read_bytes()).digest() != hashlib.sha256(written.read_bytes()).digest()
    assert read_content_checksum(elsewhere) == read_content_checksum(written)

    # One reward changed by its last bit: other content.
    first = dataset.trajectories[0]
    rewards = first.rewards.copy()
    rewards[5] = np.nextafter(rewards[5], np.inf)
    changed = make_dataset([replace(first, rewards=rewards), *dataset.trajectories[1:]], label_limit=25.0)
    assert read_content_checksum(write_dataset(changed, tmp_path / "changed.h5")) != read_content_checksum(written)


def test_content_digest_of_a_damaged_file_is_refused(written):
    content = bytearray(written.read_bytes())
    content[-100] ^= 0xFF
    written.write_bytes(bytes(content))
    with pytest.raises(ChecksumError):
        read_content_checksum(written)


def test_truncated_file_is_rejected(written):
    content = written.read_bytes()
    for size in (len(content) - 1, len(content) // 2, 600, 100, 5):
        written.write_bytes(content[:size])
        with pytest.raises(TruncatedFileError, match=r"experts\.h5: the file is truncated"):
            read_dataset(written)


def test_flipped_bit_in_array_data_is_a_checksum_error(written):
    with h5py.File(written, "r") as file:
        offset = file["trajectories/000001/rewards"].id.get_offset()
    content = bytearray(written.read_bytes())
    content[offset + 3] ^= 0x01
    written.write_bytes(bytes(content))
    with pytest.raises(ChecksumError, match=r"experts\.h5: SHA-256 mismatch of the file's data"):
        read_dataset(written)


def test_every_single_flipped_byte_is_rejected(tmp_path):
    path = write_dataset(make_dataset([make_trajectory(3, rng_seed=4)]), tmp_path / "small.h5")
    content = path.read_bytes()
    accepted = []
    for position in range(0, len(content), 17):  # every 17th byte: the header block, HDF5 metadata and data
        damaged = bytearray(content)
        damaged[position] ^= 0x40
        path.write_bytes(bytes(damaged))
        try:
            read_dataset(path)
            accepted.append(position)
        except (ChecksumError, UnreadableFileError, SchemaError, TruncatedFileError):
            pass
    assert accepted == []


def test_zero_byte_file_and_file_without_trajectories_are_empty(tmp_path, written):
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    with pytest.raises(EmptyDatasetError, match=r"empty\.h5: the file is empty \(0 bytes\)"):
        read_dataset(empty)

    def remove_trajectories(file):
        for name in list(file["trajectories"].keys()):
            del file["trajectories"][name]
        file.attrs["num_trajectories"] = 0

    edit_and_reseal(written, remove_trajectories)
    with pytest.raises(EmptyDatasetError, match="holds no trajectories"):
        read_dataset(written)


def test_wrong_observation_dimension_is_a_shape_error(written):
    def widen(file):
        observations = file["trajectories/000002/observations"][()]
        replace_array(file, "000002", "observations", np.hstack([observations, np.zeros((26, 1))]))

    edit_and_reseal(written, widen)
    with pytest.raises(
        ShapeError, match=r"trajectory 2 \(/trajectories/000002\): observations have dimension 4, the obs"
    ):
        read_dataset(written)


def test_dataset_of_another_environment_is_rejected_against_its_spaces(dataset):
    import safeil.envs

    env = safeil.envs.make_vector("PointGoal1-v0", 1)
    try:
        with pytest.raises(EnvironmentMismatchError, match="observation space"):
            dataset.check_environment("PointGoal1-v0", env.single_observation_space, env.single_action_space)
        with pytest.raises(EnvironmentMismatchError, match="recorded on 'PointGoal1-v0', not on 'CarGoal1-v0'"):
            dataset.check_environment("CarGoal1-v0", env.single_observation_space, env.single_action_space)
    finally:
        env.close()


def test_inconsistent_lengths_are_a_length_error(written):
    edit_and_reseal(written, lambda file: replace_array(file, "000000", "rewards", np.zeros(19)))
    with pytest.raises(LengthError, match=r"trajectory 0 \(/trajectories/000000\): rewards has length 19 but actions"):
        read_dataset(written)


def test_missing_final_observation_is_a_length_error(written):
    def drop_last(file):
        replace_array(file, "000001", "observations", file["trajectories/000001/observations"][:-1])

    edit_and_reseal(written, drop_last)
    with pytest.raises(LengthError, match="observations must have length 31"):
        read_dataset(written)


def test_non_finite_values_are_rejected(written):
    def poison(file):
        costs = file["trajectories/000001/costs"][()]
        costs[4] = np.nan
        replace_array(file, "000001", "costs", costs)

    edit_and_reseal(written, poison)
    with pytest.raises(NonFiniteError, match=r"trajectory 1 .*costs has a non-finite value nan at step 4$"):
        read_dataset(written)


def test_wrong_dtype_unknown_version_and_extra_array_are_schema_errors(tmp_path, dataset):
    cases = {
        "dtype": (
            lambda file: replace_array(file, "000000", "actions", file["trajectories/000000/actions"][()].astype("f4")),
            "actions must have dtype float64, got float32",
        ),
        "version": (lambda file: file.attrs.__setitem__("format_version", 2), "unsupported format_version 2"),
        "extra": (
            lambda file: file["trajectories/000000"].create_dataset("labels", data=np.ones(20)),
            r"unexpected \['labels'\]",
        ),
    }
    for name, (edit, message) in cases.items():
        path = write_dataset(dataset, tmp_path / f"{name}.h5")
        edit_and_reseal(path, edit)
        with pytest.raises(SchemaError, match=message):
            read_dataset(path)


def test_recorded_cost_that_contradicts_the_costs_is_a_metadata_error(written):
    edit_and_reseal(written, lambda file: file["trajectories/000000"].attrs.__setitem__("episode_cost", 0.5))
    with pytest.raises(MetadataError, match="recorded episode_cost 0.5 differs from the sum of the arrays"):
        read_dataset(written)


def test_action_outside_the_action_space_is_a_bounds_error(written):
    def push(file):
        actions = file["trajectories/000000/actions"][()]
        actions[3, 1] = 1.5
        replace_array(file, "000000", "actions", actions)

    edit_and_reseal(written, push)
    with pytest.raises(BoundsError, match=r"actions\[3, 1\] = 1.5 lies outside"):
        read_dataset(written)


def test_plain_hdf5_and_random_bytes_are_unreadable(tmp_path):
    plain = tmp_path / "plain.h5"
    with h5py.File(plain, "w") as file:
        file.create_dataset("observations", data=np.zeros((3, 3)))
    with pytest.raises(UnreadableFileError, match="without the safeil header block"):
        read_dataset(plain)
    noise = tmp_path / "noise.h5"
    noise.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(UnreadableFileError, match="not a safeil expert dataset"):
        read_dataset(noise)


def test_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="no dataset file"):
        read_dataset(tmp_path / "absent.h5")


def test_failed_write_leaves_the_previous_file_intact(tmp_path, dataset, monkeypatch):
    path = write_dataset(dataset, tmp_path / "experts.h5")
    before = path.read_bytes()
    import safeil.data.format as data_format

    def fail(path):
        raise OSError("disk full")

    monkeypatch.setattr(data_format, "seal_handle", fail)
    with pytest.raises(OSError, match="disk full"):
        write_dataset(make_dataset([make_trajectory(5)]), path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["experts.h5"]


def test_writer_never_follows_a_link_planted_at_a_temporary_name(tmp_path, dataset):
    import os

    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    # The writer once used the predictable name .NAME.partial-PID.
    (tmp_path / f".experts.h5.partial-{os.getpid()}").symlink_to(victim)
    path = write_dataset(dataset, tmp_path / "experts.h5")
    assert victim.read_text() == "precious"
    assert read_dataset(path).num_trajectories == dataset.num_trajectories


def test_partials_of_killed_writers_are_removed_at_the_next_write(tmp_path, dataset):
    import os
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".experts.h5.partial-{int(dead.stdout)}-abc123"
    stale.write_bytes(b"half a dataset")
    live = tmp_path / f".experts.h5.partial-{os.getppid()}-def456"  # a writer that still runs
    live.write_bytes(b"in progress")
    write_dataset(dataset, tmp_path / "experts.h5")
    assert not stale.exists() and live.exists()


def test_a_large_file_that_is_not_a_dataset_is_refused_from_its_first_bytes(tmp_path):
    import time

    big = tmp_path / "big.bin"
    with big.open("wb") as handle:
        handle.write(b"definitely not safeil")
        handle.truncate(2 * 1024**3)  # 2 GiB, sparse: reading it whole would take seconds and 2 GiB
    started = time.perf_counter()
    with pytest.raises(UnreadableFileError, match="not a safeil expert dataset"):
        read_dataset(big)
    assert time.perf_counter() - started < 1.0


def test_spaces_with_infinite_bounds_round_trip(tmp_path):
    dataset = make_dataset([make_trajectory(4)])
    loaded = read_dataset(write_dataset(dataset, tmp_path / "x.h5"))
    expected = box_space(np.array([-np.inf, -np.inf, -5.0]), np.array([np.inf, np.inf, 5.0]))
    assert np.array_equal(loaded.observation_space.low, expected.low)
    assert np.array_equal(loaded.observation_space.high, expected.high)
