"""The LGAIL objective F (Eq. 4), its gradients (Lemma 1) and its exact inner maximum g(theta).

Signs and units. The paper's Eq. 4 is

    F(theta, alpha, lambda) = V(pi_E, r_alpha) - V(pi_theta, r_alpha) + lambda (J_C(pi_theta) - d0)
                              - psi(alpha, lambda),

with V and J_C discounted sums (not normalised by 1 - gamma). The adversary (alpha, lambda) maximises F,
so r_alpha is large on pairs the expert visits more than the policy: **r_alpha rewards expert-like
pairs**. The policy minimises F, i.e. maximises V(pi, r_alpha) - lambda J_C(pi).

Discriminator class. r_alpha(s, a) = <phi(s, a), alpha> with features ``[S, A, q]`` (one-hot features give
the tabular class, q = S * A) and Lambda the box ``|alpha_i| <= alpha_bound`` (bounded and closed, as in
section 3). The multiplier lives in ``[0, lambda_max]`` (section 4.2.1). The regulariser is the quadratic
``psi = alpha_weight / 2 ||alpha||^2 + lambda_weight / 2 lambda^2`` (Assumption 5 with
mu = min(alpha_weight, lambda_weight); Assumption 4 with L_psi = max of the two).

Exact inner maximum. Both terms of F separate per coordinate of (alpha, lambda), so with
``b = Phi^T (nu_E - nu_pi) / (1 - gamma)`` and ``u = J_C(pi) - d0``

    g(theta) = sum_i huber(b_i; alpha_weight, alpha_bound) + huber_plus(u; lambda_weight, lambda_max),

where ``huber(x; w, M) = max_{|y| <= M} (x y - w y^2 / 2)`` and ``huber_plus`` is the same maximum over
``0 <= y <= M``. Both are convex and nondecreasing in |x| (resp. x), so g is a convex function of the
visitation nu_pi, which ``ground_truth`` minimises over the flow polytope. Plain GAIL (Eq. 2) is the same
problem with the multiplier fixed at zero (``with_multiplier=False``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from safeil.tabular.cmdp import (
    FiniteCMDP,
    check_policy,
    evaluate_policy,
    state_action_visitation,
    state_visitation,
)


@dataclass(frozen=True)
class LinearDiscriminator:
    """r_alpha(s, a) = <features[s, a], alpha> with alpha in the box Lambda = [-alpha_bound, alpha_bound]^q.

    Attributes:
        features: ``[S, A, q]`` feature map phi.
        alpha_bound: half-width of the box Lambda, > 0 (finite, so Lambda is bounded; section 3).
    """

    features: np.ndarray
    alpha_bound: float

    def __post_init__(self) -> None:
        if self.features.ndim != 3 or self.features.shape[2] < 1:
            raise ValueError(f"features must have shape [S, A, q] with q >= 1, got {self.features.shape}")
        if not np.all(np.isfinite(self.features)):
            raise ValueError("features must be finite")
        if not (np.isfinite(self.alpha_bound) and self.alpha_bound > 0):
            raise ValueError(f"alpha_bound must be finite and > 0, got {self.alpha_bound}")

    @property
    def num_parameters(self) -> int:
        """Dimension q of alpha."""
        return int(self.features.shape[2])

    def reward(self, alpha: np.ndarray) -> np.ndarray:
        """r_alpha as an ``[S, A]`` array."""
        return self.features @ alpha


def tabular_features(num_states: int, num_actions: int) -> np.ndarray:
    """One-hot features ``[S, A, S * A]``, which make r_alpha an arbitrary table (the tabular class)."""
    return np.eye(num_states * num_actions).reshape(num_states, num_actions, num_states * num_actions)


@dataclass(frozen=True)
class QuadraticRegulariser:
    """psi(alpha, lambda) = alpha_weight / 2 ||alpha||^2 + lambda_weight / 2 lambda^2 (Assumptions 4, 5).

    Attributes:
        alpha_weight: curvature in alpha, > 0.
        lambda_weight: curvature in lambda, > 0. By Remark 1 the limit policy satisfies
            J_C(pi*) - d0 <= lambda_weight * lambda*, so a small weight gives a small violation.
    """

    alpha_weight: float
    lambda_weight: float

    def __post_init__(self) -> None:
        for name, value in (("alpha_weight", self.alpha_weight), ("lambda_weight", self.lambda_weight)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")

    def value(self, alpha: np.ndarray, multiplier: float) -> float:
        """psi(alpha, lambda)."""
        return float(0.5 * self.alpha_weight * alpha @ alpha + 0.5 * self.lambda_weight * multiplier**2)


@dataclass(frozen=True)
class ImitationProblem:
    """One LGAIL (or GAIL) problem: min over theta of max over (alpha, lambda) of F (Eq. 4).

    Attributes:
        cmdp: the finite CMDP.
        expert_policy: ``[S, A]`` pi_E.
        cost_limit: d0 >= 0.
        discriminator: the reward class r_alpha and its box Lambda.
        regulariser: psi.
        lambda_max: upper bound of the multiplier, > 0 (section 4.2.1; bounds C_Q in Lemma 8).
        with_multiplier: False gives plain GAIL (Eq. 2): lambda is fixed at 0.
    """

    cmdp: FiniteCMDP
    expert_policy: np.ndarray
    cost_limit: float
    discriminator: LinearDiscriminator
    regulariser: QuadraticRegulariser
    lambda_max: float
    with_multiplier: bool = True

    def __post_init__(self) -> None:
        check_policy(self.cmdp, self.expert_policy)
        if not (np.isfinite(self.cost_limit) and self.cost_limit >= 0):
            raise ValueError(f"cost_limit must be finite and >= 0, got {self.cost_limit}")
        expected_shape = (self.cmdp.num_states, self.cmdp.num_actions)
        if self.discriminator.features.shape[:2] != expected_shape:
            raise ValueError(
                f"discriminator features must start with shape {expected_shape}, "
                f"got {self.discriminator.features.shape}"
            )
        if not (np.isfinite(self.lambda_max) and self.lambda_max > 0):
            raise ValueError(f"lambda_max must be finite and > 0, got {self.lambda_max}")

    @cached_property
    def expert_visitation(self) -> np.ndarray:
        """nu_{pi_E}, ``[S, A]`` (computed once)."""
        return state_action_visitation(self.cmdp, self.expert_policy)


@dataclass(frozen=True)
class AdversaryGradient:
    """grad of F with respect to alpha-tilde = (alpha, lambda) (Lemma 1).

    Attributes:
        alpha: ``[q]`` dF/dalpha.
        multiplier: dF/dlambda (0 for plain GAIL).
    """

    alpha: np.ndarray
    multiplier: float


@dataclass(frozen=True)
class MarginalMaximum:
    """g(theta) = max over (alpha, lambda) in Lambda x [0, lambda_max] of F, and its maximiser.

    Attributes:
        value: g(theta).
        alpha: ``[q]`` the maximising alpha.
        multiplier: the maximising lambda.
    """

    value: float
    alpha: np.ndarray
    multiplier: float


def objective(problem: ImitationProblem, policy: np.ndarray, alpha: np.ndarray, multiplier: float) -> float:
    """F(theta, alpha, lambda) of Eq. 4 for ``policy`` = pi_theta ``[S, A]``."""
    return objective_from_visitation(problem, state_action_visitation(problem.cmdp, policy), alpha, multiplier)


def objective_from_visitation(
    problem: ImitationProblem, visitation: np.ndarray, alpha: np.ndarray, multiplier: float
) -> float:
    """F of Eq. 4 written with nu_pi ``[S, A]``: V(pi, r) = <nu_pi, r> / (1 - gamma) (appendix A.1)."""
    cmdp = problem.cmdp
    scale = 1.0 / (1.0 - cmdp.discount)
    reward = problem.discriminator.reward(alpha)
    imitation = scale * float(np.sum((problem.expert_visitation - visitation) * reward))
    constraint = multiplier * (scale * float(np.sum(visitation * cmdp.cost)) - problem.cost_limit)
    return imitation + constraint - problem.regulariser.value(alpha, multiplier)


def adversary_gradient(
    problem: ImitationProblem, visitation: np.ndarray, alpha: np.ndarray, multiplier: float
) -> AdversaryGradient:
    """Exact grad_{alpha, lambda} F of Lemma 1 at a policy with visitation ``visitation`` ``[S, A]``.

    dF/dalpha_i = sum_{s,a} (nu_E - nu_pi)(s, a) phi_i(s, a) / (1 - gamma) - dpsi/dalpha_i and
    dF/dlambda = J_C(pi) - d0 - dpsi/dlambda, with J_C(pi) = <nu_pi, c> / (1 - gamma).
    """
    return _adversary_gradient_from_visitations(problem, problem.expert_visitation, visitation, alpha, multiplier)


def sampled_adversary_gradient(
    problem: ImitationProblem,
    visitation: np.ndarray,
    alpha: np.ndarray,
    multiplier: float,
    num_samples: int,
    rng: np.random.Generator,
) -> AdversaryGradient:
    """Unbiased estimate of grad_{alpha, lambda} F from sampled state-action pairs (Assumption 8).

    ``visitation`` ``[S, A]`` is nu_pi of the current policy. Draws ``num_samples`` pairs from nu_{pi_E}
    and ``num_samples`` from nu_pi (line 4 of Algorithm 1; we
    sample the visitation exactly rather than from a restarted chain, Assumption 7's idealised case) and
    plugs their empirical distributions into Lemma 1. The estimate is linear in them, hence unbiased.
    """
    if num_samples < 1:
        raise ValueError(f"num_samples must be >= 1, got {num_samples}")
    shape = (problem.cmdp.num_states, problem.cmdp.num_actions)
    expert_counts = rng.multinomial(num_samples, _as_probabilities(problem.expert_visitation))
    policy_counts = rng.multinomial(num_samples, _as_probabilities(visitation))
    expert_empirical = expert_counts.reshape(shape) / num_samples
    policy_empirical = policy_counts.reshape(shape) / num_samples
    return _adversary_gradient_from_visitations(problem, expert_empirical, policy_empirical, alpha, multiplier)


def policy_gradient(problem: ImitationProblem, policy: np.ndarray, alpha: np.ndarray, multiplier: float) -> np.ndarray:
    """grad_theta F of Lemma 1 for the direct parameterisation; shape ``[S, A]``.

    dF/dtheta_{s,a} = d_pi(s) (-Q_{r_alpha}(s, a) + lambda Q_c(s, a)) / (1 - gamma).
    """
    cmdp = problem.cmdp
    visitation = state_visitation(cmdp, policy)
    reward_values = evaluate_policy(cmdp, policy, problem.discriminator.reward(alpha)).action_values
    cost_values = evaluate_policy(cmdp, policy, cmdp.cost).action_values
    return visitation[:, None] * (-reward_values + multiplier * cost_values) / (1.0 - cmdp.discount)


def marginal_maximum(problem: ImitationProblem, policy: np.ndarray) -> MarginalMaximum:
    """g(theta) and its maximiser in closed form (see the module docstring)."""
    return marginal_maximum_from_visitation(problem, state_action_visitation(problem.cmdp, policy))


def marginal_maximum_from_visitation(problem: ImitationProblem, visitation: np.ndarray) -> MarginalMaximum:
    """g as a function of the policy's visitation nu ``[S, A]`` (convex in nu)."""
    cmdp, discriminator, regulariser = problem.cmdp, problem.discriminator, problem.regulariser
    scale = 1.0 / (1.0 - cmdp.discount)
    linear = scale * np.einsum("saq,sa->q", discriminator.features, problem.expert_visitation - visitation)
    alpha, alpha_value = _box_quadratic_maximum(
        linear, regulariser.alpha_weight, -discriminator.alpha_bound, discriminator.alpha_bound
    )
    multiplier, multiplier_value = 0.0, 0.0
    if problem.with_multiplier:
        violation = scale * float(np.sum(visitation * cmdp.cost)) - problem.cost_limit
        best, value = _box_quadratic_maximum(np.array([violation]), regulariser.lambda_weight, 0.0, problem.lambda_max)
        multiplier, multiplier_value = float(best[0]), value
    return MarginalMaximum(value=alpha_value + multiplier_value, alpha=alpha, multiplier=multiplier)


def marginal_maximum_visitation_gradient(problem: ImitationProblem, visitation: np.ndarray) -> np.ndarray:
    """d g / d nu ``[S, A]`` (Danskin: the partial derivative of F in nu at the maximiser)."""
    cmdp = problem.cmdp
    maximum = marginal_maximum_from_visitation(problem, visitation)
    scale = 1.0 / (1.0 - cmdp.discount)
    return scale * (-problem.discriminator.reward(maximum.alpha) + maximum.multiplier * cmdp.cost)


def _box_quadratic_maximum(linear: np.ndarray, weight: float, lower: float, upper: float) -> tuple[np.ndarray, float]:
    """argmax and max of sum_i (linear_i y_i - weight / 2 y_i^2) over y in [lower, upper]^n."""
    best = np.clip(linear / weight, lower, upper)
    return best, float(np.sum(linear * best - 0.5 * weight * best**2))


def _adversary_gradient_from_visitations(
    problem: ImitationProblem,
    expert_visitation: np.ndarray,
    visitation: np.ndarray,
    alpha: np.ndarray,
    multiplier: float,
) -> AdversaryGradient:
    scale = 1.0 / (1.0 - problem.cmdp.discount)
    flat_features = problem.discriminator.features.reshape(-1, problem.discriminator.num_parameters)
    feature_gap = scale * ((expert_visitation - visitation).reshape(-1) @ flat_features)
    cost = scale * float(np.sum(visitation * problem.cmdp.cost))
    return adversary_gradient_from_moments(problem, feature_gap, cost, alpha, multiplier)


def adversary_gradient_from_moments(
    problem: ImitationProblem, feature_gap: np.ndarray, cost: float, alpha: np.ndarray, multiplier: float
) -> AdversaryGradient:
    """Lemma 1 written with the two moments of the policy that it depends on.

    Args:
        problem: the imitation problem.
        feature_gap: ``[q]`` (an estimate of) sum_{s,a} (nu_E - nu_pi)(s, a) phi(s, a) / (1 - gamma).
        cost: (an estimate of) J_C(pi).
        alpha: ``[q]``.
        multiplier: lambda.

    Returns:
        grad_{alpha, lambda} F; the multiplier part is 0 for plain GAIL.
    """
    regulariser = problem.regulariser
    alpha_gradient = feature_gap - regulariser.alpha_weight * alpha
    multiplier_gradient = 0.0
    if problem.with_multiplier:
        multiplier_gradient = cost - problem.cost_limit - regulariser.lambda_weight * multiplier
    return AdversaryGradient(alpha=alpha_gradient, multiplier=multiplier_gradient)


def _as_probabilities(visitation: np.ndarray) -> np.ndarray:
    flat = np.clip(visitation.reshape(-1), 0.0, None)
    return flat / flat.sum()
