"""CPO's dual solution on small quadratic problems, checked against a direct constrained solver."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.optimize import minimize

from safeil.rl.cpo import cpo_direction, solve_cpo_dual

MAX_KL = 0.01


def _problem():
    rng = np.random.default_rng(3)
    m = rng.normal(size=(4, 4))
    h = m @ m.T + np.eye(4)
    g = rng.normal(size=4)
    b = rng.normal(size=4)
    return h, g, b


def _cpo_step(h, g, b, c):
    h_inv_g = np.linalg.solve(h, g)
    h_inv_b = np.linalg.solve(h, b)
    q, r, s = g @ h_inv_g, g @ h_inv_b, b @ h_inv_b
    solution = solve_cpo_dual(q, r, s, c, MAX_KL, float(b @ b))
    x = cpo_direction(solution, torch.from_numpy(h_inv_g), torch.from_numpy(h_inv_b)).numpy()
    return solution, x


def _direct(h, g, b, c):
    """max g^T x  s.t. c + b^T x <= 0, 0.5 x^T H x <= delta, by SLSQP from several starts."""
    constraints = [
        {"type": "ineq", "fun": lambda x: MAX_KL - 0.5 * x @ h @ x},
        {"type": "ineq", "fun": lambda x: -(c + b @ x)},
    ]
    best = None
    for seed in range(5):
        start = np.random.default_rng(seed).normal(size=4) * 1e-3
        result = minimize(lambda x: -g @ x, start, constraints=constraints, method="SLSQP", tol=1e-12)
        if result.success and (best is None or result.fun < best.fun):
            best = result
    assert best is not None
    return best.x


def _ratio_for_c(h, b, fraction):
    """c such that the constraint plane cuts the trust region at ``fraction`` of its reach."""
    s = b @ np.linalg.solve(h, b)
    return fraction * np.sqrt(2 * MAX_KL * s)


def test_feasible_with_inactive_constraint_is_the_trpo_step():
    h, g, b = _problem()
    c = -2.0 * _ratio_for_c(h, b, 1.0)  # the whole trust region satisfies the constraint
    solution, x = _cpo_step(h, g, b, c)
    assert solution.case == 3
    trpo = np.sqrt(2 * MAX_KL / (g @ np.linalg.solve(h, g))) * np.linalg.solve(h, g)
    np.testing.assert_allclose(x, trpo, rtol=1e-6)
    np.testing.assert_allclose(x, _direct(h, g, b, c), atol=1e-4)


@pytest.mark.parametrize("fraction", [-0.9, -0.1, 0.0001, 0.5, 0.9])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_constraint_cutting_the_trust_region_matches_direct_solution(fraction: float, sign: float):
    # Feasible (c < 0, case 2) and infeasible-but-recoverable (c >= 0, case 1) points, with the
    # reward gradient pointing into (sign 1) or away from (sign -1) the constraint.
    h, g, b = _problem()
    g = sign * g
    c = _ratio_for_c(h, b, fraction)
    solution, x = _cpo_step(h, g, b, c)
    assert solution.case == (2 if c < 0 else 1)
    expected = _direct(h, g, b, c)
    np.testing.assert_allclose(g @ x, g @ expected, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(x, expected, atol=2e-4)
    assert 0.5 * x @ h @ x <= MAX_KL * (1 + 1e-6)
    assert c + b @ x <= 1e-6


def test_infeasible_recovery_decreases_cost_as_far_as_the_trust_region_allows():
    h, g, b = _problem()
    c = 2.0 * _ratio_for_c(h, b, 1.0)  # no point of the trust region is feasible
    solution, x = _cpo_step(h, g, b, c)
    assert solution.case == 0
    # The recovery step minimises b^T x on the trust region: x = -sqrt(2 delta / s) H^-1 b.
    constraints = [{"type": "ineq", "fun": lambda y: MAX_KL - 0.5 * y @ h @ y}]
    best = minimize(lambda y: b @ y, np.zeros(4) + 1e-3, constraints=constraints, method="SLSQP", tol=1e-12)
    np.testing.assert_allclose(x, best.x, atol=1e-4)
    assert 0.5 * x @ h @ x == pytest.approx(MAX_KL, rel=1e-6)


def test_vanishing_cost_gradient_when_feasible_is_case_four():
    h, g, _ = _problem()
    solution, x = _cpo_step(h, g, np.zeros(4), -1.0)
    assert solution.case == 4
    assert 0.5 * x @ h @ x == pytest.approx(MAX_KL, rel=1e-6)
