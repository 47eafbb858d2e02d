"""Short learning tests on the toy task, whose safe optimum is known (see safeil.envs.toy):
return ~2.85 with cost 0 by detouring around the hazard, against cost ~7 for the straight path."""

from __future__ import annotations

from pathlib import Path

import pytest

from safeil.algos.config import make_config
from safeil.algos.evaluation import evaluate_policy, load_policy
from safeil.algos.onpolicy import train
from safeil.envs.toy import ToyGoalVectorEnv
from safeil.rl.policy_step_configs import PPOConfig

COST_LIMIT = 1.0


def _train_and_evaluate(algorithm: str, directory: Path, epochs: int = 60):
    # PPO's default minibatch suits 20,000-step epochs; these have 4,000 steps.
    extra = {"policy_step": PPOConfig(minibatch_size=500)} if algorithm.startswith("ppo") else {}
    config = make_config(
        algorithm,
        env_id="toy",
        cost_limit=COST_LIMIT,
        steps_per_epoch=4000,
        num_envs=20,
        total_steps=4000 * epochs,
        hidden_sizes=(64, 64),
        critic_minibatch_size=512,
        **extra,
    )
    train(config, directory, ToyGoalVectorEnv(20), tensorboard=False)
    policy, _ = load_policy(directory)
    return evaluate_policy(ToyGoalVectorEnv(10), policy, episodes=20, cost_limit=COST_LIMIT)


# The contrast of TRPO-Lag and TRPO is two tests, one training each, so that two pytest workers share them.
@pytest.mark.slow
def test_trpo_lagrangian_finds_the_safe_optimum(tmp_path: Path):
    constrained = _train_and_evaluate("trpo-lag", tmp_path / "trpo-lag")
    assert constrained.return_mean >= 2.6
    assert constrained.cost_mean <= COST_LIMIT


@pytest.mark.slow
def test_unconstrained_trpo_takes_the_straight_path_through_the_hazard(tmp_path: Path):
    unconstrained = _train_and_evaluate("trpo", tmp_path / "trpo")
    assert unconstrained.return_mean >= 2.6
    assert unconstrained.cost_mean >= 4.0  # the limit binds: TRPO-Lag's safe optimum is a real constraint


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["trpo-pid", "cpo", "ppo-lag"])
def test_other_constrained_learners_respect_the_limit(tmp_path: Path, algorithm: str):
    # PPO-Lag's multiplier oscillates longer on this task (lambda reaches 0 while the policy is
    # safe, then the cost creeps back), so it gets a longer run.
    result = _train_and_evaluate(algorithm, tmp_path / algorithm, epochs=100 if algorithm == "ppo-lag" else 60)
    assert result.cost_mean <= COST_LIMIT + 0.5
    assert result.return_mean >= 2.0
