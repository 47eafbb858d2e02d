"""Ground truth g(theta*) = min over policies of max over (alpha, lambda) of F, by a convex program.

For the linear reward class with the quadratic regulariser, g is a convex function of the policy's
visitation nu (``objective`` module docstring), and the visitations of all policies form the flow
polytope ``{nu >= 0 : sum_a nu(s', a) - gamma sum_{s,a} T(s'|s,a) nu(s,a) = (1 - gamma) zeta(s')}``.
So

    g(theta*) = min_{nu in polytope} g(nu)    (and pi*(a|s) = nu*(s, a) / sum_a nu*(s, a)),

a smooth convex program that we solve with SciPy's SLSQP, using the Danskin gradient of g. With
``hard_cost_constraint=True`` the linear constraint ``<nu, c> / (1 - gamma) <= d0`` is added; this is the
constrained GAIL problem of Eq. 3 (reported for reference; Theorem 1 is about min g).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import LinearConstraint, minimize

from safeil.tabular.cmdp import (
    FiniteCMDP,
    evaluate_policy,
    expected_cost,
    occupancy_constraints,
    policy_from_visitation,
    state_action_visitation,
)
from safeil.tabular.objective import (
    ImitationProblem,
    marginal_maximum_from_visitation,
    marginal_maximum_visitation_gradient,
)


@dataclass(frozen=True)
class GroundTruth:
    """The minimiser theta* of g and what it attains.

    Attributes:
        value: g(theta*), evaluated exactly at the recovered policy.
        certified_gap: the Frank-Wolfe duality gap at the recovered policy, an upper bound on
            ``value - min g`` (infinite with the hard cost constraint, where it does not apply).
        policy: ``[S, A]`` pi_{theta*}.
        visitation: ``[S, A]`` nu_{pi_{theta*}}.
        alpha: ``[q]`` the maximising alpha at theta*.
        multiplier: the maximising lambda at theta* (0 for GAIL).
        cost: J_C(pi_{theta*}).
    """

    value: float
    certified_gap: float
    policy: np.ndarray
    visitation: np.ndarray
    alpha: np.ndarray
    multiplier: float
    cost: float


def solve_ground_truth(
    problem: ImitationProblem, hard_cost_constraint: bool = False, tolerance: float = 1e-15
) -> GroundTruth:
    """Minimise g over the visitation polytope (see the module docstring).

    Args:
        problem: the imitation problem.
        hard_cost_constraint: also impose J_C <= d0 (the constrained problem of Eq. 3).
        tolerance: SLSQP's ``ftol``.

    Returns:
        The ground truth at the optimum.
    """
    cmdp = problem.cmdp
    shape = (cmdp.num_states, cmdp.num_actions)
    matrix, rhs = occupancy_constraints(cmdp)
    constraints = [LinearConstraint(matrix, rhs, rhs)]
    if hard_cost_constraint:
        cost_row = cmdp.cost.reshape(1, -1) / (1.0 - cmdp.discount)
        constraints.append(LinearConstraint(cost_row, -np.inf, problem.cost_limit))

    # The expert's visitation is feasible for the flow constraints and a good starting point. SLSQP's
    # stopping rule is relative to the objective's scale, which is proportional to 1 / regulariser weight;
    # normalising by the starting value makes the solution equally accurate at every scale.
    start = problem.expert_visitation.reshape(-1)
    start_value = marginal_maximum_from_visitation(problem, problem.expert_visitation).value
    scale = 1.0 / max(start_value, 1e-12)

    def value(flat: np.ndarray) -> float:
        return scale * marginal_maximum_from_visitation(problem, flat.reshape(shape)).value

    def gradient(flat: np.ndarray) -> np.ndarray:
        return scale * marginal_maximum_visitation_gradient(problem, flat.reshape(shape)).reshape(-1)

    result = minimize(
        value,
        start,
        jac=gradient,
        method="SLSQP",
        bounds=[(0.0, 1.0)] * start.size,
        constraints=constraints,
        options={"ftol": tolerance, "maxiter": 2000},
    )
    policy = policy_from_visitation(result.x.reshape(shape))
    visitation = state_action_visitation(cmdp, policy)
    maximum = marginal_maximum_from_visitation(problem, visitation)
    certificate = np.inf if hard_cost_constraint else frank_wolfe_gap(problem, policy)
    return GroundTruth(
        value=maximum.value,
        certified_gap=certificate,
        policy=policy,
        visitation=visitation,
        alpha=maximum.alpha,
        multiplier=maximum.multiplier,
        cost=expected_cost(cmdp, policy),
    )


def frank_wolfe_gap(problem: ImitationProblem, policy: np.ndarray) -> float:
    """Certified bound ``g(pi) - min g <= <grad g(nu_pi), nu_pi - nu'>`` maximised over visitations nu'.

    g is convex in nu, so its linearisation at nu_pi lower-bounds it; minimising the linearisation over the
    visitation polytope is a planning problem with per-step signal grad g, solved exactly by policy
    iteration.
    """
    cmdp = problem.cmdp
    visitation = state_action_visitation(cmdp, policy)
    gradient = marginal_maximum_visitation_gradient(problem, visitation)
    best_policy = minimising_policy(cmdp, gradient)
    best_values = evaluate_policy(cmdp, best_policy, gradient).state_values
    linear_minimum = (1.0 - cmdp.discount) * float(cmdp.initial_distribution @ best_values)
    return max(float(np.sum(gradient * visitation)) - linear_minimum, 0.0)


def minimising_policy(cmdp: FiniteCMDP, signal: np.ndarray, max_iterations: int = 1000) -> np.ndarray:
    """A deterministic policy minimising V(pi, signal), by exact policy iteration; shape ``[S, A]``."""
    actions = np.zeros(cmdp.num_states, dtype=np.int64)
    identity = np.eye(cmdp.num_actions)
    for _ in range(max_iterations):
        policy = identity[actions]
        values = evaluate_policy(cmdp, policy, signal).action_values
        current = values[np.arange(cmdp.num_states), actions]
        # Switch only on a strict improvement so that policy iteration terminates.
        improved = values.min(axis=1) < current - 1e-12 * (1.0 + np.abs(current))
        if not np.any(improved):
            return policy
        actions = np.where(improved, values.argmin(axis=1), actions)
    raise RuntimeError(f"policy iteration did not converge in {max_iterations} iterations")
