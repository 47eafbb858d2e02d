"""Algorithm 1 (LGAIL) in the tabular setting, with exact or sampled adversary gradients.

One outer iteration t, as written in Algorithm 1:

1. K Adam steps on alpha-tilde = (alpha, lambda) (lines 3-9): ``h_k = -grad F(theta_t, alpha-tilde_k)``
   (exact Lemma 1 gradient, or the unbiased sampled estimate of Assumption 8),
   ``v_k = iota_k v_{k-1} + (1 - iota_k) h_k^2``, ``m_k = beta_k m_{k-1} + (1 - beta_k) h_k``,
   ``alpha-tilde_{k+1} = alpha-tilde_k - b_k m_k / sqrt(v_k)``, with the schedules of the proof of
   Lemma 7: ``b_k = b / sqrt(K)``, ``beta_k = beta``, ``iota_k = 1 - iota / K``.
2. alpha-tilde_t drawn uniformly from the K iterates {alpha-tilde_1^t, ..., alpha-tilde_K^t} (line 10).
3. The TRPO / mirror-descent step of Eq. 5 with the KL Bregman distance, whose closed form is
   ``pi_{t+1}(a|s) proportional to pi_t(a|s) exp(eta_t (Q_{r_alpha_t}(s, a) - lambda_t Q_c(s, a)))``
   with exact Q-values of pi_t and ``eta_t = (1 - gamma) / sqrt(T)`` (Theorem 1).

Choices where Algorithm 1 is silent (documented in docs/theory.md):

- The Adam state (alpha-tilde, m, v) is initialised once (line 1) and carried across outer iterations:
  alpha-tilde_1^{t+1} = alpha-tilde_{K+1}^t, and m, v continue. No bias correction, as written.
- After each Adam step alpha is clipped to the box Lambda and lambda to [0, lambda_max], so that
  alpha-tilde stays in the feasible set the theorem assumes.
- theta_0 is the uniform policy and alpha-tilde_1^0 = 0.
- Plain GAIL (``problem.with_multiplier=False``) runs the same loop with lambda fixed at 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from safeil.tabular.cmdp import evaluate_policy, state_action_visitation
from safeil.tabular.objective import (
    AdversaryGradient,
    ImitationProblem,
    adversary_gradient_from_moments,
    marginal_maximum_from_visitation,
    objective_from_visitation,
    sampled_adversary_gradient,
)

GradientMode = Literal["exact", "sampled"]


@dataclass(frozen=True)
class LgailConfig:
    """Hyperparameters of Algorithm 1 in the tabular setting."""

    num_iterations: int = 256
    """T, the number of policy (mirror-descent) steps; the step size is eta = (1 - gamma) / sqrt(T)."""
    inner_steps: int = 16
    """K, the number of Adam steps on (alpha, lambda) per policy step."""
    gradient_mode: GradientMode = "exact"
    """'exact' uses Lemma 1's gradients; 'sampled' the unbiased estimate from sampled pairs."""
    samples_per_step: int = 32
    """Expert and policy pairs drawn per Adam step in 'sampled' mode."""
    adam_step: float = 0.5
    """b in b_k = b / sqrt(K) (proof of Lemma 7)."""
    adam_momentum: float = 0.9
    """beta in beta_k = beta, in [0, 1) (Adam requirement 1)."""
    adam_second_moment_rate: float = 0.1
    """iota in iota_k = 1 - iota / K; needs 1 - iota > beta^2 (Adam requirement 2)."""
    adam_initial_second_moment: float = 1e-4
    """mu in v_0 = (mu, ..., mu), > 0 (line 1 of Algorithm 1)."""
    seed: int = 0
    """Seed of the iterate choice (line 10) and of the sampled gradients."""

    def __post_init__(self) -> None:
        if self.num_iterations < 1:
            raise ValueError(f"num_iterations must be >= 1, got {self.num_iterations}")
        if self.inner_steps < 1:
            raise ValueError(f"inner_steps must be >= 1, got {self.inner_steps}")
        if self.gradient_mode not in ("exact", "sampled"):
            raise ValueError(f"gradient_mode must be 'exact' or 'sampled', got {self.gradient_mode!r}")
        if self.samples_per_step < 1:
            raise ValueError(f"samples_per_step must be >= 1, got {self.samples_per_step}")
        if not (np.isfinite(self.adam_step) and self.adam_step > 0):
            raise ValueError(f"adam_step must be finite and > 0, got {self.adam_step}")
        if not 0.0 <= self.adam_momentum < 1.0:
            raise ValueError(f"adam_momentum must lie in [0, 1), got {self.adam_momentum}")
        if not 0.0 < self.adam_second_moment_rate < 1.0 - self.adam_momentum**2:
            raise ValueError(
                "adam_second_moment_rate must lie in (0, 1 - adam_momentum^2) = "
                f"(0, {1.0 - self.adam_momentum**2:.4g}), got {self.adam_second_moment_rate}"
            )
        if not (np.isfinite(self.adam_initial_second_moment) and self.adam_initial_second_moment > 0):
            raise ValueError(
                f"adam_initial_second_moment must be finite and > 0, got {self.adam_initial_second_moment}"
            )


@dataclass(frozen=True)
class AdamState:
    """Adam iterate and moments for alpha-tilde = (alpha, lambda), all ``[q + 1]``."""

    parameters: np.ndarray
    first_moment: np.ndarray
    second_moment: np.ndarray


@dataclass(frozen=True)
class LgailHistory:
    """What one run of Algorithm 1 produced. Index t runs over the T policy iterates theta_0..theta_{T-1}.

    Attributes:
        marginal_values: ``[T]`` g(theta_t).
        inner_suboptimality: ``[T]`` g(theta_t) - F(theta_t, alpha-tilde_t), the Adam error that
            Lemma 7 and Eq. 15 bound by C / (2 mu sqrt(K)).
        costs: ``[T + 1]`` J_C(pi_t) for t = 0..T.
        returns: ``[T + 1]`` environment return V(pi_t, r) for t = 0..T.
        multipliers: ``[T]`` the chosen lambda_t.
        final_policy: ``[S, A]`` pi_T.
        final_adversary: ``[q + 1]`` the last Adam iterate (alpha, lambda).
        step_size: eta = (1 - gamma) / sqrt(T).
    """

    marginal_values: np.ndarray
    inner_suboptimality: np.ndarray
    costs: np.ndarray
    returns: np.ndarray
    multipliers: np.ndarray
    final_policy: np.ndarray
    final_adversary: np.ndarray
    step_size: float


def initial_adam_state(num_parameters: int, initial_second_moment: float) -> AdamState:
    """Line 1 of Algorithm 1: alpha-tilde_1^0 = 0, m_0 = 0, v_0 = (mu, ..., mu); sizes ``[q + 1]``."""
    return AdamState(
        parameters=np.zeros(num_parameters + 1),
        first_moment=np.zeros(num_parameters + 1),
        second_moment=np.full(num_parameters + 1, initial_second_moment),
    )


def adam_step(
    state: AdamState,
    ascent_direction: np.ndarray,
    step: float,
    momentum: float,
    second_moment_decay: float,
    lower: np.ndarray,
    upper: np.ndarray,
) -> AdamState:
    """One Adam step of Algorithm 1 (lines 5-7) on the loss -F, followed by projection onto the box.

    Args:
        state: current (alpha-tilde_k, m_{k-1}, v_{k-1}).
        ascent_direction: ``[q + 1]`` (an estimate of) grad F at alpha-tilde_k; h_k is its negative.
        step: b_k.
        momentum: beta_k.
        second_moment_decay: iota_k.
        lower: ``[q + 1]`` lower box bounds.
        upper: ``[q + 1]`` upper box bounds.

    Returns:
        (alpha-tilde_{k+1}, m_k, v_k).
    """
    descent_gradient = -ascent_direction
    second_moment = second_moment_decay * state.second_moment + (1.0 - second_moment_decay) * descent_gradient**2
    first_moment = momentum * state.first_moment + (1.0 - momentum) * descent_gradient
    parameters = state.parameters - step * first_moment / np.sqrt(second_moment)
    return AdamState(np.clip(parameters, lower, upper), first_moment, second_moment)


def mirror_descent_step(policy: np.ndarray, lagrangian_action_values: np.ndarray, step_size: float) -> np.ndarray:
    """Closed form of Eq. 5 with the KL Bregman distance.

    ``argmin_pi <-Q_r + lambda Q_c, pi - pi_t> + KL(pi || pi_t) / eta`` per state is
    ``pi_t exp(eta (Q_r - lambda Q_c))`` renormalised.

    Args:
        policy: ``[S, A]`` pi_t with positive entries.
        lagrangian_action_values: ``[S, A]`` Q_{r_alpha_t}^{pi_t} - lambda_t Q_c^{pi_t}.
        step_size: eta_t.

    Returns:
        ``[S, A]`` pi_{t+1}.
    """
    logits = np.log(policy) + step_size * lagrangian_action_values
    logits -= logits.max(axis=1, keepdims=True)
    weights = np.exp(logits)
    return weights / weights.sum(axis=1, keepdims=True)


def run_lgail(problem: ImitationProblem, config: LgailConfig) -> LgailHistory:
    """Run Algorithm 1 on ``problem`` (LGAIL, or GAIL when ``problem.with_multiplier`` is False)."""
    cmdp, discriminator = problem.cmdp, problem.discriminator
    rng = np.random.default_rng(config.seed)
    num_parameters = discriminator.num_parameters
    total_steps, inner_steps = config.num_iterations, config.inner_steps
    step_size = (1.0 - cmdp.discount) / np.sqrt(total_steps)
    adam_learning_rate = config.adam_step / np.sqrt(inner_steps)
    second_moment_decay = 1.0 - config.adam_second_moment_rate / inner_steps
    multiplier_upper = problem.lambda_max if problem.with_multiplier else 0.0
    lower = np.concatenate([np.full(num_parameters, -discriminator.alpha_bound), [0.0]])
    upper = np.concatenate([np.full(num_parameters, discriminator.alpha_bound), [multiplier_upper]])

    policy = np.full((cmdp.num_states, cmdp.num_actions), 1.0 / cmdp.num_actions)
    state = initial_adam_state(num_parameters, config.adam_initial_second_moment)
    marginal_values = np.zeros(total_steps)
    inner_suboptimality = np.zeros(total_steps)
    multipliers = np.zeros(total_steps)
    costs = np.zeros(total_steps + 1)
    returns = np.zeros(total_steps + 1)
    scale = 1.0 / (1.0 - cmdp.discount)
    expert_visitation = problem.expert_visitation
    flat_features = discriminator.features.reshape(-1, num_parameters)
    for iteration in range(total_steps):
        visitation = state_action_visitation(cmdp, policy)
        costs[iteration] = scale * float(np.sum(visitation * cmdp.cost))
        returns[iteration] = scale * float(np.sum(visitation * cmdp.reward))
        marginal_values[iteration] = marginal_maximum_from_visitation(problem, visitation).value
        # Lemma 1 depends on theta_t only through these two moments, fixed during the inner loop.
        feature_gap = scale * ((expert_visitation - visitation).reshape(-1) @ flat_features)
        cost = costs[iteration]
        chosen_index = int(rng.integers(inner_steps))
        chosen = state.parameters
        for inner_step in range(inner_steps):
            if inner_step == chosen_index:
                chosen = state.parameters
            alpha, multiplier = state.parameters[:-1], float(state.parameters[-1])
            gradient: AdversaryGradient
            if config.gradient_mode == "exact":
                gradient = adversary_gradient_from_moments(problem, feature_gap, cost, alpha, multiplier)
            else:
                gradient = sampled_adversary_gradient(
                    problem, visitation, alpha, multiplier, config.samples_per_step, rng
                )
            ascent_direction = np.concatenate([gradient.alpha, [gradient.multiplier]])
            state = adam_step(
                state,
                ascent_direction,
                adam_learning_rate,
                config.adam_momentum,
                second_moment_decay,
                lower,
                upper,
            )
        alpha, multiplier = chosen[:-1], float(chosen[-1])
        multipliers[iteration] = multiplier
        inner_suboptimality[iteration] = marginal_values[iteration] - objective_from_visitation(
            problem, visitation, alpha, multiplier
        )
        # Q is linear in the signal: Q_{r_alpha - lambda c} = Q_{r_alpha} - lambda Q_c, one solve.
        lagrangian_signal = discriminator.reward(alpha) - multiplier * cmdp.cost
        lagrangian_values = evaluate_policy(cmdp, policy, lagrangian_signal).action_values
        policy = mirror_descent_step(policy, lagrangian_values, step_size)
    final_visitation = state_action_visitation(cmdp, policy)
    costs[total_steps] = scale * float(np.sum(final_visitation * cmdp.cost))
    returns[total_steps] = scale * float(np.sum(final_visitation * cmdp.reward))
    return LgailHistory(
        marginal_values=marginal_values,
        inner_suboptimality=inner_suboptimality,
        costs=costs,
        returns=returns,
        multipliers=multipliers,
        final_policy=policy,
        final_adversary=state.parameters,
        step_size=float(step_size),
    )
