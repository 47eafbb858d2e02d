"""The batched, cost-aware environment interface every learner in safeil consumes.

Both safeil's own task suite (``safeil.envs.SafetyNavVectorEnv``) and the adapters for external
environments (``safeil.envs.adapters``) implement :class:`SafeVectorEnv`. Learners only ever see this
interface, so they run unchanged on any of them.

Autoreset semantics ("same step"): when sub-environment ``i`` finishes an episode in ``step_batch``
(``terminated[i] or truncated[i]``), it is reset inside the same call. ``observations[i]`` is then the
first observation of the new episode, and ``final_observations[i]`` is the last observation of the
finished one (used to bootstrap the value on truncation). For sub-environments that did not finish,
``final_observations[i] == observations[i]``. ``rewards[i]`` and ``costs[i]`` always belong to the
transition that was just taken (the finished episode's last step).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import gymnasium as gym
import numpy as np


@dataclass(frozen=True)
class VectorStep:
    """One batched transition. Every array has leading dimension ``num_envs`` (N).

    Attributes:
        observations: ``[N, obs_dim]`` float64; after same-step autoreset for finished envs.
        rewards: ``[N]`` float64 reward of the transition just taken.
        costs: ``[N]`` float64 per-step cost (the constraint signal; 0/1 for the Safety Gym tasks).
        terminated: ``[N]`` bool, the episode ended in a terminal state (no bootstrap).
        truncated: ``[N]`` bool, the episode was cut off (time limit or physics error; bootstrap
            from ``final_observations``).
        final_observations: ``[N, obs_dim]`` float64, last observation of the finished episode where
            ``terminated | truncated``, else equal to ``observations``.
    """

    observations: np.ndarray
    rewards: np.ndarray
    costs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    final_observations: np.ndarray


@runtime_checkable
class SafeVectorEnv(Protocol):
    """A batch of ``num_envs`` cost-reporting environments with same-step autoreset."""

    num_envs: int
    single_observation_space: gym.spaces.Box
    single_action_space: gym.spaces.Box

    def reset_batch(self, seed: int | None = None) -> np.ndarray:
        """Reset every sub-environment; sub-env ``i`` is seeded with ``seed + i``.

        Returns:
            ``[N, obs_dim]`` float64 first observations.
        """
        ...

    def step_batch(self, actions: np.ndarray) -> VectorStep:
        """Step every sub-environment with ``actions`` of shape ``[N, act_dim]``."""
        ...

    def close(self) -> None: ...
