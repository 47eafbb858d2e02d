"""Behaviour cloning: maximum-likelihood fit of the Gaussian policy to expert (s, a) pairs.

Used to initialise the generator of an adversarial run (``safeil train --bc-epochs N``), as OpenAI
Baselines' GAIL offers with its BC pre-training. The paper's Algorithm 1 starts from a random policy;
cloning the mixture first starts the generator near the experts, so that the 3e6 steps of LGAIL go
into meeting d0 rather than into learning to move (see docs/results.md).

The loss is the negative log-likelihood ``-mean log pi(a_E | s_E)`` of the expert actions under the
state-dependent mean and state-independent ``log_std`` of :class:`~safeil.rl.networks.GaussianPolicy`;
the observations are normalised by the statistics the learner's running normaliser is seeded with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # torch is imported where a clone is trained, so the config loads without it (the CLI's options)
    import torch

    from safeil.rl.networks import GaussianPolicy


@dataclass(frozen=True)
class BehaviorCloningConfig:
    """Adam on the negative log-likelihood of the expert actions."""

    epochs: int = 20
    """Passes over the expert pairs (20 reach a plateau on the 45,000 PointGoal1 pairs)."""
    learning_rate: float = 1e-3
    """Adam learning rate."""
    minibatch_size: int = 256
    """Pairs per Adam step."""

    def __post_init__(self) -> None:
        if isinstance(self.epochs, bool) or not isinstance(self.epochs, int) or self.epochs < 1:
            raise ValueError(f"epochs must be an integer >= 1, got {self.epochs!r}")
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be finite and > 0, got {self.learning_rate!r}")
        if isinstance(self.minibatch_size, bool) or not isinstance(self.minibatch_size, int) or self.minibatch_size < 1:
            raise ValueError(f"minibatch_size must be an integer >= 1, got {self.minibatch_size!r}")


def behavior_cloning_loss(policy: GaussianPolicy, observations: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """``-mean_i log pi(actions_i | observations_i)`` for normalised observations ``[B, D]``, actions ``[B, A]``."""
    return -policy.log_prob(observations, actions).mean()


def clone_behavior(
    policy: GaussianPolicy,
    observations: np.ndarray,
    actions: np.ndarray,
    config: BehaviorCloningConfig,
    seed: int,
) -> list[float]:
    """Fit ``policy`` in place to expert pairs and return the mean loss of each epoch.

    Args:
        policy: the policy to train (its mean network and ``log_std``).
        observations: ``[M, D]`` expert observations, already normalised as the policy sees them.
        actions: ``[M, A]`` expert actions as executed.
        config: optimiser settings.
        seed: seed of the minibatch order.
    """
    if observations.ndim != 2 or actions.ndim != 2 or len(observations) != len(actions) or len(observations) == 0:
        raise ValueError(
            f"need matching non-empty [M, D] observations and [M, A] actions, "
            f"got {observations.shape} and {actions.shape}"
        )
    import torch

    inputs = torch.as_tensor(observations, dtype=torch.float32)
    targets = torch.as_tensor(actions, dtype=torch.float32)
    optimizer = torch.optim.Adam(policy.parameters(), lr=config.learning_rate)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    epoch_losses: list[float] = []
    for _ in range(config.epochs):
        order = torch.from_numpy(rng.permutation(len(inputs)))
        total = 0.0
        for start in range(0, len(inputs), config.minibatch_size):
            index = order[start : start + config.minibatch_size]
            loss = behavior_cloning_loss(policy, inputs[index], targets[index])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += float(loss.detach()) * len(index)
        epoch_losses.append(total / len(inputs))
    return epoch_losses
