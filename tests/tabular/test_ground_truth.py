"""The convex program for g(theta*) against brute force, its certificate, and its invariances."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from safeil.tabular.cmdp import expected_cost
from safeil.tabular.ground_truth import frank_wolfe_gap, solve_ground_truth
from safeil.tabular.instances import random_cmdp, random_policy
from safeil.tabular.objective import (
    ImitationProblem,
    LinearDiscriminator,
    QuadraticRegulariser,
    marginal_maximum,
    tabular_features,
)


def tiny_problem() -> ImitationProblem:
    rng = np.random.default_rng(11)
    cmdp = random_cmdp(2, 2, 0.8, rng)
    cmdp = replace(cmdp, cost=np.array([[1.0, 0.0], [0.0, 0.0]]))
    expert = np.array([[0.9, 0.1], [0.3, 0.7]])
    # d0 below the expert's cost, so the multiplier term is active at the optimum.
    cost_limit = 0.5 * expected_cost(cmdp, expert)
    return ImitationProblem(
        cmdp,
        expert,
        cost_limit,
        LinearDiscriminator(tabular_features(2, 2), alpha_bound=100.0),
        QuadraticRegulariser(alpha_weight=1.0, lambda_weight=0.5),
        lambda_max=100.0,
    )


def brute_force_minimum(
    problem: ImitationProblem, center: tuple[float, float], width: float
) -> tuple[float, tuple[float, float]]:
    """min of g over a 101 x 101 grid of two-state, two-action policies around ``center``."""
    best_value, best_point = np.inf, center
    grid = [np.clip(np.linspace(c - width, c + width, 101), 0.0, 1.0) for c in center]
    for first, second in itertools.product(*grid):
        policy = np.array([[first, 1 - first], [second, 1 - second]])
        value = marginal_maximum(problem, policy).value
        if value < best_value:
            best_value, best_point = value, (float(first), float(second))
    return best_value, best_point


def test_convex_program_matches_brute_force_on_a_tiny_instance() -> None:
    problem = tiny_problem()
    truth = solve_ground_truth(problem)
    coarse_value, coarse_point = brute_force_minimum(problem, (0.5, 0.5), 0.5)
    fine_value, _ = brute_force_minimum(problem, coarse_point, 0.01)
    # The brute force searches a subset of policies, so it can only be above the true minimum...
    assert truth.value <= fine_value + 1e-10
    # ...and a 2e-4 grid lands within a tiny distance of it.
    assert fine_value - truth.value < 1e-6
    assert truth.certified_gap < 1e-7
    assert truth.multiplier > 0.0  # the constraint is really active


def test_ground_truth_on_random_instances_beats_random_policies() -> None:
    rng = np.random.default_rng(12)
    cmdp = random_cmdp(6, 3, 0.9, rng)
    problem = ImitationProblem(
        cmdp,
        random_policy(6, 3, rng),
        0.5,
        LinearDiscriminator(rng.normal(size=(6, 3, 4)), alpha_bound=10.0),
        QuadraticRegulariser(0.5, 0.1),
        lambda_max=20.0,
    )
    truth = solve_ground_truth(problem)
    assert truth.certified_gap < 1e-6
    for _ in range(200):
        assert marginal_maximum(problem, random_policy(6, 3, rng)).value >= truth.value - 1e-9


def test_scaling_the_regulariser_scales_g_star() -> None:
    # g is homogeneous: psi -> s psi (with wide bounds) gives g -> g / s and the same theta*.
    problem = tiny_problem()
    scaled = replace(problem, regulariser=QuadraticRegulariser(0.1, 0.05))
    assert solve_ground_truth(scaled).value == pytest.approx(solve_ground_truth(problem).value / 0.1, rel=1e-7)


def test_frank_wolfe_certificate_detects_a_suboptimal_policy() -> None:
    problem = tiny_problem()
    truth = solve_ground_truth(problem)
    policy = np.full((2, 2), 0.5)
    gap = frank_wolfe_gap(problem, policy)
    assert gap >= marginal_maximum(problem, policy).value - truth.value - 1e-12
    assert gap > 1e-3


def test_hard_constraint_solution_is_feasible_and_costs_more() -> None:
    problem = tiny_problem()
    soft, hard = solve_ground_truth(problem), solve_ground_truth(problem, hard_cost_constraint=True)
    assert hard.cost <= problem.cost_limit + 1e-8
    # Remark 1: the soft optimum violates d0 by exactly lambda_weight * lambda*.
    assert soft.cost - problem.cost_limit == pytest.approx(
        problem.regulariser.lambda_weight * soft.multiplier, abs=1e-6
    )
    assert hard.value >= soft.value - 1e-10
