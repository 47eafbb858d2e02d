"""PPO-clip (Schulman et al., 2017) as a policy-step component."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from safeil.rl.networks import GaussianPolicy, gaussian_entropy, gaussian_kl, gaussian_log_prob
from safeil.rl.policy_step import PolicyBatch
from safeil.rl.policy_step_configs import PPOConfig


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
