"""Value-function regression: the critic step of every epoch (paper Table 5: Adam, lr 1e-3, 80 iterations)."""

from __future__ import annotations

import numpy as np
import torch

from safeil.rl.networks import ValueNetwork


def value_loss(predictions: torch.Tensor, targets: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Mean squared error ``mean((V(s) - target)^2)`` over ``[B]``; returns ``(loss, metrics)``."""
    loss = (predictions - targets).pow(2).mean()
    return loss, {"value_loss": loss.detach()}


def update_critic(
    critic: ValueNetwork,
    optimizer: torch.optim.Optimizer,
    observations: torch.Tensor,
    targets: torch.Tensor,
    iterations: int,
    minibatch_size: int,
    rng: np.random.Generator,
) -> dict[str, float]:
    """``iterations`` Adam steps on minibatches of ``minibatch_size`` samples.

    Minibatches are drawn without replacement from successive random permutations of the batch, so
    80 iterations of 1,024 samples visit a 20,000-sample epoch about four times: far cheaper than the
    80 full-batch passes of Safety Starter Agents, and (being stochastic) no worse a fit.

    Args:
        critic: the value network, updated in place.
        optimizer: its Adam optimiser.
        observations: ``[B, D]`` normalised observations.
        targets: ``[B]`` regression targets (GAE lambda-returns).
        iterations: number of Adam steps.
        minibatch_size: samples per step (capped at B).
        rng: generator of the permutations.

    Returns:
        ``value_loss`` (mean over the steps) and ``value_loss_first`` (the first minibatch's loss).
    """
    batch_size = observations.shape[0]
    minibatch_size = min(minibatch_size, batch_size)
    permutation = rng.permutation(batch_size)
    position = 0
    losses: list[float] = []
    for _ in range(iterations):
        if position + minibatch_size > batch_size:
            permutation = rng.permutation(batch_size)
            position = 0
        index = torch.from_numpy(permutation[position : position + minibatch_size])
        position += minibatch_size
        loss, _ = value_loss(critic(observations[index]), targets[index])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    return {"value_loss": float(np.mean(losses)), "value_loss_first": losses[0]}
