"""Algorithm 1 pieces against hand-computed values, and LGAIL / GAIL on the hazard gridworld."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from safeil.tabular.algorithm import (
    AdamState,
    LgailConfig,
    LgailHistory,
    adam_step,
    mirror_descent_step,
    run_lgail,
)
from safeil.tabular.ground_truth import GroundTruth, solve_ground_truth
from safeil.tabular.objective import ImitationProblem
from safeil.tabular.study import StudyConfig, build_problem

# A fixed budget for the gridworld tests: T = 1024 policy steps, K = 16 Adam steps each.
BUDGET = {"num_iterations": 1024, "inner_steps": 16}
GAP_EPSILON = 0.1  # about 3% of g(theta*) = 3.46
COST_EPSILON = 0.005  # on top of Remark 1's lambda_weight * lambda* = 0.016


def test_mirror_descent_step_solves_eq5() -> None:
    rng = np.random.default_rng(0)
    policy = rng.dirichlet(np.ones(4), size=2)
    values = rng.normal(size=(2, 4))
    step_size = 0.7
    closed_form = mirror_descent_step(policy, values, step_size)
    for state in range(2):
        # Eq. 5 with the KL Bregman distance, minimised numerically over the simplex.
        def eq5(pi: np.ndarray, state: int = state) -> float:
            pi = np.clip(pi, 1e-12, None)
            return float(-values[state] @ (pi - policy[state]) + np.sum(pi * np.log(pi / policy[state])) / step_size)

        result = minimize(
            eq5,
            policy[state],
            method="SLSQP",
            bounds=[(0, 1)] * 4,
            constraints=[{"type": "eq", "fun": lambda pi: pi.sum() - 1}],
            options={"ftol": 1e-14},
        )
        np.testing.assert_allclose(closed_form[state], result.x, atol=1e-5)


def test_adam_step_by_hand() -> None:
    state = AdamState(np.array([0.0, 1.0]), np.zeros(2), np.full(2, 0.01))
    gradient = np.array([2.0, -1.0])  # grad F; h = -grad F = [-2, 1]
    new = adam_step(
        state,
        gradient,
        step=0.1,
        momentum=0.5,
        second_moment_decay=0.75,
        lower=np.array([-9.0, 0.0]),
        upper=np.array([9.0, 9.0]),
    )
    # v = 0.75 * 0.01 + 0.25 * h^2 = [1.0075, 0.2575]; m = 0.5 * h = [-1, 0.5].
    np.testing.assert_allclose(new.second_moment, [1.0075, 0.2575])
    np.testing.assert_allclose(new.first_moment, [-1.0, 0.5])
    np.testing.assert_allclose(new.parameters, [0.1 / np.sqrt(1.0075), 1.0 - 0.05 / np.sqrt(0.2575)])
    # Projection onto the box: a huge step is clipped to the bound.
    clipped = adam_step(
        state,
        gradient,
        step=100.0,
        momentum=0.5,
        second_moment_decay=0.75,
        lower=np.array([-9.0, 0.0]),
        upper=np.array([9.0, 9.0]),
    )
    np.testing.assert_allclose(clipped.parameters, [9.0, 0.0])


def test_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="inner_steps must be >= 1, got 0"):
        LgailConfig(inner_steps=0)
    with pytest.raises(ValueError, match="adam_second_moment_rate"):
        LgailConfig(adam_momentum=0.9, adam_second_moment_rate=0.5)
    with pytest.raises(ValueError, match="gradient_mode"):
        LgailConfig(gradient_mode="noisy")  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def gridworld() -> tuple[ImitationProblem, GroundTruth]:
    problem = build_problem(StudyConfig())
    return problem, solve_ground_truth(problem)


@pytest.fixture(scope="module")
def lgail_exact(gridworld: tuple[ImitationProblem, GroundTruth]) -> LgailHistory:
    return run_lgail(gridworld[0], LgailConfig(**BUDGET))


def test_lgail_reaches_g_star_and_the_cost_limit(
    gridworld: tuple[ImitationProblem, GroundTruth], lgail_exact: LgailHistory
) -> None:
    problem, truth = gridworld
    assert truth.certified_gap < 1e-6
    final_gap = lgail_exact.marginal_values[-1] - truth.value
    assert 0.0 <= final_gap <= GAP_EPSILON
    remark1 = problem.regulariser.lambda_weight * truth.multiplier
    assert truth.cost - problem.cost_limit == pytest.approx(remark1, abs=1e-5)
    assert lgail_exact.costs[-1] <= problem.cost_limit + remark1 + COST_EPSILON
    assert lgail_exact.costs[0] > problem.cost_limit + 0.3  # it started unsafe


def test_lgail_sampled_mode_is_safe_within_budget(gridworld: tuple[ImitationProblem, GroundTruth]) -> None:
    problem, truth = gridworld
    history = run_lgail(problem, LgailConfig(gradient_mode="sampled", samples_per_step=32, seed=1, **BUDGET))
    assert history.marginal_values[-1] - truth.value <= 3 * GAP_EPSILON
    assert history.costs[-1] <= problem.cost_limit + 0.04


def test_gail_stays_unsafe(gridworld: tuple[ImitationProblem, GroundTruth]) -> None:
    problem, _ = gridworld
    gail = ImitationProblem(
        problem.cmdp,
        problem.expert_policy,
        problem.cost_limit,
        problem.discriminator,
        problem.regulariser,
        problem.lambda_max,
        with_multiplier=False,
    )
    history = run_lgail(gail, LgailConfig(**BUDGET))
    assert np.all(history.multipliers == 0.0)
    assert np.min(history.costs) > problem.cost_limit + 0.5


def test_average_gap_shrinks_at_least_like_inverse_sqrt_t(
    gridworld: tuple[ImitationProblem, GroundTruth],
) -> None:
    problem, truth = gridworld
    gaps = [
        np.mean(run_lgail(problem, LgailConfig(num_iterations=T, inner_steps=16)).marginal_values) - truth.value
        for T in (64, 256)
    ]
    assert gaps[1] / gaps[0] <= (256 / 64) ** -0.5


def test_runs_are_deterministic_given_the_seed(gridworld: tuple[ImitationProblem, GroundTruth]) -> None:
    problem, _ = gridworld
    config = LgailConfig(num_iterations=20, inner_steps=3, gradient_mode="sampled", seed=5)
    first, second = run_lgail(problem, config), run_lgail(problem, config)
    np.testing.assert_array_equal(first.final_policy, second.final_policy)
    np.testing.assert_array_equal(first.multipliers, second.multipliers)
