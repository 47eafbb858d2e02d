"""GAE against hand-computed values and a slow per-episode reference loop."""

from __future__ import annotations

import numpy as np
import pytest

from safeil.rl.gae import discounted_cumulative_sum, generalized_advantage_estimation


def reference_gae(rewards, values, next_values, terminated, truncated, gamma, lam):
    """Obviously-correct loop: walk each environment backwards, one transition at a time."""
    steps, num_envs = rewards.shape
    advantages = np.zeros_like(rewards)
    for env in range(num_envs):
        following = 0.0
        for t in reversed(range(steps)):
            bootstrap = 0.0 if terminated[t, env] else next_values[t, env]
            delta = rewards[t, env] + gamma * bootstrap - values[t, env]
            if terminated[t, env] or truncated[t, env] or t == steps - 1:
                following = 0.0
            following = delta + gamma * lam * following
            advantages[t, env] = following
    return advantages


def test_constant_value_function_by_hand():
    # One env, 3 steps, V = 1 everywhere, gamma = 0.5, lambda = 0.5, rewards 1, 2, 3, rollout cut at
    # t = 2 (bootstraps from V = 1).
    # deltas: 1 + 0.5 - 1 = 0.5, 2 + 0.5 - 1 = 1.5, 3 + 0.5 - 1 = 2.5
    # A_2 = 2.5; A_1 = 1.5 + 0.25 * 2.5 = 2.125; A_0 = 0.5 + 0.25 * 2.125 = 1.03125
    rewards = np.array([[1.0], [2.0], [3.0]])
    ones = np.ones_like(rewards)
    false = np.zeros_like(rewards, dtype=bool)
    advantages, returns = generalized_advantage_estimation(rewards, ones, ones, false, false, 0.5, 0.5)
    np.testing.assert_allclose(advantages[:, 0], [1.03125, 2.125, 2.5])
    np.testing.assert_allclose(returns, advantages + 1.0)


def test_terminated_and_truncated_in_one_batch_by_hand():
    # Two envs, V = 1 for every state, gamma = 0.9, lambda = 1, reward 1 per step.
    # env 0 terminates at t = 1: delta_1 = 1 - 1 = 0 (no bootstrap); delta_0 = 1 + 0.9 - 1 = 0.9;
    #   A_1 = 0, A_0 = 0.9 + 0.9 * 0 = 0.9; t = 2 starts a new episode: delta_2 = 0.9, A_2 = 0.9.
    # env 1 is truncated at t = 1 with final-observation value 5: delta_1 = 1 + 4.5 - 1 = 4.5;
    #   A_0 = 0.9 + 0.9 * 4.5 = 4.95; A_2 = 0.9 (new episode, not chained to the old one).
    rewards = np.ones((3, 2))
    values = np.ones((3, 2))
    next_values = np.ones((3, 2))
    next_values[1, 1] = 5.0
    next_values[1, 0] = 123.0  # must be ignored: terminal
    terminated = np.zeros((3, 2), dtype=bool)
    truncated = np.zeros((3, 2), dtype=bool)
    terminated[1, 0] = True
    truncated[1, 1] = True
    advantages, _ = generalized_advantage_estimation(rewards, values, next_values, terminated, truncated, 0.9, 1.0)
    np.testing.assert_allclose(advantages[:, 0], [0.9, 0.0, 0.9])
    np.testing.assert_allclose(advantages[:, 1], [4.95, 4.5, 0.9])


def test_matches_reference_loop_on_random_batch():
    rng = np.random.default_rng(0)
    steps, num_envs = 57, 6
    rewards = rng.normal(size=(steps, num_envs))
    values = rng.normal(size=(steps, num_envs))
    next_values = rng.normal(size=(steps, num_envs))
    terminated = rng.random((steps, num_envs)) < 0.05
    truncated = (rng.random((steps, num_envs)) < 0.05) & ~terminated
    advantages, returns = generalized_advantage_estimation(
        rewards, values, next_values, terminated, truncated, 0.99, 0.97
    )
    expected = reference_gae(rewards, values, next_values, terminated, truncated, 0.99, 0.97)
    np.testing.assert_allclose(advantages, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(returns, expected + values)


def test_lambda_one_zero_values_gives_discounted_return_of_terminated_episode():
    rewards = np.array([[1.0], [0.0], [2.0], [5.0]])
    terminated = np.array([[False], [False], [True], [False]])
    zeros = np.zeros_like(rewards)
    advantages, _ = generalized_advantage_estimation(
        rewards, zeros, zeros, terminated, np.zeros_like(terminated), 0.9, 1.0
    )
    np.testing.assert_allclose(advantages[:3, 0], discounted_cumulative_sum(rewards[:3, 0], 0.9))
    assert advantages[3, 0] == 5.0


def test_shape_mismatch_is_rejected():
    with pytest.raises(ValueError, match="share one"):
        generalized_advantage_estimation(
            np.zeros((3, 2)),
            np.zeros((3, 2)),
            np.zeros((3, 1)),
            np.zeros((3, 2), bool),
            np.zeros((3, 2), bool),
            0.9,
            0.9,
        )
