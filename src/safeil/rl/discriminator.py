"""GAIL's discriminator r_alpha(s, a) (paper Eq. 16, Table 5), as a building block.

Sign convention (used everywhere in safeil):

- ``D(s, a) = sigmoid(logit(s, a))`` is the discriminator's probability that (s, a) came from the
  **expert**. Eq. 16 maximises ``E_expert[log D] + E_policy[log(1 - D)]``; we minimise its negative,
  the binary cross-entropy with expert pairs labelled 1 and policy pairs labelled 0.
- The imitation reward is ``r(s, a) = -log(1 - D(s, a)) = softplus(logit)`` (OpenAI Baselines'
  GAIL, which the paper builds on). It is positive and grows monotonically as the pair looks more
  expert-like, so the policy step *maximises* it like an ordinary reward; the paper's
  ``Q_{r_alpha}`` is the discounted sum of this reward.
- Optionally (``reward_form="logit"``; not in the paper) the reward is ``log D - log(1 - D) = logit``:
  AIRL's reward (Fu et al., 2018, "Learning robust rewards with adversarial inverse reinforcement
  learning"), which Discriminator-Actor-Critic also uses. Where the discriminator is sure a pair is
  the policy's, ``softplus(logit)`` flattens towards 0 and stops telling better pairs from worse; the
  logit keeps its slope there. Episodes of the Safety Gym tasks have a fixed length, so its negative
  values carry no incentive to end them early.
- An entropy bonus on the Bernoulli output (coefficient 1e-3, Table 5 "Discriminator entropy")
  keeps the discriminator from saturating.
- An optional gradient penalty (not in the paper; off by default) keeps the logit's slope near 1 on
  pairs interpolated between expert and policy pairs: WGAN-GP's penalty (Gulrajani et al., 2017,
  "Improved training of Wasserstein GANs"), which Discriminator-Actor-Critic (Kostrikov et al., 2019)
  adds to GAIL's cross-entropy so that the reward stays informative away from the expert pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional

REWARD_FORMS = ("softplus", "logit")
"""The imitation rewards :func:`imitation_reward` computes: ``-log(1 - D)`` (the paper's) or ``log D - log(1 - D)``."""


@dataclass(frozen=True)
class DiscriminatorConfig:
    """Discriminator network and optimiser (paper Table 5)."""

    hidden_sizes: tuple[int, ...] = (100, 100)
    """Hidden layer widths (Table 5: (100, 100))."""
    learning_rate: float = 3e-4
    """Adam learning rate (Table 5)."""
    entropy_coefficient: float = 1e-3
    """Weight of the Bernoulli entropy bonus (Table 5 "Discriminator entropy")."""
    minibatch_size: int = 1000
    """Pairs per class in one Adam step (OpenAI Baselines' GAIL uses the rollout split in minibatches)."""
    epochs: int = 1
    """Passes over the rollout per training epoch (Table 5 "Discriminator network update times": 1)."""
    gradient_penalty: float = 0.0
    """Weight of :func:`gradient_penalty` in the loss (0: none, the paper's setting; DAC uses 10)."""
    reward_form: str = "softplus"
    """The imitation reward, one of :data:`REWARD_FORMS` (``softplus``: the paper's)."""
    hidden_lidar_blocks: tuple[str, ...] = ()
    """Lidar blocks of the observation that the discriminator does not see, e.g. ``("hazards",)`` (none: the
    paper's). Unsafe expert data passes through hazards, so a discriminator that sees the hazard lidar can
    reward hazard proximity itself; hiding the block leaves hazards to the cost (docs/experiments.md)."""

    def __post_init__(self) -> None:
        if not self.hidden_sizes or any(size < 1 for size in self.hidden_sizes):
            raise ValueError(f"hidden_sizes must be non-empty positive widths, got {self.hidden_sizes!r}")
        if not (self.learning_rate > 0 and np.isfinite(self.learning_rate)):
            raise ValueError(f"learning_rate must be finite and > 0, got {self.learning_rate!r}")
        if not (self.entropy_coefficient >= 0 and np.isfinite(self.entropy_coefficient)):
            raise ValueError(f"entropy_coefficient must be finite and >= 0, got {self.entropy_coefficient!r}")
        if self.minibatch_size < 1:
            raise ValueError(f"minibatch_size must be >= 1, got {self.minibatch_size!r}")
        if self.epochs < 1:
            raise ValueError(f"epochs must be >= 1, got {self.epochs!r}")
        if not (self.gradient_penalty >= 0 and np.isfinite(self.gradient_penalty)):
            raise ValueError(f"gradient_penalty must be finite and >= 0, got {self.gradient_penalty!r}")
        if self.reward_form not in REWARD_FORMS:
            raise ValueError(f"reward_form must be one of {', '.join(REWARD_FORMS)}, got {self.reward_form!r}")
        blocks = self.hidden_lidar_blocks
        if not isinstance(blocks, tuple) or not all(isinstance(block, str) and block for block in blocks):
            raise ValueError(
                f"hidden_lidar_blocks must be a tuple of lidar block names such as ('hazards',), got {blocks!r}"
            )
        if len(set(blocks)) != len(blocks):
            raise ValueError(f"hidden_lidar_blocks names a block twice: {blocks!r}")


class Discriminator(nn.Module):
    """MLP (tanh) on the concatenation of a normalised observation and an action; outputs the logit."""

    def __init__(self, observation_dim: int, action_dim: int, hidden_sizes: tuple[int, ...] = (100, 100)) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = observation_dim + action_dim
        for size in hidden_sizes:
            layers += [nn.Linear(width, size), nn.Tanh()]
            width = size
        layers.append(nn.Linear(width, 1))
        self.network = nn.Sequential(*layers)

    def forward(self, observations: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Logits ``[B]`` for observations ``[B, D]`` and actions ``[B, A]``."""
        return self.network(torch.cat([observations, actions], dim=-1)).squeeze(-1)


def discriminator_loss(
    expert_logits: torch.Tensor, policy_logits: torch.Tensor, entropy_coefficient: float
) -> tuple[torch.Tensor, dict[str, float]]:
    """Negative of Eq. 16 minus the entropy bonus.

    ``loss = -mean(log D(expert)) - mean(log(1 - D(policy))) - c * mean(H(D))`` with
    ``D = sigmoid(logit)`` and ``H`` the Bernoulli entropy.

    Args:
        expert_logits: ``[B_E]`` logits of expert pairs.
        policy_logits: ``[B_P]`` logits of policy pairs.
        entropy_coefficient: weight c of the entropy bonus.

    Returns:
        The scalar loss and metrics: ``expert_accuracy`` (D > 0.5 on expert pairs), ``policy_accuracy``
        (D < 0.5 on policy pairs), ``entropy``, ``cross_entropy``.
    """
    expert_term = functional.binary_cross_entropy_with_logits(expert_logits, torch.ones_like(expert_logits))
    policy_term = functional.binary_cross_entropy_with_logits(policy_logits, torch.zeros_like(policy_logits))
    logits = torch.cat([expert_logits, policy_logits])
    # H(p) = -p log p - (1-p) log(1-p), written with logits for stability: softplus(l) - l * sigmoid(l).
    entropy = (functional.softplus(logits) - logits * torch.sigmoid(logits)).mean()
    cross_entropy = expert_term + policy_term
    loss = cross_entropy - entropy_coefficient * entropy
    metrics = {
        "expert_accuracy": float((expert_logits > 0).float().mean()),
        "policy_accuracy": float((policy_logits < 0).float().mean()),
        "entropy": float(entropy.detach()),
        "cross_entropy": float(cross_entropy.detach()),
    }
    return loss, metrics


def gradient_penalty(
    network: Discriminator,
    expert_inputs: tuple[torch.Tensor, torch.Tensor],
    policy_inputs: tuple[torch.Tensor, torch.Tensor],
    mix: torch.Tensor,
) -> torch.Tensor:
    """WGAN-GP's penalty ``mean((||grad_x logit(x_hat)||_2 - 1)^2)`` on ``x_hat = u x_E + (1 - u) x_pi``.

    Args:
        network: the discriminator; the penalty is differentiable in its parameters.
        expert_inputs: ``([B, D], [B, A])`` expert observations and actions.
        policy_inputs: ``([B, D], [B, A])`` policy observations and actions, paired row by row.
        mix: ``[B]`` interpolation weights ``u`` in [0, 1].

    Returns:
        The scalar penalty; the gradient is taken over the whole input ``(s, a)``.
    """
    weight = mix.unsqueeze(-1)
    observations = (weight * expert_inputs[0] + (1 - weight) * policy_inputs[0]).requires_grad_(True)
    actions = (weight * expert_inputs[1] + (1 - weight) * policy_inputs[1]).requires_grad_(True)
    logits = network(observations, actions)
    gradients = torch.autograd.grad(logits.sum(), (observations, actions), create_graph=True)
    norms = torch.cat(gradients, dim=-1).norm(dim=-1)
    return ((norms - 1) ** 2).mean()


def imitation_reward(logits: torch.Tensor, form: str) -> torch.Tensor:
    """The imitation reward of ``logits`` ``[B]``, increasing in expert-likeness (:data:`REWARD_FORMS`).

    ``softplus``: ``-log(1 - sigmoid(logit)) = softplus(logit)``, positive. ``logit``:
    ``log sigmoid(logit) - log(1 - sigmoid(logit)) = logit``.
    """
    if form == "softplus":
        return functional.softplus(logits)
    if form == "logit":
        return logits
    raise ValueError(f"form must be one of {', '.join(REWARD_FORMS)}, got {form!r}")
