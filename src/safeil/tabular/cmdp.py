"""A finite constrained MDP and its exact policy evaluation by linear solves.

Conventions (paper section 3 and appendix A.1):

- ``transitions[s, a, s2]`` is T(s2 | s, a); ``reward[s, a]`` and ``cost[s, a]`` are per-step signals;
  ``initial_distribution[s]`` is zeta; ``discount`` is gamma.
- A policy is a ``[S, A]`` array of probabilities, rows summing to one (the direct parameterisation
  pi_theta(a|s) = theta_{s,a} of section 3).
- ``V(pi, r) = E[sum_t gamma^t r(s_t, a_t)]`` with ``s_0 ~ zeta``, and ``J_C(pi)`` is the same for the cost.
- The state visitation is normalised: ``d_pi(s) = (1 - gamma) sum_t gamma^t P(s_t = s)``, and
  ``nu_pi(s, a) = d_pi(s) pi(a|s)``, so ``V(pi, r) = <nu_pi, r> / (1 - gamma)`` (appendix A.1).

In this project ``cost`` is the constraint signal only, never a reward penalty.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_PROBABILITY_TOLERANCE = 1e-9


@dataclass(frozen=True)
class FiniteCMDP:
    """A finite CMDP (S, A, T, r, c, zeta, gamma); the cost limit d0 belongs to the imitation problem.

    Attributes:
        transitions: ``[S, A, S]`` transition probabilities T(s' | s, a).
        reward: ``[S, A]`` environment reward (reported only; imitation uses r_alpha).
        cost: ``[S, A]`` constraint signal c(s, a), in [0, 1] (an indicator in the paper).
        initial_distribution: ``[S]`` initial-state distribution zeta.
        discount: gamma in (0, 1).
    """

    transitions: np.ndarray
    reward: np.ndarray
    cost: np.ndarray
    initial_distribution: np.ndarray
    discount: float

    def __post_init__(self) -> None:
        if self.transitions.ndim != 3 or self.transitions.shape[0] != self.transitions.shape[2]:
            raise ValueError(f"transitions must have shape [S, A, S], got {self.transitions.shape}")
        num_states, num_actions = self.transitions.shape[:2]
        if np.any(self.transitions < 0) or not np.allclose(
            self.transitions.sum(axis=2), 1.0, atol=_PROBABILITY_TOLERANCE
        ):
            raise ValueError("transitions[s, a, :] must be a probability vector for every (s, a)")
        for name, array in (("reward", self.reward), ("cost", self.cost)):
            if array.shape != (num_states, num_actions):
                raise ValueError(f"{name} must have shape {(num_states, num_actions)}, got {array.shape}")
            if not np.all(np.isfinite(array)):
                raise ValueError(f"{name} must be finite")
        if np.any(self.cost < 0) or np.any(self.cost > 1):
            raise ValueError(f"cost must lie in [0, 1], got range [{self.cost.min()}, {self.cost.max()}]")
        if self.initial_distribution.shape != (num_states,):
            raise ValueError(
                f"initial_distribution must have shape {(num_states,)}, got {self.initial_distribution.shape}"
            )
        if np.any(self.initial_distribution < 0) or not np.isclose(
            self.initial_distribution.sum(), 1.0, atol=_PROBABILITY_TOLERANCE
        ):
            raise ValueError("initial_distribution must be a probability vector")
        if not 0.0 < self.discount < 1.0:
            raise ValueError(f"discount must lie in (0, 1), got {self.discount}")

    @property
    def num_states(self) -> int:
        """Number of states S."""
        return int(self.transitions.shape[0])

    @property
    def num_actions(self) -> int:
        """Number of actions A."""
        return int(self.transitions.shape[1])


@dataclass(frozen=True)
class PolicyValues:
    """Exact values of one policy for one per-step signal.

    Attributes:
        state_values: ``[S]`` v^pi(s).
        action_values: ``[S, A]`` Q^pi(s, a).
    """

    state_values: np.ndarray
    action_values: np.ndarray


def check_policy(cmdp: FiniteCMDP, policy: np.ndarray) -> None:
    """Raise ``ValueError`` unless ``policy`` is an ``[S, A]`` row-stochastic array for ``cmdp``."""
    expected_shape = (cmdp.num_states, cmdp.num_actions)
    if policy.shape != expected_shape:
        raise ValueError(f"policy must have shape {expected_shape}, got {policy.shape}")
    if np.any(policy < -_PROBABILITY_TOLERANCE) or not np.allclose(policy.sum(axis=1), 1.0, atol=1e-7):
        raise ValueError("policy rows must be probability vectors")


def state_transition_matrix(cmdp: FiniteCMDP, policy: np.ndarray) -> np.ndarray:
    """The state-to-state kernel P_pi(s' | s) = sum_a pi(a|s) T(s'|s, a); shape ``[S, S]``."""
    return np.einsum("sa,sat->st", policy, cmdp.transitions)


def evaluate_policy(cmdp: FiniteCMDP, policy: np.ndarray, signal: np.ndarray) -> PolicyValues:
    """Exact v and Q of ``policy`` for a per-step ``signal`` ``[S, A]`` (reward or cost).

    Solves the Bellman equation ``(I - gamma P_pi) v = signal_pi`` (appendix A.5, proof of Lemma 9),
    then ``Q = signal + gamma T v``.
    """
    check_policy(cmdp, policy)
    signal_under_policy = np.sum(policy * signal, axis=1)
    system = np.eye(cmdp.num_states) - cmdp.discount * state_transition_matrix(cmdp, policy)
    state_values = np.linalg.solve(system, signal_under_policy)
    action_values = signal + cmdp.discount * np.einsum("sat,t->sa", cmdp.transitions, state_values)
    return PolicyValues(state_values=state_values, action_values=action_values)


def state_visitation(cmdp: FiniteCMDP, policy: np.ndarray) -> np.ndarray:
    """Normalised discounted state visitation d_pi = (1 - gamma) zeta (I - gamma P_pi)^-1; shape ``[S]``."""
    check_policy(cmdp, policy)
    system = np.eye(cmdp.num_states) - cmdp.discount * state_transition_matrix(cmdp, policy)
    return (1.0 - cmdp.discount) * np.linalg.solve(system.T, cmdp.initial_distribution)


def state_action_visitation(cmdp: FiniteCMDP, policy: np.ndarray) -> np.ndarray:
    """Normalised state-action visitation nu_pi(s, a) = d_pi(s) pi(a|s); shape ``[S, A]``, sums to 1."""
    return state_visitation(cmdp, policy)[:, None] * policy


def expected_return(cmdp: FiniteCMDP, policy: np.ndarray, signal: np.ndarray) -> float:
    """V(pi, signal) = <nu_pi, signal> / (1 - gamma) (appendix A.1)."""
    visitation = state_action_visitation(cmdp, policy)
    return float(np.sum(visitation * signal) / (1.0 - cmdp.discount))


def expected_cost(cmdp: FiniteCMDP, policy: np.ndarray) -> float:
    """J_C(pi) = <nu_pi, c> / (1 - gamma), the discounted cost of section 3."""
    return expected_return(cmdp, policy, cmdp.cost)


def occupancy_constraints(cmdp: FiniteCMDP) -> tuple[np.ndarray, np.ndarray]:
    """The linear flow constraints that characterise the visitation measures of ``cmdp``.

    A nonnegative ``nu`` ``[S, A]`` is the visitation of some policy iff, for every state s',
    ``sum_a nu(s', a) - gamma sum_{s, a} T(s'|s, a) nu(s, a) = (1 - gamma) zeta(s')``.

    Returns:
        ``(matrix, rhs)`` with ``matrix`` of shape ``[S, S * A]`` acting on ``nu.reshape(-1)`` and
        ``rhs`` of shape ``[S]``.
    """
    num_states, num_actions = cmdp.num_states, cmdp.num_actions
    outflow = np.repeat(np.eye(num_states), num_actions, axis=1)
    inflow = cmdp.transitions.reshape(num_states * num_actions, num_states).T
    matrix = outflow - cmdp.discount * inflow
    rhs = (1.0 - cmdp.discount) * cmdp.initial_distribution
    return matrix, rhs


def policy_from_visitation(visitation: np.ndarray) -> np.ndarray:
    """pi(a|s) = nu(s, a) / sum_a nu(s, a); uniform in states that ``visitation`` never reaches.

    Args:
        visitation: ``[S, A]`` nonnegative state-action visitation.

    Returns:
        ``[S, A]`` policy whose visitation is ``visitation`` (where it is a valid visitation measure).
    """
    clipped = np.clip(visitation, 0.0, None)
    state_mass = clipped.sum(axis=1, keepdims=True)
    uniform = np.full_like(clipped, 1.0 / clipped.shape[1])
    safe_mass = np.where(state_mass > 0.0, state_mass, 1.0)
    return np.where(state_mass > 1e-300, clipped / safe_mass, uniform)
