"""Fault injection on checkpoints: every damaged checkpoint is refused with a one-line error naming the
file and the check, resume falls back to the previous good checkpoint and ends bit-identical to an
uninterrupted run, and no corruption ever loads wrong values (docs/reliability.md)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch
from faulttools import progress_without_timings

from safeil.algos.config import make_config
from safeil.algos.onpolicy import train
from safeil.algos.runs import (
    CHECKPOINT_FILE,
    PREVIOUS_CHECKPOINT_FILE,
    CheckpointError,
    decode_checkpoint,
    encode_checkpoint,
    load_checkpoint,
    load_resume_checkpoint,
    save_checkpoint,
)
from safeil.cli import main
from safeil.envs.toy import ToyGoalVectorEnv


def tiny_config(**overrides):
    settings = {
        "env_id": "toy",
        "cost_limit": 1.0,
        "steps_per_epoch": 400,
        "num_envs": 4,
        "total_steps": 2400,
        "hidden_sizes": (16, 16),
        "critic_iterations": 5,
        "critic_minibatch_size": 64,
    }
    return make_config("trpo-lag", **{**settings, **overrides})


def tensors(state: dict) -> dict[str, torch.Tensor]:
    found = {}

    def walk(value, where):
        if isinstance(value, torch.Tensor):
            found[where] = value
        elif isinstance(value, dict):
            for key, item in value.items():
                walk(item, f"{where}/{key}")
        elif isinstance(value, list | tuple):
            for index, item in enumerate(value):
                walk(item, f"{where}/{index}")

    walk(state, "state")
    return found


def same_state(a: dict, b: dict) -> bool:
    ta, tb = tensors(a), tensors(b)
    if ta.keys() != tb.keys() or not all(torch.equal(ta[k], tb[k]) for k in ta):
        return False
    plain = lambda state: {k: v for k, v in state.items() if not isinstance(v, dict)}  # noqa: E731
    return plain(a) == plain(b)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    directory = tmp_path_factory.mktemp("whole")
    train(tiny_config(), directory, ToyGoalVectorEnv(4), tensorboard=False)
    return directory


def flip_middle_byte(path: Path) -> None:
    content = bytearray(path.read_bytes())
    content[len(content) // 2] ^= 0xFF
    path.write_bytes(bytes(content))


def test_a_run_keeps_its_previous_checkpoint(finished_run):
    latest = load_checkpoint(finished_run / CHECKPOINT_FILE)
    previous = load_checkpoint(finished_run / PREVIOUS_CHECKPOINT_FILE)
    assert int(latest["epoch"]) == 6 and int(previous["epoch"]) == 5


def test_a_damaged_latest_checkpoint_never_becomes_the_previous_one(tmp_path):
    path = tmp_path / CHECKPOINT_FILE
    save_checkpoint(path, {"format": 1, "epoch": 1, "weights": torch.ones(3)}, keep_previous=True)
    save_checkpoint(path, {"format": 1, "epoch": 2, "weights": torch.ones(3)}, keep_previous=True)
    flip_middle_byte(path)
    save_checkpoint(path, {"format": 1, "epoch": 3, "weights": torch.ones(3)}, keep_previous=True)
    # Epoch 2's file was damaged: epoch 1 stays the previous checkpoint, epoch 3 is the latest.
    assert int(load_checkpoint(tmp_path / PREVIOUS_CHECKPOINT_FILE)["epoch"]) == 1
    assert int(load_checkpoint(path)["epoch"]) == 3
    save_checkpoint(path, {"format": 1, "epoch": 4, "weights": torch.ones(3)}, keep_previous=True)
    assert int(load_checkpoint(tmp_path / PREVIOUS_CHECKPOINT_FILE)["epoch"]) == 3


@pytest.mark.parametrize(
    ("damage", "check"),
    [
        (flip_middle_byte, "SHA-256 mismatch of its payload"),
        (lambda path: path.write_bytes(path.read_bytes()[:-1000]), "truncated"),
        (lambda path: path.write_bytes(b""), "the file is empty"),
        (lambda path: path.write_text("101\n"), "not a safeil checkpoint"),
    ],
)
def test_damaged_checkpoints_are_refused_in_one_line(tmp_path, finished_run, damage, check):
    path = tmp_path / CHECKPOINT_FILE
    path.write_bytes((finished_run / CHECKPOINT_FILE).read_bytes())
    damage(path)
    with pytest.raises(CheckpointError) as caught:
        load_checkpoint(path)
    message = str(caught.value)
    assert str(path) in message and check in message and "\n" not in message


def test_a_nan_weight_is_a_damaged_checkpoint(tmp_path, finished_run):
    state = load_checkpoint(finished_run / CHECKPOINT_FILE)
    name = next(iter(state["policy"]))
    state["policy"][name] = state["policy"][name].clone()
    state["policy"][name].view(-1)[0] = float("nan")
    path = tmp_path / "nan.pt"
    path.write_bytes(encode_checkpoint(state))  # a valid checksum over a NaN weight
    with pytest.raises(CheckpointError, match=f"non-finite values in state/policy/{name}"):
        load_checkpoint(path)


def test_resume_falls_back_to_the_previous_checkpoint_and_ends_bit_identical(tmp_path, finished_run, capsys):
    config = tiny_config()
    split = tmp_path / "split"
    train(config, split, ToyGoalVectorEnv(4), tensorboard=False, max_epochs=4)
    flip_middle_byte(split / CHECKPOINT_FILE)  # epoch 4's checkpoint is damaged; epoch 3's is kept
    state, used = load_resume_checkpoint(split)
    assert used.name == PREVIOUS_CHECKPOINT_FILE and int(state["epoch"]) == 3
    assert "SHA-256 mismatch" in capsys.readouterr().err
    train(config, split, ToyGoalVectorEnv(4), tensorboard=False, resume=True)
    assert same_state(load_checkpoint(split / CHECKPOINT_FILE), load_checkpoint(finished_run / CHECKPOINT_FILE))

    assert progress_without_timings(split) == progress_without_timings(finished_run)


def test_a_run_killed_between_the_renames_resumes_from_the_previous_one(tmp_path, finished_run):
    """save_checkpoint moves the latest to previous, then writes the new latest: killed in between,
    only the previous exists."""
    config = tiny_config()
    split = tmp_path / "split"
    train(config, split, ToyGoalVectorEnv(4), tensorboard=False, max_epochs=3)
    os.replace(split / CHECKPOINT_FILE, split / PREVIOUS_CHECKPOINT_FILE)
    train(config, split, ToyGoalVectorEnv(4), tensorboard=False, resume=True)
    assert same_state(load_checkpoint(split / CHECKPOINT_FILE), load_checkpoint(finished_run / CHECKPOINT_FILE))


def test_no_good_checkpoint_refuses_resume_naming_both(tmp_path, finished_run):
    for name in (CHECKPOINT_FILE, PREVIOUS_CHECKPOINT_FILE):
        (tmp_path / name).write_bytes((finished_run / name).read_bytes())
        flip_middle_byte(tmp_path / name)
    with pytest.raises(CheckpointError) as caught:
        load_resume_checkpoint(tmp_path)
    message = str(caught.value)
    assert "no good checkpoint" in message and CHECKPOINT_FILE in message and PREVIOUS_CHECKPOINT_FILE in message


def test_two_hundred_random_corruptions_never_load_wrong_values(finished_run):
    original_content = (finished_run / CHECKPOINT_FILE).read_bytes()
    original = decode_checkpoint(Path("original"), original_content)
    rng = np.random.default_rng(0)
    rejected = 0
    for trial in range(200):
        content = bytearray(original_content)
        start = int(rng.integers(0, len(content)))
        length = int(rng.integers(1, 64))
        values = rng.integers(0, 256, size=min(length, len(content) - start), dtype=np.uint8)
        content[start : start + len(values)] = values.tobytes()
        if rng.random() < 0.1:
            content = content[: int(rng.integers(0, len(content)))]  # and sometimes truncated
        try:
            loaded = decode_checkpoint(Path(f"trial-{trial}"), bytes(content))
        except CheckpointError as error:
            assert "\n" not in str(error)
            rejected += 1
            continue
        assert same_state(loaded, original), f"trial {trial} loaded different values"
    assert rejected >= 190  # nearly every random write hits the header or the hashed payload


def test_eval_of_a_file_that_is_not_a_checkpoint_is_one_line(tmp_path, capsys):
    dataset_like = tmp_path / "data.h5"
    dataset_like.write_bytes(b"safeil-expert-dataset\n" + b"\0" * 600)
    assert main(["eval", str(dataset_like), "--episodes", "1"]) == 2
    error = capsys.readouterr().err.strip()
    assert "not a usable checkpoint: not a safeil checkpoint" in error and "\n" not in error
