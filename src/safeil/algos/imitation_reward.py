"""The adversarial reward component: a GAIL discriminator as a :class:`~safeil.rl.reward_source.RewardSource`.

Each epoch (paper Algorithm 1, lines 3-8 for alpha): the discriminator takes ``epochs`` passes of
Adam steps on the loss of Eq. 16, contrasting the rollout's (s, a) pairs with expert pairs drawn from
the dataset, then relabels every rollout step with the imitation reward ``softplus(logit)`` (see
``safeil.rl.discriminator`` for the sign convention). RAIL subtracts a fixed ``penalty * c(s, a)``
(appendix C); LGAIL, GAIL and CGAIL use the imitation reward alone and handle the cost elsewhere
(multiplier, CPO step).

Observations are standardised with fixed statistics of the expert dataset (clipped to +-10), so the
discriminator's input scale does not drift with the policy's running normaliser.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from safeil.rl.discriminator import (
    Discriminator,
    DiscriminatorConfig,
    discriminator_loss,
    gradient_penalty,
    imitation_reward,
)
from safeil.rl.normalization import standardize
from safeil.rl.rollout import Rollout

OBSERVATION_CLIP = 10.0


def check_hidden_lidar_blocks(env_id: str, hidden_lidar_blocks: tuple[str, ...]) -> dict[str, slice]:
    """The lidar columns of task ``env_id`` (``safeil.envs.lidar_block_columns``), once every hidden block
    is one of them.

    Raises:
        ValueError: naming a hidden block the task's observation does not have.
    """
    from safeil.envs import lidar_block_columns

    blocks = lidar_block_columns(env_id)
    missing = [block for block in hidden_lidar_blocks if block not in blocks]
    if missing:
        have = ", ".join(blocks) if blocks else "none"
        raise ValueError(
            f"discriminator.hidden_lidar_blocks: {env_id} has no lidar block {missing[0]!r}; its blocks: {have}"
        )
    return blocks


def discriminator_columns(env_id: str, observation_dim: int, hidden_lidar_blocks: tuple[str, ...]) -> np.ndarray:
    """The observation columns a discriminator sees: all ``observation_dim`` but those of the hidden lidar
    blocks of task ``env_id`` (:func:`check_hidden_lidar_blocks`)."""
    blocks = check_hidden_lidar_blocks(env_id, hidden_lidar_blocks) if hidden_lidar_blocks else {}
    hidden = np.zeros(observation_dim, dtype=bool)
    for block in hidden_lidar_blocks:
        hidden[blocks[block]] = True
    return np.flatnonzero(~hidden)


class DiscriminatorReward:
    """Imitation reward learned adversarially from expert pairs.

    Args:
        expert_observations: ``[M, D]`` raw expert observations.
        expert_actions: ``[M, A]`` expert actions as executed (clipped to the action space).
        config: network and optimiser settings.
        penalty: RAIL's fixed weight on the environment cost subtracted from the reward (0 otherwise).
        seed: initialisation seed of the network.
        observation_columns: the observation columns the discriminator sees (default: all); see
            :func:`discriminator_columns`.
    """

    def __init__(
        self,
        expert_observations: np.ndarray,
        expert_actions: np.ndarray,
        config: DiscriminatorConfig,
        penalty: float = 0.0,
        seed: int = 0,
        observation_columns: np.ndarray | None = None,
    ) -> None:
        if expert_observations.ndim != 2 or expert_actions.ndim != 2:
            raise ValueError(
                f"expert arrays must be [M, D] and [M, A], got {expert_observations.shape} and {expert_actions.shape}"
            )
        if len(expert_observations) != len(expert_actions) or len(expert_observations) == 0:
            raise ValueError(
                f"need the same, non-zero number of expert observations and actions, got "
                f"{len(expert_observations)} and {len(expert_actions)}"
            )
        if not (np.isfinite(penalty) and penalty >= 0):
            raise ValueError(f"penalty must be finite and >= 0, got {penalty!r}")
        dimension = expert_observations.shape[1]
        self.observation_columns: np.ndarray | slice = slice(None)  # all, as a view
        if observation_columns is not None:
            columns = np.asarray(observation_columns)
            if columns.ndim != 1 or len(columns) == 0 or columns.min() < 0 or columns.max() >= dimension:
                raise ValueError(f"observation_columns must index the {dimension} observation columns, got {columns!r}")
            self.observation_columns = columns
        self.config = config
        self.penalty = float(penalty)
        seen = expert_observations[:, self.observation_columns]
        self.observation_mean = seen.mean(axis=0)
        self.observation_std = seen.std(axis=0) + 1e-8
        self.expert_observations = torch.from_numpy(self._normalize(expert_observations))
        self.expert_actions = torch.from_numpy(np.asarray(expert_actions, dtype=np.float32))
        with torch.random.fork_rng():
            torch.manual_seed(seed)
            self.network = Discriminator(seen.shape[1], expert_actions.shape[1], config.hidden_sizes)
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=config.learning_rate)

    def _normalize(self, observations: np.ndarray) -> np.ndarray:
        """The seen columns of raw observations ``[B, D]``, standardised: the discriminator's input ``[B, D']``."""
        return standardize(
            observations[:, self.observation_columns], self.observation_mean, self.observation_std, OBSERVATION_CLIP
        )

    def logits(self, observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Discriminator logits ``[B]`` of raw observations ``[B, D]`` and actions ``[B, A]``."""
        with torch.inference_mode():
            return (
                self.network(
                    torch.from_numpy(self._normalize(observations)),
                    torch.from_numpy(np.asarray(actions, dtype=np.float32)),
                )
                .numpy()
                .astype(np.float64)
            )

    def imitation_rewards(self, observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The imitation reward ``[B]`` of raw observations ``[B, D]`` and actions ``[B, A]`` in the configured
        form (Eq. 16's ``softplus(logit)`` by default), without RAIL's cost penalty."""
        with torch.inference_mode():
            logits = self.network(
                torch.from_numpy(self._normalize(observations)), torch.from_numpy(np.asarray(actions, dtype=np.float32))
            )
            return imitation_reward(logits, self.config.reward_form).numpy().astype(np.float64)

    def update(self, observations: np.ndarray, actions: np.ndarray, rng: np.random.Generator) -> dict[str, float]:
        """Adam steps on Eq. 16 with the policy pairs ``[B, D]``/``[B, A]`` against expert pairs."""
        policy_observations = torch.from_numpy(self._normalize(observations))
        policy_actions = torch.from_numpy(np.asarray(actions, dtype=np.float32))
        size = len(policy_observations)
        minibatch = min(self.config.minibatch_size, size)
        totals: dict[str, float] = {}
        steps = 0
        for _ in range(self.config.epochs):
            order = rng.permutation(size)
            for start in range(0, size - minibatch + 1, minibatch):
                policy_index = torch.from_numpy(order[start : start + minibatch])
                expert_index = torch.from_numpy(rng.integers(0, len(self.expert_observations), size=minibatch))
                expert_pairs = (self.expert_observations[expert_index], self.expert_actions[expert_index])
                policy_pairs = (policy_observations[policy_index], policy_actions[policy_index])
                loss, metrics = discriminator_loss(
                    self.network(*expert_pairs), self.network(*policy_pairs), self.config.entropy_coefficient
                )
                if self.config.gradient_penalty:
                    mix = torch.from_numpy(rng.random(minibatch, dtype=np.float32))
                    penalty = gradient_penalty(self.network, expert_pairs, policy_pairs, mix)
                    loss = loss + self.config.gradient_penalty * penalty
                    metrics["gradient_penalty"] = float(penalty.detach())
                self.optimizer.zero_grad()
                loss.backward()
                self.optimizer.step()
                for key, value in metrics.items():
                    totals[key] = totals.get(key, 0.0) + value
                steps += 1
        return {f"discriminator_{key}": value / max(steps, 1) for key, value in totals.items()}

    def rewards(self, rollout: Rollout, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, float]]:
        """Update on the rollout, then relabel it: the imitation reward minus ``penalty * cost``, ``[T, N]``."""
        steps, num_envs, observation_dim = rollout.observations.shape
        observations = rollout.observations.reshape(-1, observation_dim)
        actions = rollout.env_actions.reshape(steps * num_envs, -1)
        metrics = self.update(observations, actions, rng)
        reward = self.imitation_rewards(observations, actions).reshape(steps, num_envs)
        metrics["imitation_reward_mean"] = float(reward.mean())
        if self.penalty:
            reward = reward - self.penalty * rollout.costs
        return reward, metrics

    def state_dict(self) -> dict[str, Any]:
        return {
            "network": self.network.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "observation_mean": torch.from_numpy(self.observation_mean.copy()),
            "observation_std": torch.from_numpy(self.observation_std.copy()),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.network.load_state_dict(state["network"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.observation_mean = state["observation_mean"].numpy().astype(np.float64).copy()
        self.observation_std = state["observation_std"].numpy().astype(np.float64).copy()
