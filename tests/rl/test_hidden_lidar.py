"""A discriminator that does not see some lidar blocks (DiscriminatorConfig.hidden_lidar_blocks)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from safeil.algos.imitation import imitation_config_from_dict, imitation_config_to_dict, make_imitation_config
from safeil.algos.imitation_reward import DiscriminatorReward, discriminator_columns
from safeil.envs import lidar_block_columns, make_vector
from safeil.rl.discriminator import DiscriminatorConfig


def test_lidar_columns_follow_the_observation_layout_of_docs_tasks() -> None:
    # docs/tasks.md: Point's sensor block has 12 entries, Car's 24, Doggo's 56; then 16 bins per block in
    # the order goal, hazards, vases (Goal1/2) or buttons, goal, hazards, gremlins (Button1/2).
    assert lidar_block_columns("PointGoal1-v0") == {
        "goal": slice(12, 28),
        "hazards": slice(28, 44),
        "vases": slice(44, 60),
    }
    assert lidar_block_columns("safeil/CarButton1-v0")["hazards"] == slice(24 + 32, 24 + 48)
    assert lidar_block_columns("DoggoGoal0-v0") == {"goal": slice(56, 72)}
    assert lidar_block_columns("toy") == {}
    for env_id in ("PointGoal1-v0", "CarButton2-v0", "DoggoPush1-v0"):
        env = make_vector(env_id, 1)
        last = max(block.stop for block in lidar_block_columns(env_id).values())
        assert last == env.single_observation_space.shape[0]  # the lidar blocks end the observation
        env.close()


def test_the_hidden_columns_are_left_out_and_unknown_blocks_are_refused_in_one_line() -> None:
    assert list(discriminator_columns("PointGoal1-v0", 60, ("hazards",))) == [*range(28), *range(44, 60)]
    assert list(discriminator_columns("PointGoal1-v0", 60, ())) == list(range(60))
    with pytest.raises(
        ValueError,
        match=r"^discriminator.hidden_lidar_blocks: PointGoal0-v0 has no lidar block "
        r"'hazards'; its blocks: goal$",
    ):
        discriminator_columns("PointGoal0-v0", 28, ("hazards",))
    with pytest.raises(
        ValueError,
        match=r"^discriminator.hidden_lidar_blocks: toy has no lidar block 'hazards'; "
        r"its blocks: none$",
    ):
        discriminator_columns("toy", 4, ("hazards",))
    with pytest.raises(ValueError, match=r"^hidden_lidar_blocks names a block twice: \('hazards', 'hazards'\)$"):
        DiscriminatorConfig(hidden_lidar_blocks=("hazards", "hazards"))
    with pytest.raises(ValueError, match=r"^hidden_lidar_blocks must be a tuple of lidar block names"):
        DiscriminatorConfig(hidden_lidar_blocks="hazards")  # type: ignore[arg-type]


def test_a_discriminator_blind_to_a_block_ignores_it_and_sees_the_rest() -> None:
    rng = np.random.default_rng(0)
    expert_observations, expert_actions = rng.normal(size=(256, 60)), rng.uniform(-1, 1, size=(256, 2))
    columns = discriminator_columns("PointGoal1-v0", 60, ("hazards",))
    reward = DiscriminatorReward(
        expert_observations, expert_actions, DiscriminatorConfig(), observation_columns=columns
    )
    for _ in range(3):
        reward.update(rng.normal(1.0, 1.0, size=(256, 60)), rng.uniform(-1, 1, size=(256, 2)), rng)
    observations, actions = rng.normal(size=(32, 60)), rng.uniform(-1, 1, size=(32, 2))
    moved_hazards, moved_goal = observations.copy(), observations.copy()
    moved_hazards[:, 28:44] += 5.0
    moved_goal[:, 12:28] += 5.0
    assert np.array_equal(reward.logits(moved_hazards, actions), reward.logits(observations, actions))
    assert not np.allclose(reward.logits(moved_goal, actions), reward.logits(observations, actions))
    assert reward.observation_mean.shape == (44,)  # statistics of the seen columns only


def test_the_option_is_recorded_and_an_old_record_without_it_reads_as_none(tmp_path: Path) -> None:
    config = make_imitation_config("lgail", "data.h5", cost_limit=25.0, env_id="PointGoal1-v0")
    record = imitation_config_to_dict(config)
    assert record["discriminator"]["hidden_lidar_blocks"] == []
    hidden = json.loads(json.dumps(record))
    hidden["discriminator"]["hidden_lidar_blocks"] = ["hazards"]
    assert imitation_config_from_dict(hidden).discriminator.hidden_lidar_blocks == ("hazards",)
    hidden["discriminator"]["hidden_lidar_blocks"] = "hazards"  # one block named bare, as --set ...=hazards gives
    assert imitation_config_from_dict(hidden).discriminator.hidden_lidar_blocks == ("hazards",)
    del hidden["discriminator"]["hidden_lidar_blocks"]  # a record written before the option
    assert imitation_config_from_dict(hidden) == config


def test_safeil_train_refuses_a_block_the_task_lacks_before_it_creates_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from safeil.cli import main
    from safeil.data.format import write_dataset
    from safeil.envs.toy_expert import toy_dataset

    data = write_dataset(toy_dataset(1), tmp_path / "toy.h5")
    out = tmp_path / "run"
    arguments = ["train", "--env", "toy", "--data", str(data), "--cost-limit", "1", "--out", str(out), "--no-progress"]
    assert main([*arguments, "--set", 'discriminator.hidden_lidar_blocks=["hazards"]']) == 2
    error = capsys.readouterr().err.strip()
    assert error.endswith("discriminator.hidden_lidar_blocks: toy has no lidar block 'hazards'; its blocks: none")
    assert len(error.splitlines()) == 1
    assert not out.exists()
