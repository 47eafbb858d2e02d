"""Every expected failure of the CLI is one line and exit code 2, with no traceback (docs/reliability.md);
sizes that cannot fit are refused before anything is allocated, and a full disk loses nothing."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest
from faulttools import TOY_TRAIN

from safeil.cli import main

TOY = TOY_TRAIN


def one_line_error(capsys) -> str:
    captured = capsys.readouterr()
    error = captured.err.strip()
    assert len(error.splitlines()) == 1 and "Traceback" not in captured.err, captured.err
    return error


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--steps", "1e9", "--steps-per-epoch", "1000000000"], "steps_per_epoch 1000000000 need at least"),
        (["--hidden-sizes", "100000,100000", "--steps", "800", "--steps-per-epoch", "400"], "GiB (networks and"),
        (["--steps", "2000", "--steps-per-epoch", "10000"], "must be a whole number of epochs of 10000 steps"),
        (["--steps", "1e40", "--steps-per-epoch", "400"], "total_steps must be at most 1e+12"),
    ],
)  # fmt: skip
def test_bad_sizes_are_refused_before_allocation(tmp_path, capsys, options, message):
    assert main([*TOY, "--out", str(tmp_path / "run"), *options]) == 2
    assert message in one_line_error(capsys)
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


def test_a_seed_beyond_32_bits_is_refused_by_the_parser(tmp_path, capsys):
    with pytest.raises(SystemExit) as stopped:
        main([*TOY, "--out", str(tmp_path / "run"), "--seed", "4294967296"])
    assert stopped.value.code == 2
    last_line = capsys.readouterr().err.strip().splitlines()[-1]
    assert last_line.endswith("argument --seed: must be an integer in [0, 4294967295], got 4294967296")
    assert not (tmp_path / "run").exists()


def test_out_naming_a_regular_file_is_one_line(tmp_path, capsys):
    regular = tmp_path / "file.txt"
    regular.write_text("not a directory")
    assert main([*TOY, "--steps", "800", "--steps-per-epoch", "400", "--out", str(regular / "run")]) == 2
    assert "Not a directory" in one_line_error(capsys)


def test_debug_shows_the_traceback(tmp_path):
    regular = tmp_path / "file.txt"
    regular.write_text("not a directory")
    with pytest.raises(NotADirectoryError):
        main(["--debug", *TOY, "--steps", "800", "--steps-per-epoch", "400", "--out", str(regular / "run")])


def test_a_full_disk_during_a_checkpoint_keeps_the_previous_one(tmp_path, capsys, monkeypatch):
    """The first run writes its checkpoints; on resume for more epochs, the disk is 'full' at the next
    checkpoint: one line, exit 2, and the checkpoint on disk is still the complete earlier one."""
    import safeil.algos.runs as runs

    out = tmp_path / "run"
    assert main([*TOY, "--steps", "800", "--steps-per-epoch", "400", "--out", str(out)]) == 0
    before = (out / "checkpoint.pt").read_bytes()
    original = runs.atomic_write_bytes

    def full_disk(path, write):
        if Path(path).name == "checkpoint.pt":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        original(path, write)

    monkeypatch.setattr(runs, "atomic_write_bytes", full_disk)
    config = out / "config.json"
    config.write_text(config.read_text().replace('"total_steps": 800', '"total_steps": 1200'))
    assert main(["expert", "train", "--out", str(out), "--resume", "--no-progress", "--no-tensorboard"]) == 2
    assert "No space left on device" in one_line_error(capsys)
    monkeypatch.setattr(runs, "atomic_write_bytes", original)
    # The earlier checkpoint was moved aside to checkpoint.previous.pt before the failed write; resume uses it.
    state, used = runs.load_resume_checkpoint(out)
    assert int(state["epoch"]) == 2 and used.read_bytes() == before


def test_a_full_disk_during_a_dataset_write_keeps_the_previous_file(tmp_path, monkeypatch):
    import h5py
    import numpy as np

    import safeil.data.format as data_format
    from safeil.data.dataset import ExpertDataset, Trajectory, box_space

    def dataset(length: int) -> ExpertDataset:
        trajectory = Trajectory(
            observations=np.zeros((length + 1, 3)),
            actions=np.zeros((length, 2)),
            rewards=np.zeros(length),
            costs=np.zeros(length),
            terminations=np.zeros(length, dtype=bool),
            truncations=np.r_[np.zeros(length - 1, dtype=bool), True],
            expert="e",
            seed=0,
        )
        return ExpertDataset(
            "toy", box_space(-np.ones(3), np.ones(3)), box_space(-np.ones(2), np.ones(2)), (trajectory,), {}
        )

    path = data_format.write_dataset(dataset(5), tmp_path / "data.h5")
    before = path.read_bytes()
    original = h5py.Group.create_dataset

    def full_disk(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(h5py.Group, "create_dataset", full_disk)
    with pytest.raises(OSError, match="No space left"):
        data_format.write_dataset(dataset(7), path)
    monkeypatch.setattr(h5py.Group, "create_dataset", original)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.h5"]  # no partial file left


def test_resume_with_other_options_is_refused_listing_each(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*TOY, "--steps", "800", "--steps-per-epoch", "400", "--out", str(out)]) == 0
    capsys.readouterr()
    code = main(["expert", "train", "--out", str(out), "--resume", "--algo", "ppo-lag", "--seed", "3",
                 "--cost-limit", "2", "--no-progress", "--no-tensorboard"])  # fmt: skip
    assert code == 2
    error = one_line_error(capsys)
    for difference in (
        "--algo ppo-lag (recorded: trpo-lag)",
        "--seed 3 (recorded: 0)",
        "--cost-limit 2.0 (recorded: 1.0)",
    ):
        assert difference in error
    # The same values as recorded are fine, and --steps extends the run.
    code = main(["expert", "train", "--out", str(out), "--resume", "--seed", "0", "--steps", "1200",
                 "--no-progress", "--no-tensorboard"])  # fmt: skip
    assert code == 0
    assert "extending the run" in capsys.readouterr().err
    assert [line.split(",")[0] for line in (out / "progress.csv").read_text().splitlines()[1:]] == ["1.0", "2.0", "3.0"]
    code = main(["expert", "train", "--out", str(out), "--resume", "--steps", "400", "--no-progress"])
    assert code == 2 and "has already run 1200 steps" in one_line_error(capsys)
