"""Collecting an on-policy rollout ``[T, N]`` from a :class:`~safeil.envs.protocol.SafeVectorEnv`."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from safeil.envs.protocol import SafeVectorEnv, VectorStep
from safeil.rl.networks import PolicySnapshot
from safeil.rl.normalization import ObservationNormalizer


@dataclass(frozen=True)
class Rollout:
    """T steps of N sub-environments. Time is axis 0, environment axis 1.

    Attributes:
        observations: ``[T, N, D]`` float64 raw observations s_t (what a discriminator or a dataset
            sees; expert data are raw observations too).
        normalized_observations: ``[T, N, D]`` float32 s_t as the policy saw it (normalised with the
            running statistics of that moment); the policy step and critics train on these.
        actions: ``[T, N, A]`` float64 actions as sampled from the Gaussian (used for log-probs).
        env_actions: ``[T, N, A]`` float64 ``actions`` clipped to the action space: what the
            environment executed.
        rewards: ``[T, N]`` environment reward r_t.
        costs: ``[T, N]`` environment cost c_t.
        terminated: ``[T, N]`` bool.
        truncated: ``[T, N]`` bool.
        final_normalized_observations: ``[T, N, D]`` float32, the normalised observation that
            followed s_t in the same episode (``final_observations`` of the step), for bootstrapping.
        episode_returns: ``[E]`` undiscounted returns of the episodes that ended inside the rollout.
        episode_costs: ``[E]`` undiscounted costs of those episodes.
        episode_lengths: ``[E]`` their lengths.
        env_seconds: wall time spent inside ``env.step_batch`` / ``reset_batch``.
        policy_seconds: wall time spent sampling actions and normalising observations.
    """

    observations: np.ndarray
    normalized_observations: np.ndarray
    actions: np.ndarray
    env_actions: np.ndarray
    rewards: np.ndarray
    costs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    final_normalized_observations: np.ndarray
    episode_returns: np.ndarray
    episode_costs: np.ndarray
    episode_lengths: np.ndarray
    env_seconds: float
    policy_seconds: float

    @property
    def num_steps(self) -> int:
        """Number of transitions, T * N."""
        return int(self.rewards.size)


def collect_rollout(
    env: SafeVectorEnv,
    policy: PolicySnapshot,
    normalizer: ObservationNormalizer,
    steps_per_env: int,
    seed: int,
    rng: np.random.Generator,
    update_normalizer: bool = True,
) -> Rollout:
    """Reset ``env`` with ``seed`` and run ``policy`` for ``steps_per_env`` batched steps.

    Every rollout starts from a fresh ``reset_batch(seed)`` (as Safety Starter Agents, whose epochs
    end with a reset): an epoch then depends only on the learner's state and the seed, which is what
    makes an interrupted run resume bit-identically. Episodes still running at the end are cut; the
    GAE bootstraps them from the value of their next observation, and they are not counted in the
    episode statistics.

    Args:
        env: the batched environment.
        policy: snapshot of the current policy.
        normalizer: running observation statistics; updated with every new observation when
            ``update_normalizer`` (before normalising it, as OmniSafe).
        steps_per_env: T.
        seed: passed to ``env.reset_batch``.
        rng: source of the action noise.
        update_normalizer: whether to fold the new observations into ``normalizer``.
    """
    low = np.asarray(env.single_action_space.low, dtype=np.float64)
    high = np.asarray(env.single_action_space.high, dtype=np.float64)
    buffers = _RolloutBuffers.allocate(env, steps_per_env)
    episodes = _EpisodeTotals(env.num_envs)
    env_seconds = 0.0
    policy_seconds = 0.0

    start = time.perf_counter()
    current = np.asarray(env.reset_batch(seed=seed), dtype=np.float64)
    env_seconds += time.perf_counter() - start
    start = time.perf_counter()
    if update_normalizer:
        normalizer.update(current)
    current_normalized = normalizer.normalize(current)
    policy_seconds += time.perf_counter() - start

    for t in range(steps_per_env):
        start = time.perf_counter()
        sampled = policy.sample(current_normalized, rng)
        clipped = np.clip(sampled, low, high)
        policy_seconds += time.perf_counter() - start

        start = time.perf_counter()
        step = env.step_batch(clipped)
        env_seconds += time.perf_counter() - start

        start = time.perf_counter()
        buffers.store(t, current, current_normalized, sampled, clipped, step)
        done = np.logical_or(step.terminated, step.truncated)
        next_observations = np.asarray(step.observations, dtype=np.float64)
        if update_normalizer:
            normalizer.update(next_observations)
        next_normalized = normalizer.normalize(next_observations)
        buffers.final_normalized[t] = next_normalized
        if done.any():
            # s'_t of a finished episode is its final observation, not the next episode's first.
            buffers.final_normalized[t, done] = normalizer.normalize(np.asarray(step.final_observations)[done])
        episodes.add(step.rewards, step.costs, done)
        current = next_observations
        current_normalized = next_normalized
        policy_seconds += time.perf_counter() - start

    return buffers.rollout(episodes, env_seconds, policy_seconds)


@dataclass
class _RolloutBuffers:
    """The ``[T, N, ...]`` arrays of a rollout being collected (see :class:`Rollout`)."""

    observations: np.ndarray
    normalized: np.ndarray
    final_normalized: np.ndarray
    actions: np.ndarray
    env_actions: np.ndarray
    rewards: np.ndarray
    costs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray

    @classmethod
    def allocate(cls, env: SafeVectorEnv, steps_per_env: int) -> _RolloutBuffers:
        num_envs = env.num_envs
        observation_dim = int(np.prod(env.single_observation_space.shape))
        action_dim = int(np.prod(env.single_action_space.shape))
        return cls(
            observations=np.empty((steps_per_env, num_envs, observation_dim), dtype=np.float64),
            normalized=np.empty((steps_per_env, num_envs, observation_dim), dtype=np.float32),
            final_normalized=np.empty((steps_per_env, num_envs, observation_dim), dtype=np.float32),
            actions=np.empty((steps_per_env, num_envs, action_dim), dtype=np.float64),
            env_actions=np.empty((steps_per_env, num_envs, action_dim), dtype=np.float64),
            rewards=np.empty((steps_per_env, num_envs), dtype=np.float64),
            costs=np.empty((steps_per_env, num_envs), dtype=np.float64),
            terminated=np.empty((steps_per_env, num_envs), dtype=bool),
            truncated=np.empty((steps_per_env, num_envs), dtype=bool),
        )

    def store(
        self,
        t: int,
        observations: np.ndarray,
        normalized: np.ndarray,
        actions: np.ndarray,
        env_actions: np.ndarray,
        step: VectorStep,
    ) -> None:
        """Row ``t``: s_t (raw and as the policy saw it), the sampled and executed actions, and the step's results."""
        self.observations[t] = observations
        self.normalized[t] = normalized
        self.actions[t] = actions
        self.env_actions[t] = env_actions
        self.rewards[t] = step.rewards
        self.costs[t] = step.costs
        self.terminated[t] = step.terminated
        self.truncated[t] = step.truncated

    def rollout(self, episodes: _EpisodeTotals, env_seconds: float, policy_seconds: float) -> Rollout:
        episode_returns, episode_costs, episode_lengths = episodes.finished()
        return Rollout(
            observations=self.observations,
            normalized_observations=self.normalized,
            actions=self.actions,
            env_actions=self.env_actions,
            rewards=self.rewards,
            costs=self.costs,
            terminated=self.terminated,
            truncated=self.truncated,
            final_normalized_observations=self.final_normalized,
            episode_returns=episode_returns,
            episode_costs=episode_costs,
            episode_lengths=episode_lengths,
            env_seconds=env_seconds,
            policy_seconds=policy_seconds,
        )


class _EpisodeTotals:
    """Running return, cost and length of each sub-environment's episode, and those of the finished ones."""

    def __init__(self, num_envs: int) -> None:
        self.episode_return = np.zeros(num_envs)
        self.episode_cost = np.zeros(num_envs)
        self.episode_length = np.zeros(num_envs, dtype=np.int64)
        self.finished_returns: list[np.ndarray] = []
        self.finished_costs: list[np.ndarray] = []
        self.finished_lengths: list[np.ndarray] = []

    def add(self, rewards: np.ndarray, costs: np.ndarray, done: np.ndarray) -> None:
        """Add a step's ``[N]`` rewards and costs; close and reset the episodes that are ``done``."""
        self.episode_return += rewards
        self.episode_cost += costs
        self.episode_length += 1
        if done.any():
            self.finished_returns.append(self.episode_return[done].copy())
            self.finished_costs.append(self.episode_cost[done].copy())
            self.finished_lengths.append(self.episode_length[done].copy())
            self.episode_return[done] = 0.0
            self.episode_cost[done] = 0.0
            self.episode_length[done] = 0

    def finished(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``[E]`` returns, costs and lengths of the episodes that ended, in the order they ended."""

        def concatenate(parts: list[np.ndarray], dtype: type) -> np.ndarray:
            return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype=dtype)

        return (
            concatenate(self.finished_returns, np.float64),
            concatenate(self.finished_costs, np.float64),
            concatenate(self.finished_lengths, np.int64),
        )
