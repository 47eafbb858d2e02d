"""Rollout collection over a SafeVectorEnv (with the toy env), and the toy env's own invariants."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from safeil.algos.onpolicy import state_values
from safeil.envs.protocol import SafeVectorEnv
from safeil.envs.toy import HAZARD_RADIUS, ToyGoalVectorEnv
from safeil.rl.networks import GaussianPolicy, PolicySnapshot, ValueNetwork
from safeil.rl.normalization import ObservationNormalizer
from safeil.rl.rollout import collect_rollout


def _rollout(steps: int = 60, num_envs: int = 3, max_episode_steps: int = 7, seed: int = 5):
    torch.manual_seed(0)
    env = ToyGoalVectorEnv(num_envs, max_episode_steps=max_episode_steps)
    policy = GaussianPolicy(6, 2, (8,), log_std_init=0.5)
    normalizer = ObservationNormalizer(6)
    rollout = collect_rollout(env, PolicySnapshot(policy), normalizer, steps, seed, np.random.default_rng(0))
    return env, rollout, normalizer


def test_toy_env_implements_the_protocol():
    assert isinstance(ToyGoalVectorEnv(2), SafeVectorEnv)


def test_rollout_shapes_flags_and_episode_statistics():
    _, rollout, _ = _rollout()
    assert rollout.observations.shape == (60, 3, 6)
    assert rollout.actions.shape == rollout.env_actions.shape == (60, 3, 2)
    assert np.all(np.abs(rollout.env_actions) <= 1.0)
    assert rollout.truncated.any()
    assert not (rollout.terminated & rollout.truncated).any()
    # Every finished episode's return is the sum of its rewards: recompute per environment.
    returns, costs = [], []
    for env in range(3):
        total_reward = total_cost = 0.0
        for t in range(60):
            total_reward += rollout.rewards[t, env]
            total_cost += rollout.costs[t, env]
            if rollout.terminated[t, env] or rollout.truncated[t, env]:
                returns.append(total_reward)
                costs.append(total_cost)
                total_reward = total_cost = 0.0
    assert sorted(returns) == pytest.approx(sorted(rollout.episode_returns.tolist()))
    assert sorted(costs) == pytest.approx(sorted(rollout.episode_costs.tolist()))
    assert rollout.num_steps == 180


def test_final_observations_follow_same_step_autoreset():
    _, rollout, _ = _rollout()
    done = rollout.terminated | rollout.truncated
    for t in range(59):
        for env in range(3):
            if not done[t, env]:
                np.testing.assert_array_equal(
                    rollout.final_normalized_observations[t, env], rollout.normalized_observations[t + 1, env]
                )
    # After a truncation the next observation is a fresh start near (-1, 0), the final one is not.
    t, env = np.argwhere(rollout.truncated[:-1])[0]
    assert np.linalg.norm(rollout.observations[t + 1, env, :2] - [-1.0, 0.0]) <= 0.15


def test_state_values_bootstrap_from_final_observation_after_truncation():
    _, rollout, _ = _rollout()
    critic = ValueNetwork(6, (8,))
    values, next_values = state_values(critic, rollout)
    with torch.no_grad():
        direct_next = critic(torch.from_numpy(rollout.final_normalized_observations.reshape(-1, 6))).numpy()
        direct = critic(torch.from_numpy(rollout.normalized_observations.reshape(-1, 6))).numpy()
    np.testing.assert_allclose(next_values.reshape(-1), direct_next, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(values.reshape(-1), direct, rtol=1e-5, atol=1e-6)


def test_rollout_is_reproducible_from_the_seed():
    _, first, _ = _rollout()
    _, second, _ = _rollout()
    np.testing.assert_array_equal(first.observations, second.observations)
    np.testing.assert_array_equal(first.actions, second.actions)


def test_toy_sub_environment_equals_single_environment_with_seed_plus_i():
    batch = ToyGoalVectorEnv(3, max_episode_steps=5)
    single = ToyGoalVectorEnv(1, max_episode_steps=5)
    rng = np.random.default_rng(0)
    batch_obs = batch.reset_batch(seed=10)
    single_obs = single.reset_batch(seed=12)
    np.testing.assert_array_equal(batch_obs[2], single_obs[0])
    for _ in range(12):
        actions = rng.uniform(-1, 1, size=(3, 2))
        batch_step = batch.step_batch(actions)
        single_step = single.step_batch(actions[2:])
        np.testing.assert_array_equal(batch_step.observations[2], single_step.observations[0])
        np.testing.assert_array_equal(batch_step.final_observations[2], single_step.final_observations[0])
        assert batch_step.rewards[2] == single_step.rewards[0]


def test_toy_reward_is_progress_plus_goal_bonus_and_cost_is_hazard_indicator():
    env = ToyGoalVectorEnv(1)
    observation = env.reset_batch(seed=0)
    for _ in range(30):
        step = env.step_batch(np.array([[1.0, 0.0]]))
        position = step.final_observations[0, :2]
        progress = np.linalg.norm(observation[0, 2:4]) - np.linalg.norm(step.final_observations[0, 2:4])
        assert step.rewards[0] == pytest.approx(progress + float(step.terminated[0]))
        assert step.costs[0] == float(np.linalg.norm(position) < HAZARD_RADIUS)
        if step.terminated[0]:
            break
        observation = step.observations
    assert step.terminated[0]


def test_toy_rejects_bad_actions():
    env = ToyGoalVectorEnv(2)
    env.reset_batch(seed=0)
    with pytest.raises(ValueError, match="actions must have shape"):
        env.step_batch(np.zeros((3, 2)))
