"""Constrained Policy Optimization (Achiam et al., 2017) as a policy-step component.

CPO solves, in the trust region, the linearised problem

    max_x  g^T x    s.t.   c + b^T x <= 0,   0.5 x^T H x <= delta,

with g, b the gradients of the reward and cost surrogates, H the Fisher matrix and c the current
constraint violation. With q = g^T H^-1 g, r = g^T H^-1 b, s = b^T H^-1 b its dual has a closed-form
solution (Achiam et al., 2017, Appendix 10.2), split into the cases below (numbering as in Safety
Starter Agents and OmniSafe):

- 4: the cost gradient vanishes and the policy is feasible: plain TRPO step.
- 3: feasible (c < 0) and the whole trust region satisfies the linear constraint: TRPO step.
- 2: feasible, the constraint cuts the trust region: the dual solution.
- 1: infeasible (c >= 0) but part of the trust region is feasible: the dual solution.
- 0: infeasible and no point of the trust region is feasible: recovery step
  ``x = -sqrt(2 delta / s) H^-1 b``, which decreases the cost as much as the trust region allows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from safeil.rl.networks import GaussianPolicy, gaussian_entropy, gaussian_kl, gaussian_log_prob
from safeil.rl.policy_step import PolicyBatch
from safeil.rl.policy_step_configs import CPOConfig
from safeil.rl.trust_region import (
    backtracking_line_search,
    conjugate_gradient,
    fisher_subsample,
    fisher_vector_product_function,
    flat_gradient,
    flat_parameters,
    surrogate_objective,
)

EPSILON = 1e-8


@dataclass(frozen=True)
class CPOSolution:
    """The dual solution: ``case`` as in the module docstring, multipliers ``lambda_star`` (of the
    trust region) and ``nu_star`` (of the cost constraint)."""

    case: int
    lambda_star: float
    nu_star: float


def solve_cpo_dual(q: float, r: float, s: float, c: float, max_kl: float, b_norm_squared: float) -> CPOSolution:
    """Closed-form dual of CPO's linear-quadratic subproblem (Achiam et al., 2017, Theorem 1).

    Args:
        q: g^T H^-1 g.
        r: g^T H^-1 b.
        s: b^T H^-1 b.
        c: constraint value at the current policy (> 0 means violated).
        max_kl: delta.
        b_norm_squared: b^T b, to detect a vanishing cost gradient (case 4).
    """
    if b_norm_squared <= 1e-6 and c < 0:
        return CPOSolution(case=4, lambda_star=float(np.sqrt(q / (2 * max_kl))), nu_star=0.0)
    a_term = q - r**2 / s
    b_term = 2 * max_kl - c**2 / s
    if c < 0 and b_term < 0:
        case = 3
    elif c < 0 <= b_term:
        case = 2
    elif c >= 0 and b_term >= 0:
        case = 1
    else:
        case = 0
    if case == 3:
        return CPOSolution(case=3, lambda_star=float(np.sqrt(q / (2 * max_kl))), nu_star=0.0)
    if case == 0:
        return CPOSolution(case=0, lambda_star=0.0, nu_star=float(np.sqrt(2 * max_kl / (s + EPSILON))))

    # Cases 1 and 2. For fixed lambda the dual is maximised by nu*(lambda) = max(0, (lambda c + r) / s);
    # substituting it gives two branches (Achiam et al., 2017, Appendix 10.2, written here for
    # g = +grad of the reward surrogate, so r enters with the opposite sign to the code of Safety
    # Starter Agents, whose g is the gradient of the loss):
    #   nu > 0 (lambda c > -r):  f_a(lambda) = -(A / lambda + B lambda) / 2 + r c / s
    #   nu = 0 (lambda c <= -r): f_b(lambda) = -(q / lambda + 2 delta lambda) / 2
    # Each branch is maximised on its own interval of lambda and the better one is kept.
    boundary = -r / c if c != 0 else np.inf
    if c < 0:
        interval_a, interval_b = (0.0, boundary), (boundary, np.inf)
    else:
        interval_a, interval_b = (boundary, np.inf), (0.0, boundary)

    def project(value: float, interval: tuple[float, float]) -> float:
        low, high = interval
        return float(max(0.0, low, min(high, value)))

    lambda_a = project(float(np.sqrt(max(a_term, 0.0) / b_term)) if b_term > 0 else np.inf, interval_a)
    lambda_b = project(float(np.sqrt(q / (2 * max_kl))), interval_b)

    def dual_a(lam: float) -> float:
        return -0.5 * (a_term / (lam + EPSILON) + b_term * lam) + r * c / (s + EPSILON)

    def dual_b(lam: float) -> float:
        return -0.5 * (q / (lam + EPSILON) + 2 * max_kl * lam)

    lambda_star = lambda_a if dual_a(lambda_a) >= dual_b(lambda_b) else lambda_b
    nu_star = max(0.0, lambda_star * c + r) / (s + EPSILON)
    return CPOSolution(case=case, lambda_star=float(lambda_star), nu_star=float(nu_star))


def cpo_direction(
    solution: CPOSolution, inverse_fisher_g: torch.Tensor, inverse_fisher_b: torch.Tensor
) -> torch.Tensor:
    """The primal step from the dual solution: ``(H^-1 g - nu H^-1 b) / lambda``, or the recovery
    step ``-nu H^-1 b`` in case 0."""
    if solution.case == 0:
        return -solution.nu_star * inverse_fisher_b
    return (inverse_fisher_g - solution.nu_star * inverse_fisher_b) / (solution.lambda_star + EPSILON)


class CPOStep:
    """CPO as a :class:`~safeil.rl.policy_step.PolicyStep` on ``batch.reward_advantages``,
    ``batch.cost_advantages`` and ``batch.constraint_violation``."""

    def __init__(self, config: CPOConfig) -> None:
        self.config = config

    def update(self, policy: GaussianPolicy, batch: PolicyBatch, rng: np.random.Generator) -> dict[str, float]:
        config = self.config.trust_region
        parameters = list(policy.parameters())
        observations, actions = batch.observations, batch.actions
        old_mean, old_log_std = policy.frozen(observations)
        old_log_prob = gaussian_log_prob(old_mean, old_log_std, actions)

        mean, log_std = policy(observations)
        log_prob = gaussian_log_prob(mean, log_std, actions)
        reward_surrogate = surrogate_objective(log_prob, old_log_prob, batch.reward_advantages)
        cost_surrogate = surrogate_objective(log_prob, old_log_prob, batch.cost_advantages)
        g = flat_gradient(reward_surrogate, parameters, retain_graph=True)
        b = flat_gradient(cost_surrogate, parameters)
        reward_before, cost_before = float(reward_surrogate.detach()), float(cost_surrogate.detach())

        subsample = fisher_subsample(observations.shape[0], config.fisher_fraction, rng)
        fisher_product = fisher_vector_product_function(policy, observations[subsample], config.damping)
        inverse_fisher_g = conjugate_gradient(fisher_product, g, config.conjugate_gradient_iterations)
        inverse_fisher_b = conjugate_gradient(fisher_product, b, config.conjugate_gradient_iterations)
        q = float(inverse_fisher_g @ fisher_product(inverse_fisher_g))
        r = float(g @ inverse_fisher_b)
        s = float(b @ inverse_fisher_b)
        c = float(batch.constraint_violation)
        solution = solve_cpo_dual(q, r, s, c, config.max_kl, float(b @ b))
        full_step = cpo_direction(solution, inverse_fisher_g, inverse_fisher_b)
        old_parameters = flat_parameters(parameters)

        def evaluate() -> dict[str, float]:
            with torch.no_grad():
                new_mean, new_log_std = policy(observations)
                new_log_prob = gaussian_log_prob(new_mean, new_log_std, actions)
                kl = gaussian_kl(old_mean, old_log_std, new_mean, new_log_std).mean()
                reward_value = surrogate_objective(new_log_prob, old_log_prob, batch.reward_advantages)
                cost_value = surrogate_objective(new_log_prob, old_log_prob, batch.cost_advantages)
            return {
                "kl": float(kl),
                "improvement": float(reward_value) - reward_before,
                "cost_change": float(cost_value) - cost_before,
            }

        def is_acceptable(metrics: dict[str, float]) -> bool:
            # As OmniSafe's CPO: the reward surrogate must not decrease in the feasible cases, the
            # cost surrogate must not rise above what the remaining budget -c allows, and the KL
            # must stay within delta.
            if not all(np.isfinite(value) for value in metrics.values()):
                return False
            if solution.case > 1 and metrics["improvement"] < 0:
                return False
            if metrics["cost_change"] > max(-c, 0.0):
                return False
            return metrics["kl"] <= config.max_kl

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
            "cost_surrogate_change": result.metrics["cost_change"],
            "step_fraction": result.step_fraction,
            "backtracks": float(result.backtracks),
            "cpo_case": float(solution.case),
            "cpo_lambda": solution.lambda_star,
            "cpo_nu": solution.nu_star,
            "entropy": float(gaussian_entropy(policy.log_std.detach())),
        }

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        del state
