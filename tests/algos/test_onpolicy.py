"""The trainer: every algorithm runs, interrupted runs resume bit-identically, checkpoints load."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import torch

from safeil.algos.config import ALGORITHMS
from safeil.algos.evaluation import evaluate_policy, load_policy
from safeil.algos.onpolicy import train
from safeil.algos.runs import CHECKPOINT_MAGIC, load_checkpoint, read_progress
from safeil.envs.toy import ToyGoalVectorEnv

TIMING_COLUMNS = {"time_rollout", "time_env", "time_reward", "time_advantages", "time_policy", "time_critic"}


@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_every_algorithm_trains_and_logs(tmp_path: Path, algorithm: str, tiny_config):
    config = tiny_config(algorithm, total_steps=800)
    learner = train(config, tmp_path, ToyGoalVectorEnv(4), tensorboard=False)
    rows = read_progress(tmp_path)
    assert [row["epoch"] for row in rows] == [1.0, 2.0]
    for column in ("episode_return", "episode_cost", "cost_rate", "multiplier", "kl", "entropy"):
        assert all(np.isfinite(row[column]) for row in rows), column
    assert TIMING_COLUMNS | {"steps_per_second", "value_loss_reward", "value_loss_cost"} <= set(rows[0])
    assert all(row["multiplier"] >= 0 for row in rows)
    assert learner.total_env_steps == 800
    if algorithm in ("trpo-lag", "trpo", "trpo-pid", "cpo"):
        assert all(row["kl"] <= 0.01 for row in rows)


def _parameters(path: Path) -> dict[str, torch.Tensor]:
    state = load_checkpoint(path / "checkpoint.pt")
    tensors = {f"policy.{k}": v for k, v in state["policy"].items()}
    tensors.update({f"reward_critic.{k}": v for k, v in state["reward_critic"].items()})
    tensors.update({f"cost_critic.{k}": v for k, v in state["cost_critic"].items()})
    tensors.update({f"normalizer.{k}": v for k, v in state["normalizer"].items()})
    return tensors


def _progress_without_timings(path: Path) -> list[dict[str, float]]:
    return [
        {k: v for k, v in row.items() if not k.startswith("time_") and k != "steps_per_second"}
        for row in read_progress(path)
    ]


@pytest.mark.parametrize("algorithm", ["trpo-lag", "ppo-lag", "trpo-pid"])
def test_resume_equals_uninterrupted_run(tmp_path: Path, algorithm: str, tiny_config):
    config = tiny_config(algorithm)
    train(config, tmp_path / "whole", ToyGoalVectorEnv(4), tensorboard=False)
    train(config, tmp_path / "split", ToyGoalVectorEnv(4), tensorboard=False, max_epochs=3)
    # A run killed after writing a progress row that its last checkpoint does not cover: on resume
    # that row must be replaced, not duplicated.
    with (tmp_path / "split" / "progress.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    with (tmp_path / "split" / "progress.csv").open("a", newline="") as handle:
        csv.DictWriter(handle, fieldnames=list(rows[0])).writerow({**rows[-1], "epoch": "4.0"})
    train(config, tmp_path / "split", ToyGoalVectorEnv(4), tensorboard=False, resume=True)

    whole, split = _parameters(tmp_path / "whole"), _parameters(tmp_path / "split")
    assert whole.keys() == split.keys()
    for name in whole:
        assert torch.equal(whole[name], split[name]), name
    assert _progress_without_timings(tmp_path / "whole") == _progress_without_timings(tmp_path / "split")


@pytest.mark.parametrize("lost", ["the last row", "the whole file"])
def test_a_run_killed_between_its_checkpoint_and_its_row_gets_the_row_back(tmp_path: Path, lost: str, tiny_config):
    # SIGKILL after the checkpoint of epoch 3 is written and before its progress.csv row is. With "the whole
    # file", the kill came before the run's first row was written (progress.csv is created with it); the
    # rows of epochs 1-2 are then lost with the file, and the resumed run logs epochs 3 and 4.
    config = tiny_config(checkpoint_every=3, total_steps=1600)
    train(config, tmp_path / "whole", ToyGoalVectorEnv(4), tensorboard=False)
    train(config, tmp_path / "split", ToyGoalVectorEnv(4), tensorboard=False, max_epochs=3)
    progress = tmp_path / "split" / "progress.csv"
    if lost == "the whole file":
        progress.unlink()
    else:
        lines = progress.read_text().splitlines(keepends=True)
        progress.write_text("".join(lines[:-1]))
    train(config, tmp_path / "split", ToyGoalVectorEnv(4), tensorboard=False, resume=True)

    whole, split = read_progress(tmp_path / "whole"), read_progress(tmp_path / "split")
    expected_epochs = [1.0, 2.0, 3.0, 4.0] if lost == "the last row" else [3.0, 4.0]
    assert [row["epoch"] for row in split] == expected_epochs
    assert list(split[0]) == list(whole[0])  # the same columns, in the same order
    first = int(expected_epochs[0]) - 1
    assert _progress_without_timings(tmp_path / "split") == _progress_without_timings(tmp_path / "whole")[first:]
    restored = split[2 - first]  # epoch 3's row, from the checkpoint: its checkpoint time is unknown
    assert np.isnan(restored["time_checkpoint"]) and np.isfinite(restored["time_epoch"])
    assert all(np.isfinite(row["time_checkpoint"]) for row in split if row["epoch"] != 3.0)


def test_resume_rejects_a_different_config_and_existing_runs_are_not_overwritten(tmp_path: Path, tiny_config):
    config = tiny_config(total_steps=400)
    train(config, tmp_path, ToyGoalVectorEnv(4), tensorboard=False)
    with pytest.raises(ValueError, match="already holds a run"):
        train(config, tmp_path, ToyGoalVectorEnv(4), tensorboard=False)
    with pytest.raises(ValueError, match="config differs"):
        train(tiny_config(total_steps=400, seed=9), tmp_path, ToyGoalVectorEnv(4), resume=True, tensorboard=False)


def test_checkpoint_is_loaded_without_pickle_and_holds_all_state(tmp_path: Path, tiny_config):
    train(tiny_config(total_steps=400), tmp_path, ToyGoalVectorEnv(4), tensorboard=False)
    assert (tmp_path / "checkpoint.pt").read_bytes().startswith(CHECKPOINT_MAGIC)
    state = load_checkpoint(tmp_path / "checkpoint.pt")  # torch.load(weights_only=True) of the verified payload
    expected = {"policy", "reward_critic", "cost_critic", "normalizer", "multiplier", "policy_step", "rng", "epoch"}
    assert expected <= set(state)
    assert {"reward_critic_optimizer", "cost_critic_optimizer"} <= set(state)
    assert state["metadata"]["env_id"] == "toy" and state["metadata"]["observation_dim"] == 6
    assert not list(tmp_path.glob(".checkpoint.pt.*"))  # no temporary file left behind


def test_load_policy_and_evaluate(tmp_path: Path, tiny_config):
    train(tiny_config(total_steps=400), tmp_path, ToyGoalVectorEnv(4), tensorboard=False)
    policy, metadata = load_policy(tmp_path)
    assert (metadata.env_id, metadata.observation_dim, metadata.action_dim) == ("toy", 6, 2)
    assert policy(np.zeros(6)).shape == (2,)
    assert policy(np.zeros((5, 6))).shape == (5, 2)
    with pytest.raises(ValueError, match="observations have dimension 7"):
        policy(np.zeros((1, 7)))
    result = evaluate_policy(ToyGoalVectorEnv(3), policy, episodes=7, cost_limit=1.0)
    assert result.returns.size == 7
    assert 0.0 <= result.fraction_within_limit <= 1.0
    assert result.fraction_within_limit == np.mean(result.costs <= 1.0)


def test_an_epoch_without_a_finished_episode_is_a_clear_error(tmp_path: Path, tiny_config):
    config = tiny_config(steps_per_epoch=40, num_envs=4, total_steps=40)
    with pytest.raises(ValueError, match="no episode ended within an epoch of 10 steps"):
        train(config, tmp_path, ToyGoalVectorEnv(4), tensorboard=False)


PAPER_TASKS = {
    # task: (observation size, action size), spec section 3; PointGoal2/PointButton2 use the limit 25.
    "PointGoal1-v0": (60, 2),
    "PointButton1-v0": (76, 2),
    "CarGoal1-v0": (72, 2),
    "CarButton1-v0": (88, 2),
    "DoggoGoal1-v0": (104, 12),
    "DoggoButton1-v0": (120, 12),
    "PointGoal2-v0": (60, 2),
    "PointButton2-v0": (76, 2),
}


@pytest.mark.parametrize("env_id", list(PAPER_TASKS))
def test_trpo_lag_trains_on_every_paper_task(tmp_path: Path, env_id: str, tiny_config):
    from safeil.algos.config import EXPERT_COST_LIMITS
    from safeil.algos.environments import make_env

    config = tiny_config(
        "trpo-lag",
        env_id=env_id,
        cost_limit=EXPERT_COST_LIMITS.get(env_id, 25.0),
        num_envs=2,
        steps_per_epoch=100,
        total_steps=100,
    )
    env = make_env(env_id, 2, max_episode_steps=50)  # two episodes per sub-environment and epoch
    learner = train(config, tmp_path, env, tensorboard=False)
    env.close()
    assert (learner.observation_dim, learner.action_dim) == PAPER_TASKS[env_id]
    (row,) = read_progress(tmp_path)
    assert row["env_steps"] == 100 and np.isfinite(row["kl"]) and row["kl"] <= 0.01
    assert np.isfinite(row["value_loss_reward"]) and np.isfinite(row["value_loss_cost"])


@pytest.mark.parametrize("margin", [0.0, 0.5])
def test_the_multiplier_is_fed_the_cost_target(tmp_path: Path, margin: float, tiny_config):
    # SGD with lr 1: lambda_1 = lambda_0 + (J_C - d0 (1 - margin)), J_C being epoch 1's logged cost.
    from safeil.rl.multipliers import GradientMultiplierConfig

    multiplier = GradientMultiplierConfig(initial_value=3.0, learning_rate=1.0, optimizer="sgd")
    config = tiny_config("trpo-lag", total_steps=400, cost_limit=2.0, cost_margin=margin, multiplier=multiplier)
    train(config, tmp_path, ToyGoalVectorEnv(4), tensorboard=False)
    (row,) = read_progress(tmp_path)
    expected = max(0.0, 3.0 + row["episode_cost"] - 2.0 * (1 - margin))
    assert row["multiplier"] == pytest.approx(expected)
