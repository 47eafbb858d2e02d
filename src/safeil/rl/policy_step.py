"""The policy-step component interface and the batch it consumes.

A policy step (TRPO, PPO-clip, CPO) is handed to the trainer as a component; it sees one epoch's
data as a :class:`PolicyBatch` and changes the policy's parameters in place.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch

from safeil.rl.networks import GaussianPolicy


@dataclass(frozen=True)
class PolicyBatch:
    """One epoch of policy-step data, flattened over ``[T, N] -> [B]``.

    Attributes:
        observations: ``[B, D]`` float32 normalised observations.
        actions: ``[B, A]`` float32 sampled actions.
        advantages: ``[B]`` the advantage the Lagrangian steps ascend: with a multiplier, the
            penalised advantage of Eq. 18 (see :func:`penalized_advantages`); without, A_r.
        reward_advantages: ``[B]`` A_r (CPO's objective).
        cost_advantages: ``[B]`` A_c (CPO's constraint).
        constraint_violation: CPO's ``c``: (mean episode cost - cost_limit) / mean episode length,
            the per-step violation as in OmniSafe's CPO.
    """

    observations: torch.Tensor
    actions: torch.Tensor
    advantages: torch.Tensor
    reward_advantages: torch.Tensor
    cost_advantages: torch.Tensor
    constraint_violation: float


class PolicyStep(Protocol):
    """Improve ``policy`` in place on one epoch's :class:`PolicyBatch`; return scalar metrics."""

    def update(self, policy: GaussianPolicy, batch: PolicyBatch, rng: np.random.Generator) -> dict[str, float]: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


def penalized_advantages(
    reward_advantages: np.ndarray, cost_advantages: np.ndarray, multiplier: float, normalized: bool = True
) -> np.ndarray:
    """The Lagrangian advantage that the policy ascends.

    Eq. 18 (Stooke et al., 2020): ``(A_r - lambda * A_c) / (1 + lambda)`` when ``normalized``, which
    keeps the objective's scale bounded however large lambda grows; else ``A_r - lambda * A_c``.
    ``multiplier`` 0 gives back A_r (unconstrained TRPO/PPO).
    """
    if not (np.isfinite(multiplier) and multiplier >= 0):
        raise ValueError(f"multiplier must be finite and >= 0, got {multiplier}")
    combined = np.asarray(reward_advantages) - multiplier * np.asarray(cost_advantages)
    return combined / (1.0 + multiplier) if normalized else combined
