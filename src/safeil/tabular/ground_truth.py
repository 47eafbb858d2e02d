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
        policy: ``[S, A]`` pi_{theta*}.
        visitation: ``[S, A]`` nu_{pi_{theta*}}.
        alpha: ``[q]`` the maximising alpha at theta*.
        multiplier: the maximising lambda at theta* (0 for GAIL).
        cost: J_C(pi_{theta*}).
    """

    value: float
    policy: np.ndarray
    visitation: np.ndarray
    alpha: np.ndarray
    multiplier: float
    cost: float


def solve_ground_truth(
    problem: ImitationProblem, hard_cost_constraint: bool = False, tolerance: float = 1e-14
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

    def value(flat: np.ndarray) -> float:
        return marginal_maximum_from_visitation(problem, flat.reshape(shape)).value

    def gradient(flat: np.ndarray) -> np.ndarray:
        return marginal_maximum_visitation_gradient(problem, flat.reshape(shape)).reshape(-1)

    # The expert's visitation is feasible for the flow constraints and a good starting point.
    start = problem.expert_visitation.reshape(-1)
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
    return GroundTruth(
        value=maximum.value,
        policy=policy,
        visitation=visitation,
        alpha=maximum.alpha,
        multiplier=maximum.multiplier,
        cost=expected_cost(cmdp, policy),
    )
