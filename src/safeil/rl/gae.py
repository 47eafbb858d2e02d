"""Generalised advantage estimation (Schulman et al., 2016) over a batched rollout ``[T, N]``.

Used twice per epoch, once for the reward and once for the cost (paper Eq. 18 needs both A_r and A_c).
"""

from __future__ import annotations

import numpy as np


def generalized_advantage_estimation(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    gamma: float,
    gae_lambda: float,
) -> tuple[np.ndarray, np.ndarray]:
    """GAE(gamma, lambda) advantages and lambda-returns for a ``[T, N]`` rollout.

    delta_t = r_t + gamma * (1 - terminated_t) * V(s'_t) - V(s_t)
    A_t     = delta_t + gamma * lambda * (1 - done_t) * A_{t+1},   done_t = terminated_t or truncated_t

    ``s'_t`` is the observation that *followed* ``s_t`` in the same episode: under same-step autoreset
    it is ``final_observations[t]``, not ``observations[t + 1]`` (which already belongs to the next
    episode). So a time-limit truncation bootstraps from the value of the episode's real last
    observation, a termination does not bootstrap at all, and the recursion never crosses an episode
    boundary. The last row ``t = T - 1`` is cut by the end of the rollout: it bootstraps from
    ``next_values[T - 1]`` like any other non-terminal step.

    Args:
        rewards: ``[T, N]`` per-step signal (reward, or cost for the cost advantage).
        values: ``[T, N]`` V(s_t).
        next_values: ``[T, N]`` V(s'_t), the value of the next observation of the same episode.
        terminated: ``[T, N]`` bool, s'_t is terminal (its value is zero).
        truncated: ``[T, N]`` bool, the episode was cut off after this step.
        gamma: discount factor in [0, 1].
        gae_lambda: GAE lambda in [0, 1].

    Returns:
        ``(advantages, returns)``, both ``[T, N]`` float64, with ``returns = advantages + values``
        (the regression targets of the value function).
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    next_values = np.asarray(next_values, dtype=np.float64)
    terminated = np.asarray(terminated, dtype=bool)
    done = terminated | np.asarray(truncated, dtype=bool)
    if not (rewards.shape == values.shape == next_values.shape == terminated.shape == done.shape):
        raise ValueError(
            "rewards, values, next_values, terminated and truncated must share one [T, N] shape, got "
            f"{rewards.shape}, {values.shape}, {next_values.shape}, {terminated.shape}, {done.shape}"
        )
    deltas = rewards + gamma * np.where(terminated, 0.0, next_values) - values
    continuation = gamma * gae_lambda * (~done)
    advantages = np.empty_like(deltas)
    running = np.zeros(deltas.shape[1:], dtype=np.float64)
    for t in range(deltas.shape[0] - 1, -1, -1):
        running = deltas[t] + continuation[t] * running
        advantages[t] = running
    return advantages, advantages + values


def discounted_cumulative_sum(signal: np.ndarray, gamma: float) -> np.ndarray:
    """y_t = sum_k gamma^k x_{t+k} along axis 0 of one episode ``[T, ...]`` (a reference helper)."""
    signal = np.asarray(signal, dtype=np.float64)
    result = np.empty_like(signal)
    running = np.zeros(signal.shape[1:], dtype=np.float64)
    for t in range(signal.shape[0] - 1, -1, -1):
        running = signal[t] + gamma * running
        result[t] = running
    return result
