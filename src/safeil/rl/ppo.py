"""PPO-clip (Schulman et al., 2017) as a policy-step component."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from safeil.rl.networks import GaussianPolicy, gaussian_entropy, gaussian_kl, gaussian_log_prob
from safeil.rl.policy_step import PolicyBatch


@dataclass(frozen=True)
class PPOConfig:
    """PPO-clip policy step. Defaults follow OmniSafe's PPO-Lag except the minibatch, which is
    large (2,048) so that an epoch of 20,000 samples costs 10 Adam steps per pass, not 300."""

    clip_ratio: float = 0.2
    """epsilon of the clipped surrogate."""
    learning_rate: float = 3e-4
    """Adam learning rate of the policy."""
    update_epochs: int = 10
    """Passes over the epoch's data."""
    minibatch_size: int = 2048
    """Samples per Adam step."""
    target_kl: float = 0.02
    """Stop the passes early once the mean KL to the rollout policy exceeds this."""
    max_grad_norm: float = 40.0
    """Gradient-norm clip."""
    entropy_coefficient: float = 0.0
    """beta of Eq. 18."""

    def __post_init__(self) -> None:
        if not 0 < self.clip_ratio < 1:
            raise ValueError(f"clip_ratio must be in (0, 1), got {self.clip_ratio}")
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be finite and > 0, got {self.learning_rate}")
        if self.update_epochs < 1:
            raise ValueError(f"update_epochs must be >= 1, got {self.update_epochs}")
        if self.minibatch_size < 1:
            raise ValueError(f"minibatch_size must be >= 1, got {self.minibatch_size}")
        if not (self.target_kl > 0):
            raise ValueError(f"target_kl must be > 0, got {self.target_kl}")
        if not (self.max_grad_norm > 0):
            raise ValueError(f"max_grad_norm must be > 0, got {self.max_grad_norm}")
        if not (np.isfinite(self.entropy_coefficient) and self.entropy_coefficient >= 0):
            raise ValueError(f"entropy_coefficient must be finite and >= 0, got {self.entropy_coefficient}")


def ppo_clip_loss(
    log_prob: torch.Tensor,
    old_log_prob: torch.Tensor,
    advantages: torch.Tensor,
    clip_ratio: float,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Negative clipped surrogate, ``-mean(min(rho A, clip(rho, 1 - eps, 1 + eps) A))`` (PPO Eq. 7).

    Args:
        log_prob: ``[B]`` log pi_theta(a|s).
        old_log_prob: ``[B]`` log pi_old(a|s).
        advantages: ``[B]``.
        clip_ratio: eps.

    Returns:
        ``(loss, metrics)`` with the fraction of clipped samples in ``metrics``.
    """
    ratio = torch.exp(log_prob - old_log_prob)
    clipped = torch.clamp(ratio, 1.0 - clip_ratio, 1.0 + clip_ratio)
    loss = -torch.min(ratio * advantages, clipped * advantages).mean()
    clip_fraction = ((ratio - 1.0).abs() > clip_ratio).float().mean()
    return loss, {"clip_fraction": clip_fraction.detach()}


class PPOClipStep:
    """PPO-clip as a :class:`~safeil.rl.policy_step.PolicyStep` on ``batch.advantages``.

    Holds the policy's Adam optimiser (checkpointed via ``state_dict``).
    """

    def __init__(self, config: PPOConfig, policy: GaussianPolicy) -> None:
        self.config = config
        self.optimizer = torch.optim.Adam(policy.parameters(), lr=config.learning_rate)

    def update(self, policy: GaussianPolicy, batch: PolicyBatch, rng: np.random.Generator) -> dict[str, float]:
        config = self.config
        observations, actions, advantages = batch.observations, batch.actions, batch.advantages
        batch_size = observations.shape[0]
        old_mean, old_log_std = policy.frozen(observations)
        old_log_prob = gaussian_log_prob(old_mean, old_log_std, actions)
        kl = 0.0
        clip_fractions: list[float] = []
        passes = 0
        for _ in range(config.update_epochs):
            permutation = torch.from_numpy(rng.permutation(batch_size))
            for start in range(0, batch_size, config.minibatch_size):
                index = permutation[start : start + config.minibatch_size]
                mean, log_std = policy(observations[index])
                log_prob = gaussian_log_prob(mean, log_std, actions[index])
                loss, metrics = ppo_clip_loss(log_prob, old_log_prob[index], advantages[index], config.clip_ratio)
                loss = loss - config.entropy_coefficient * gaussian_entropy(log_std)
                self.optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(policy.parameters(), config.max_grad_norm)
                self.optimizer.step()
                clip_fractions.append(float(metrics["clip_fraction"]))
            passes += 1
            with torch.no_grad():
                new_mean, new_log_std = policy(observations)
                kl = float(gaussian_kl(old_mean, old_log_std, new_mean, new_log_std).mean())
            if kl > config.target_kl:
                break
        return {
            "kl": kl,
            "clip_fraction": float(np.mean(clip_fractions)),
            "update_passes": float(passes),
            "entropy": float(gaussian_entropy(policy.log_std.detach())),
        }

    def state_dict(self) -> dict[str, Any]:
        return {"optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.optimizer.load_state_dict(state["optimizer"])
