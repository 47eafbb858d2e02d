"""Trust-region machinery: conjugate gradient, Fisher-vector products and the TRPO step.

TRPO (Schulman et al., 2015; paper Eq. 5) maximises the surrogate
``L(theta) = E[pi_theta(a|s) / pi_old(a|s) * A]`` subject to ``E_s[KL(pi_old || pi_theta)] <= delta``.
The natural-gradient direction ``x = F^{-1} g`` is found by conjugate gradient on Fisher-vector
products, scaled to the trust-region boundary ``sqrt(2 delta / x^T F x)``, and a backtracking line
search then accepts the largest fraction of that step whose full-batch KL is within ``delta`` and
whose surrogate does not decrease. If no fraction passes, the policy is left unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from safeil.rl.networks import GaussianPolicy, gaussian_entropy, gaussian_kl, gaussian_log_prob
from safeil.rl.policy_step import PolicyBatch
from safeil.rl.policy_step_configs import TRPOConfig


def flat_parameters(parameters: Iterable[torch.Tensor]) -> torch.Tensor:
    """All parameters concatenated into one detached vector."""
    return torch.cat([parameter.detach().reshape(-1) for parameter in parameters])


def set_flat_parameters(parameters: Iterable[torch.Tensor], flat: torch.Tensor) -> None:
    """Write the vector ``flat`` back into ``parameters`` (inverse of :func:`flat_parameters`)."""
    offset = 0
    with torch.no_grad():
        for parameter in parameters:
            size = parameter.numel()
            parameter.copy_(flat[offset : offset + size].view_as(parameter))
            offset += size


def flat_gradient(output: torch.Tensor, parameters: Sequence[torch.Tensor], **kwargs: Any) -> torch.Tensor:
    """d output / d parameters as one vector."""
    gradients = torch.autograd.grad(output, parameters, **kwargs)
    return torch.cat([gradient.reshape(-1) for gradient in gradients])


def conjugate_gradient(
    matrix_vector_product: Callable[[torch.Tensor], torch.Tensor],
    b: torch.Tensor,
    iterations: int = 10,
    residual_tolerance: float = 1e-10,
) -> torch.Tensor:
    """Approximately solve ``A x = b`` for symmetric positive-definite ``A`` given only ``v -> A v``.

    Standard CG (Nocedal & Wright, Algorithm 5.2) from ``x0 = 0``; stops after ``iterations``
    products or when the squared residual falls below ``residual_tolerance``. Exact after
    ``dim`` iterations in exact arithmetic.
    """
    x = torch.zeros_like(b)
    residual = b.clone()
    direction = b.clone()
    residual_norm = residual @ residual
    for _ in range(iterations):
        if residual_norm < residual_tolerance:
            break
        product = matrix_vector_product(direction)
        step = residual_norm / (direction @ product)
        x += step * direction
        residual -= step * product
        new_residual_norm = residual @ residual
        direction = residual + (new_residual_norm / residual_norm) * direction
        residual_norm = new_residual_norm
    return x


def fisher_vector_product_function(
    policy: GaussianPolicy, observations: torch.Tensor, damping: float
) -> Callable[[torch.Tensor], torch.Tensor]:
    """``v -> (F + damping I) v`` at the current parameters, F the Fisher matrix on ``observations``.

    F is the Hessian of ``mean_s KL(pi_current(.|s) || pi_theta(.|s))`` at ``theta = current``,
    computed by double back-propagation. The graph of the first derivative is built once and reused
    for every product, so each CG iteration costs one backward pass.
    """
    parameters = list(policy.parameters())
    old_mean, old_log_std = policy.frozen(observations)
    mean, log_std = policy(observations)
    kl = gaussian_kl(old_mean, old_log_std, mean, log_std).mean()
    kl_gradient = flat_gradient(kl, parameters, create_graph=True)

    def product(vector: torch.Tensor) -> torch.Tensor:
        hessian_vector = flat_gradient(kl_gradient @ vector, parameters, retain_graph=True)
        return hessian_vector + damping * vector

    return product


def fisher_subsample(batch_size: int, fraction: float, rng: np.random.Generator) -> torch.Tensor:
    """Indices of the random ``fraction`` of the batch on which Fisher-vector products are computed.

    The Fisher matrix is an average over states; estimating it on a subsample (OmniSafe uses every
    4th sample, Baselines' TRPO 20%) makes each CG iteration proportionally cheaper, while the
    gradient, KL and surrogate of the line search still use the full batch.
    """
    size = max(1, int(round(fraction * batch_size)))
    if size >= batch_size:
        return torch.arange(batch_size)
    return torch.from_numpy(np.sort(rng.choice(batch_size, size=size, replace=False)))


@dataclass(frozen=True)
class LineSearchResult:
    """Outcome of :func:`backtracking_line_search`: the accepted fraction (0 if none) and the
    metrics of the accepted point (those of the old point if none)."""

    step_fraction: float
    backtracks: int
    metrics: dict[str, float]


def backtracking_line_search(
    parameters: Sequence[torch.Tensor],
    old_parameters: torch.Tensor,
    full_step: torch.Tensor,
    evaluate: Callable[[], dict[str, float]],
    is_acceptable: Callable[[dict[str, float]], bool],
    decay: float,
    max_backtracks: int,
) -> LineSearchResult:
    """Try ``old + decay^j * full_step`` for j = 0, 1, ... and keep the first acceptable point.

    ``evaluate`` is called with the trial parameters in place and returns its metrics; if no trial
    is acceptable the parameters are restored to ``old_parameters``.
    """
    for backtrack in range(max_backtracks):
        fraction = decay**backtrack
        set_flat_parameters(parameters, old_parameters + fraction * full_step)
        metrics = evaluate()
        if is_acceptable(metrics):
            return LineSearchResult(step_fraction=fraction, backtracks=backtrack, metrics=metrics)
    set_flat_parameters(parameters, old_parameters)
    return LineSearchResult(step_fraction=0.0, backtracks=max_backtracks, metrics=evaluate())


def surrogate_objective(log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor) -> torch.Tensor:
    """Importance-sampled surrogate ``mean(pi / pi_old * A)`` (Schulman et al., 2015, Eq. 14)."""
    return (torch.exp(log_prob - old_log_prob) * advantages).mean()


class TRPOStep:
    """TRPO as a :class:`~safeil.rl.policy_step.PolicyStep` on ``batch.advantages``.

    Maximises ``mean(ratio * A) + beta * H(pi)`` (Eq. 18 with A the penalised advantage).
    """

    def __init__(self, config: TRPOConfig) -> None:
        self.config = config

    def update(self, policy: GaussianPolicy, batch: PolicyBatch, rng: np.random.Generator) -> dict[str, float]:
        config = self.config
        parameters = list(policy.parameters())
        observations, actions, advantages = batch.observations, batch.actions, batch.advantages
        old_mean, old_log_std = policy.frozen(observations)
        old_log_prob = gaussian_log_prob(old_mean, old_log_std, actions)

        def objective(mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
            log_prob = gaussian_log_prob(mean, log_std, actions)
            return surrogate_objective(log_prob, old_log_prob, advantages) + (
                config.entropy_coefficient * gaussian_entropy(log_std)
            )

        mean, log_std = policy(observations)
        objective_before = objective(mean, log_std)
        gradient = flat_gradient(objective_before, parameters)
        objective_before_value = float(objective_before.detach())

        subsample = fisher_subsample(observations.shape[0], config.fisher_fraction, rng)
        fisher_product = fisher_vector_product_function(policy, observations[subsample], config.damping)
        direction = conjugate_gradient(fisher_product, gradient, config.conjugate_gradient_iterations)
        curvature = float(direction @ fisher_product(direction))
        # Scale so that the quadratic KL model 0.5 x^T F x equals delta (Schulman et al., 2015, App. C).
        step_size = float(np.sqrt(2.0 * config.max_kl / (curvature + 1e-8)))
        full_step = step_size * direction
        expected_improvement = float(gradient @ full_step)
        old_parameters = flat_parameters(parameters)

        def evaluate() -> dict[str, float]:
            with torch.no_grad():
                new_mean, new_log_std = policy(observations)
                kl = gaussian_kl(old_mean, old_log_std, new_mean, new_log_std).mean()
                value = objective(new_mean, new_log_std)
            return {"kl": float(kl), "improvement": float(value) - objective_before_value}

        def is_acceptable(metrics: dict[str, float]) -> bool:
            return (
                np.isfinite(metrics["kl"])
                and np.isfinite(metrics["improvement"])
                and metrics["kl"] <= config.max_kl
                and metrics["improvement"] >= 0.0
            )

        result = backtracking_line_search(
            parameters,
            old_parameters,
            full_step,
            evaluate,
            is_acceptable,
            config.line_search_decay,
            config.line_search_steps,
        )
        return {
            "kl": result.metrics["kl"],
            "surrogate_improvement": result.metrics["improvement"],
            "expected_improvement": expected_improvement * result.step_fraction,
            "step_fraction": result.step_fraction,
            "backtracks": float(result.backtracks),
            "entropy": float(gaussian_entropy(policy.log_std.detach())),
            "gradient_norm": float(gradient.norm()),
        }

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        del state
