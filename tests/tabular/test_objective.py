"""Lemma 1's gradients against finite differences, and the closed-form inner maximum g(theta)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from safeil.tabular.cmdp import FiniteCMDP, state_action_visitation
from safeil.tabular.instances import random_cmdp, random_policy
from safeil.tabular.objective import (
    ImitationProblem,
    LinearDiscriminator,
    QuadraticRegulariser,
    adversary_gradient,
    marginal_maximum,
    marginal_maximum_from_visitation,
    marginal_maximum_visitation_gradient,
    objective,
    policy_gradient,
    sampled_adversary_gradient,
    tabular_features,
)

STATES, ACTIONS, FEATURES = 5, 3, 4


def make_problem(seed: int, tabular: bool = False, with_multiplier: bool = True) -> ImitationProblem:
    rng = np.random.default_rng(seed)
    cmdp = random_cmdp(STATES, ACTIONS, 0.8, rng)
    features = tabular_features(STATES, ACTIONS) if tabular else rng.normal(size=(STATES, ACTIONS, FEATURES))
    return ImitationProblem(
        cmdp=cmdp,
        expert_policy=random_policy(STATES, ACTIONS, rng),
        cost_limit=0.5,
        discriminator=LinearDiscriminator(features, alpha_bound=5.0),
        regulariser=QuadraticRegulariser(alpha_weight=0.7, lambda_weight=0.3),
        lambda_max=4.0,
        with_multiplier=with_multiplier,
    )


def unnormalised_objective(problem: ImitationProblem, theta: np.ndarray, alpha: np.ndarray, lam: float) -> float:
    """F evaluated with an arbitrary (not row-normalised) theta, by direct linear solves."""
    cmdp: FiniteCMDP = problem.cmdp
    kernel = np.einsum("sa,sat->st", theta, cmdp.transitions)
    system = np.eye(cmdp.num_states) - cmdp.discount * kernel
    reward = problem.discriminator.reward(alpha)

    def value(signal: np.ndarray) -> float:
        return float(cmdp.initial_distribution @ np.linalg.solve(system, np.sum(theta * signal, axis=1)))

    expert = float(np.sum(problem.expert_visitation * reward)) / (1 - cmdp.discount)
    return (
        expert - value(reward) + lam * (value(cmdp.cost) - problem.cost_limit) - problem.regulariser.value(alpha, lam)
    )


@pytest.mark.parametrize("seed", [0, 1])
def test_lemma1_adversary_gradient_matches_finite_differences(seed: int) -> None:
    problem = make_problem(seed)
    rng = np.random.default_rng(100 + seed)
    policy = random_policy(STATES, ACTIONS, rng)
    alpha, lam = rng.normal(size=FEATURES), 1.3
    gradient = adversary_gradient(problem, state_action_visitation(problem.cmdp, policy), alpha, lam)
    step = 1e-6
    numeric = np.array(
        [
            (objective(problem, policy, alpha + step * e, lam) - objective(problem, policy, alpha - step * e, lam))
            / (2 * step)
            for e in np.eye(FEATURES)
        ]
    )
    np.testing.assert_allclose(gradient.alpha, numeric, rtol=1e-6, atol=1e-7)
    numeric_lam = (objective(problem, policy, alpha, lam + step) - objective(problem, policy, alpha, lam - step)) / (
        2 * step
    )
    assert gradient.multiplier == pytest.approx(numeric_lam, rel=1e-6, abs=1e-7)


def test_lemma1_policy_gradient_matches_finite_differences() -> None:
    problem = make_problem(2)
    rng = np.random.default_rng(7)
    policy = random_policy(STATES, ACTIONS, rng)
    alpha, lam = rng.normal(size=FEATURES), 0.8
    gradient = policy_gradient(problem, policy, alpha, lam)
    step = 1e-6
    numeric = np.zeros_like(policy)
    for s in range(STATES):
        for a in range(ACTIONS):
            bump = np.zeros_like(policy)
            bump[s, a] = step
            numeric[s, a] = (
                unnormalised_objective(problem, policy + bump, alpha, lam)
                - unnormalised_objective(problem, policy - bump, alpha, lam)
            ) / (2 * step)
    np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-7)


def test_sampled_gradient_is_unbiased() -> None:
    problem = make_problem(3)
    rng = np.random.default_rng(8)
    policy = random_policy(STATES, ACTIONS, rng)
    visitation = state_action_visitation(problem.cmdp, policy)
    alpha, lam = rng.normal(size=FEATURES), 0.5
    exact = adversary_gradient(problem, visitation, alpha, lam)
    draws = [sampled_adversary_gradient(problem, visitation, alpha, lam, 8, rng) for _ in range(20000)]
    alpha_draws = np.array([draw.alpha for draw in draws])
    lam_draws = np.array([draw.multiplier for draw in draws])
    # Five standard errors of the mean: fails if the estimate is biased by more than that.
    np.testing.assert_array_less(np.abs(alpha_draws.mean(0) - exact.alpha), 5 * alpha_draws.std(0) / np.sqrt(20000))
    assert abs(lam_draws.mean() - exact.multiplier) < 5 * lam_draws.std() / np.sqrt(20000)
    assert alpha_draws.std(0).min() > 0  # the estimate really is noisy


@pytest.mark.parametrize("tabular", [True, False])
def test_closed_form_inner_maximum_matches_numerical_maximisation(tabular: bool) -> None:
    problem = make_problem(4, tabular=tabular)
    rng = np.random.default_rng(9)
    policy = random_policy(STATES, ACTIONS, rng)
    maximum = marginal_maximum(problem, policy)
    size = problem.discriminator.num_parameters
    bounds = [(-5.0, 5.0)] * size + [(0.0, 4.0)]
    result = minimize(
        lambda x: -objective(problem, policy, x[:-1], float(x[-1])),
        np.zeros(size + 1),
        method="L-BFGS-B",
        bounds=bounds,
        options={"ftol": 1e-15, "gtol": 1e-12},
    )
    assert maximum.value == pytest.approx(-result.fun, rel=1e-7, abs=1e-9)
    assert objective(problem, policy, maximum.alpha, maximum.multiplier) == pytest.approx(maximum.value)
    assert maximum.value >= -result.fun - 1e-12


def test_inner_maximum_clips_at_the_bounds() -> None:
    # A tiny box forces alpha to its bound and a tiny lambda_max forces lambda to it.
    problem = make_problem(5, tabular=True)
    tight = ImitationProblem(
        problem.cmdp,
        problem.expert_policy,
        0.0,
        LinearDiscriminator(problem.discriminator.features, alpha_bound=1e-3),
        problem.regulariser,
        lambda_max=1e-3,
    )
    maximum = marginal_maximum(tight, np.full((STATES, ACTIONS), 1 / ACTIONS))
    assert np.max(np.abs(maximum.alpha)) == pytest.approx(1e-3)
    assert maximum.multiplier == pytest.approx(1e-3)


def test_gail_has_no_multiplier() -> None:
    problem = make_problem(6, with_multiplier=False)
    policy = np.full((STATES, ACTIONS), 1 / ACTIONS)
    assert marginal_maximum(problem, policy).multiplier == 0.0
    assert (
        adversary_gradient(problem, state_action_visitation(problem.cmdp, policy), np.zeros(FEATURES), 0.0).multiplier
        == 0.0
    )


def test_visitation_gradient_of_g_matches_finite_differences() -> None:
    problem = make_problem(7)
    rng = np.random.default_rng(10)
    visitation = state_action_visitation(problem.cmdp, random_policy(STATES, ACTIONS, rng))
    gradient = marginal_maximum_visitation_gradient(problem, visitation)
    direction = rng.normal(size=visitation.shape)
    step = 1e-6
    numeric = (
        marginal_maximum_from_visitation(problem, visitation + step * direction).value
        - marginal_maximum_from_visitation(problem, visitation - step * direction).value
    ) / (2 * step)
    assert np.sum(gradient * direction) == pytest.approx(numeric, rel=1e-5)


def test_invalid_configs_name_the_bad_value() -> None:
    with pytest.raises(ValueError, match="alpha_weight must be finite and > 0, got -1"):
        QuadraticRegulariser(-1.0, 1.0)
    with pytest.raises(ValueError, match="alpha_bound"):
        LinearDiscriminator(np.ones((2, 2, 1)), 0.0)
