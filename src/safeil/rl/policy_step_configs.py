"""The policy steps' settings: TRPO's (paper Table 5 and Eq. 5), CPO's and PPO-clip's, each a frozen
dataclass that validates itself. They live apart from their algorithms (``safeil.rl.trust_region``,
``safeil.rl.cpo``, ``safeil.rl.ppo``) so that the configs, and the commands' options built from them, load
without torch (docs/performance.md, "Command start")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TRPOConfig:
    """TRPO policy step (paper Table 5 and Eq. 5)."""

    max_kl: float = 0.01
    """Trust-region radius delta on the mean KL(pi_old || pi_new) (paper Table 5: 0.01)."""
    conjugate_gradient_iterations: int = 10
    """CG iterations for F^{-1} g (Baselines and Safety Starter Agents: 10; OmniSafe: 15)."""
    damping: float = 0.1
    """Added to the Fisher matrix, F + damping I, for a well-conditioned CG (OmniSafe, Safety
    Starter Agents: 0.1)."""
    fisher_fraction: float = 0.2
    """Fraction of the batch on which Fisher-vector products are estimated (see fisher_subsample)."""
    line_search_decay: float = 0.8
    """Backtracking factor of the line search."""
    line_search_steps: int = 15
    """Maximum number of line-search trials."""
    entropy_coefficient: float = 0.0
    """beta of Eq. 18 (paper Table 5: 0)."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.max_kl) and self.max_kl > 0):
            raise ValueError(f"max_kl must be finite and > 0, got {self.max_kl}")
        if self.conjugate_gradient_iterations < 1:
            raise ValueError(f"conjugate_gradient_iterations must be >= 1, got {self.conjugate_gradient_iterations}")
        if not (np.isfinite(self.damping) and self.damping >= 0):
            raise ValueError(f"damping must be finite and >= 0, got {self.damping}")
        if not 0 < self.fisher_fraction <= 1:
            raise ValueError(f"fisher_fraction must be in (0, 1], got {self.fisher_fraction}")
        if not 0 < self.line_search_decay < 1:
            raise ValueError(f"line_search_decay must be in (0, 1), got {self.line_search_decay}")
        if self.line_search_steps < 1:
            raise ValueError(f"line_search_steps must be >= 1, got {self.line_search_steps}")
        if not (np.isfinite(self.entropy_coefficient) and self.entropy_coefficient >= 0):
            raise ValueError(f"entropy_coefficient must be finite and >= 0, got {self.entropy_coefficient}")


@dataclass(frozen=True)
class CPOConfig:
    """CPO policy step: TRPO's trust-region settings plus nothing else (the constraint value comes
    from the epoch's episode cost and the trainer's cost limit)."""

    trust_region: TRPOConfig = TRPOConfig()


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
