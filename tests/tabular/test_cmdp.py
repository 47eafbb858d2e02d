"""Exact policy evaluation against hand-computed values, a slow Bellman loop and Lemma 9."""

from __future__ import annotations

import numpy as np
import pytest

from safeil.tabular.cmdp import (
    FiniteCMDP,
    evaluate_policy,
    expected_cost,
    expected_return,
    occupancy_constraints,
    policy_from_visitation,
    state_action_visitation,
    state_visitation,
)
from safeil.tabular.instances import hazard_gridworld, random_cmdp, random_policy


def test_single_state_values_by_hand() -> None:
    # One state, two actions, reward 1 and 3: V = (0.25 * 1 + 0.75 * 3) / (1 - 0.5) = 5.
    cmdp = FiniteCMDP(
        transitions=np.ones((1, 2, 1)),
        reward=np.array([[1.0, 3.0]]),
        cost=np.array([[1.0, 0.0]]),
        initial_distribution=np.ones(1),
        discount=0.5,
    )
    policy = np.array([[0.25, 0.75]])
    values = evaluate_policy(cmdp, policy, cmdp.reward)
    assert values.state_values == pytest.approx([5.0])
    # Q(s, a) = r(s, a) + 0.5 * 5.
    np.testing.assert_allclose(values.action_values, [[3.5, 5.5]])
    assert expected_return(cmdp, policy, cmdp.reward) == pytest.approx(5.0)
    assert expected_cost(cmdp, policy) == pytest.approx(0.25 / 0.5)


def test_evaluation_matches_slow_bellman_iteration() -> None:
    rng = np.random.default_rng(0)
    cmdp = random_cmdp(5, 3, 0.8, rng)
    policy = random_policy(5, 3, rng)
    values = np.zeros(5)
    for _ in range(400):
        values = np.array(
            [
                sum(
                    policy[s, a]
                    * (cmdp.reward[s, a] + 0.8 * sum(cmdp.transitions[s, a, t] * values[t] for t in range(5)))
                    for a in range(3)
                )
                for s in range(5)
            ]
        )
    np.testing.assert_allclose(evaluate_policy(cmdp, policy, cmdp.reward).state_values, values, atol=1e-10)


def test_visitation_is_normalised_and_satisfies_flow_constraints() -> None:
    rng = np.random.default_rng(1)
    cmdp = random_cmdp(6, 3, 0.9, rng)
    policy = random_policy(6, 3, rng)
    visitation = state_action_visitation(cmdp, policy)
    assert visitation.sum() == pytest.approx(1.0)
    matrix, rhs = occupancy_constraints(cmdp)
    np.testing.assert_allclose(matrix @ visitation.reshape(-1), rhs, atol=1e-12)
    # V(pi, r) = zeta . v = <nu, r> / (1 - gamma) (appendix A.1).
    state_values = evaluate_policy(cmdp, policy, cmdp.reward).state_values
    assert expected_return(cmdp, policy, cmdp.reward) == pytest.approx(cmdp.initial_distribution @ state_values)
    np.testing.assert_allclose(policy_from_visitation(visitation), policy, atol=1e-12)


def test_visitation_matches_truncated_rollout_sum() -> None:
    rng = np.random.default_rng(2)
    cmdp = random_cmdp(4, 2, 0.7, rng)
    policy = random_policy(4, 2, rng)
    kernel = np.einsum("sa,sat->st", policy, cmdp.transitions)
    distribution, visitation = cmdp.initial_distribution.copy(), np.zeros(4)
    for step in range(200):
        visitation += (1 - 0.7) * 0.7**step * distribution
        distribution = distribution @ kernel
    np.testing.assert_allclose(state_visitation(cmdp, policy), visitation, atol=1e-12)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_lemma9_performance_difference_identities(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cmdp = random_cmdp(7, 4, 0.85, rng)
    policy, other = random_policy(7, 4, rng), random_policy(7, 4, rng)
    reward = rng.normal(size=(7, 4))
    other_visitation = state_visitation(cmdp, other)
    reward_values = evaluate_policy(cmdp, policy, reward).action_values
    cost_values = evaluate_policy(cmdp, policy, cmdp.cost).action_values
    # Eq. 8: (1 - gamma)(V(pi, r) - V(pi', r)) = sum_s d_pi'(s) <-Q_r^pi(s, .), pi'(.|s) - pi(.|s)>.
    left = (1 - 0.85) * (expected_return(cmdp, policy, reward) - expected_return(cmdp, other, reward))
    right = np.sum(other_visitation[:, None] * -reward_values * (other - policy))
    assert left == pytest.approx(right, abs=1e-12)
    # Eq. 9: (1 - gamma)(J_C(pi') - J_C(pi)) = sum_s d_pi'(s) <Q_c^pi(s, .), pi'(.|s) - pi(.|s)>.
    left = (1 - 0.85) * (expected_cost(cmdp, other) - expected_cost(cmdp, policy))
    right = np.sum(other_visitation[:, None] * cost_values * (other - policy))
    assert left == pytest.approx(right, abs=1e-12)


def test_gridworld_expert_is_unsafe_and_layout_checked() -> None:
    instance = hazard_gridworld()
    assert expected_cost(instance.cmdp, instance.expert_policy) > instance.cost_limit + 0.5
    with pytest.raises(ValueError, match="unsafe"):
        hazard_gridworld(cost_limit=5.0)
    with pytest.raises(ValueError, match="exactly one"):
        hazard_gridworld(layout=("S..", "..."))


def test_invalid_cmdp_is_rejected_with_the_bad_value() -> None:
    with pytest.raises(ValueError, match="discount must lie in"):
        FiniteCMDP(np.ones((1, 1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.ones(1), 1.0)
    with pytest.raises(ValueError, match="cost must lie in"):
        FiniteCMDP(np.ones((1, 1, 1)), np.zeros((1, 1)), np.full((1, 1), 2.0), np.ones(1), 0.5)
