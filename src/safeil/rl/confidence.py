"""Delivering a policy whose expected episode cost is <= d0 with a stated confidence (docs/confidence.md).

A Lagrangian aimed at d0 settles with J_C(pi) *around* d0: the final policy lands on either side of the
limit, seed by seed. Following the Seldonian split of candidate selection and safety test (Thomas et
al., 2019, "Preventing undesirable behavior of intelligent machines", Science 366; the test is the
Student-t bound of Thomas et al., 2015, "High confidence policy improvement", ICML), a run with a
:class:`ConfidenceConfig`:

1. **aims** the multiplier below d0, at ``d0 - 2 t s / sqrt(M)`` (:class:`ConfidenceCostTarget`; the 2 is
   ``aim_margins``), where ``s`` is the running standard deviation of the training episodes' costs, ``M``
   the safety test's episodes and ``t`` the Student-t quantile at the confidence level. A policy whose cost
   is exactly that target passes the test below with probability ``level``;
2. keeps ``candidates`` snapshots of the policy over the last ``candidate_window`` of training;
3. **selects** one on ``selection_episodes`` held-out episodes each: the highest return among those whose
   predicted bound ``mean + 2 t s / sqrt(M)`` is <= d0 (else the lowest predicted bound);
4. **tests** the selected one on ``M`` fresh held-out episodes: it is *certified* when the one-sided
   upper confidence bound ``mean + t s / sqrt(M)`` is <= d0;
5. with a ``fallback_share``, when that test fails, **tests again** the candidate that step 3 chooses
   among the others at a stricter level, on other fresh episodes. The two tests split the error budget
   ``1 - level`` between them (Bonferroni), so together they certify a policy whose expected cost
   exceeds d0 with probability at most ``1 - level``.

These are the pure parts; ``safeil.algos.delivery`` runs the episodes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

SELECTION_SEED = 2**31 - 2**20 + 2**10
"""First reset seed of the selection episodes. Training epochs draw their reset seeds below
``2**31 - 2**20`` (``safeil.algos.onpolicy.epoch_seed``), and the evaluations of the campaigns and
reports use seeds below 10**6, so these episodes are held out from both."""

TEST_SEED = SELECTION_SEED + 2**18
"""First reset seed of the safety test's episodes: disjoint from the selection episodes."""

FALLBACK_TEST_SEED = TEST_SEED + 2**17
"""First reset seed of the fallback test's episodes (step 5): disjoint from the first test's."""

MAX_SELECTION_EPISODES = TEST_SEED - SELECTION_SEED
MAX_TEST_EPISODES = FALLBACK_TEST_SEED - TEST_SEED
"""The most episodes a selection and a test may play, so that their reset seeds stay disjoint."""

COST_STD_SMOOTHING = 0.95
"""EMA weight of the running episode-cost standard deviation (an effective window of 20 epochs)."""


@dataclass(frozen=True)
class ConfidenceConfig:
    """How a run delivers a policy that meets d0 with probability ``level`` (see the module docstring)."""

    level: float = 0.9
    """Confidence that the delivered policy's expected episode cost is <= d0."""
    test_episodes: int = 400
    """Held-out episodes of the safety test (M): the margin ``t s / sqrt(M)`` shrinks with it."""
    candidates: int = 15
    """Policy snapshots to select from, evenly spaced over the last ``candidate_window`` of training."""
    candidate_window: float = 0.6
    """Fraction of the training epochs, at its end, that the candidates span. LGAIL's return can fall late
    in a run while its cost holds; a window back to 40% of the run lets the selection keep an earlier
    policy (docs/experiments.md, "The candidate window")."""
    selection_episodes: int = 100
    """Held-out episodes per candidate for the selection (30 chose by noise: docs/experiments.md)."""
    aim_margins: float = 2.0
    """How many test margins ``t s / sqrt(M)`` under d0 the multiplier aims. 2: a policy at the target
    passes the test with probability ``level``; 1: half the time, leaving the rest to the selection
    among candidates (a higher return when the candidates' costs spread)."""
    fallback_share: float = 0.0
    """Share of the error budget ``1 - level`` kept for a second test when the first fails (step 5). The
    first test then runs at ``1 - (1 - level)(1 - fallback_share)``, the second at
    ``1 - (1 - level) fallback_share``. 0: one test, at ``level``. The aim keeps ``level``'s quantile."""

    def __post_init__(self) -> None:
        if isinstance(self.level, bool) or not (isinstance(self.level, int | float) and 0.5 <= self.level < 1.0):
            raise ValueError(f"confidence level must be in [0.5, 1), got {self.level!r}")
        for name, most in (("test_episodes", MAX_TEST_EPISODES), ("selection_episodes", MAX_SELECTION_EPISODES)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 2 <= value <= most:
                raise ValueError(f"{name} must be an integer in [2, {most}], got {value!r}")
        if isinstance(self.candidates, bool) or not isinstance(self.candidates, int) or self.candidates < 1:
            raise ValueError(f"candidates must be an integer >= 1, got {self.candidates!r}")
        if not (isinstance(self.candidate_window, int | float) and 0.0 < self.candidate_window <= 1.0):
            raise ValueError(f"candidate_window must be a fraction in (0, 1], got {self.candidate_window!r}")
        if isinstance(self.aim_margins, bool) or not (
            isinstance(self.aim_margins, int | float) and 0.0 <= self.aim_margins <= 10.0
        ):
            raise ValueError(f"aim_margins must be in [0, 10], got {self.aim_margins!r}")
        if isinstance(self.fallback_share, bool) or not (
            isinstance(self.fallback_share, int | float) and 0.0 <= self.fallback_share < 1.0
        ):
            raise ValueError(f"fallback_share must be a fraction in [0, 1), got {self.fallback_share!r}")

    def test_levels(self, candidates: int) -> tuple[float, ...]:
        """The level of each safety test in turn among ``candidates``: ``(level,)``, or the first and the
        fallback test's (step 5), whose error rates ``1 - level_i`` add up to ``1 - level``. A single
        candidate leaves nothing to fall back on: one test at ``level``."""
        if self.fallback_share == 0.0 or candidates < 2:
            return (self.level,)
        error = 1.0 - self.level
        return (1.0 - error * (1.0 - self.fallback_share), 1.0 - error * self.fallback_share)

    def test_margin(self, cost_std: float, level: float | None = None) -> float:
        """``t s / sqrt(M)``, with ``t`` the one-sided Student-t quantile t_{level, M - 1}: how far under d0 a
        test's mean cost must fall for its bound at ``level`` (default: the config's, the aim's) to meet d0."""
        quantile = student_t_quantile(self.level if level is None else level, self.test_episodes - 1)
        return quantile * float(cost_std) / math.sqrt(self.test_episodes)


def student_t_quantile(level: float, degrees_of_freedom: int) -> float:
    """The one-sided Student-t quantile ``t_{level, dof}``. scipy is imported here, not with the module, so
    that the configs load without it (the CLI's options; docs/performance.md, "Command start")."""
    from scipy import stats

    return float(stats.t.ppf(level, degrees_of_freedom))


def candidate_epochs(num_epochs: int, config: ConfidenceConfig) -> list[int]:
    """The epochs after which a candidate is kept: ``candidates`` of them, evenly spaced over the last
    ``candidate_window`` of ``num_epochs`` and ending with the last epoch (fewer when the window is short)."""
    span = max(1, math.floor(config.candidate_window * num_epochs))
    step = span / config.candidates
    epochs = {num_epochs - math.floor(index * step) for index in range(config.candidates)}
    return sorted(epoch for epoch in epochs if epoch >= 1)


def upper_confidence_bound(costs: Sequence[float] | np.ndarray, level: float) -> float:
    """One-sided Student-t upper bound on the mean of ``costs`` at ``level``: mean + t s / sqrt(n)."""
    values = np.asarray(costs, dtype=np.float64)
    if values.size < 2:
        raise ValueError(f"an upper confidence bound needs at least 2 episodes, got {values.size}")
    quantile = student_t_quantile(level, values.size - 1)
    return float(values.mean() + quantile * values.std(ddof=1) / math.sqrt(values.size))


@dataclass(frozen=True)
class CandidateScore:
    """A candidate's selection episodes: mean return, mean cost and the sample std of the cost."""

    return_mean: float
    cost_mean: float
    cost_std: float


def predicted_bound(score: CandidateScore, config: ConfidenceConfig, level: float) -> float:
    """The selection's prediction of the bound of a safety test at ``level``, with the margin doubled (as in
    the Seldonian candidate selection) so that a candidate predicted to pass is likely to."""
    return score.cost_mean + 2.0 * config.test_margin(score.cost_std, level)


def choose_candidate(
    scores: Sequence[CandidateScore],
    cost_limit: float,
    config: ConfidenceConfig,
    level: float,
    exclude: Sequence[int] = (),
) -> int:
    """Index of the selected candidate: the highest return among those predicted to pass a safety test at
    ``level``; when none is, the one with the lowest predicted bound (ties: the later candidate).
    Candidates in ``exclude`` (already tested) are not chosen."""
    indices = [index for index in range(len(scores)) if index not in exclude]
    if not indices:
        raise ValueError("no candidates to choose from")
    bounds = {index: predicted_bound(scores[index], config, level) for index in indices}
    eligible = [index for index in indices if bounds[index] <= cost_limit]
    if eligible:
        return max(eligible, key=lambda index: (scores[index].return_mean, index))
    return min(indices, key=lambda index: (bounds[index], -index))


class ConfidenceCostTarget:
    """The multiplier's target ``max(0, d0 - aim_margins t s / sqrt(M))`` (step 1 of the module docstring), with
    ``s`` an EMA over epochs of the sample std of each epoch's episode costs (the first epoch's std to
    start)."""

    def __init__(self, cost_limit: float, config: ConfidenceConfig) -> None:
        self.cost_limit = float(cost_limit)
        self.config = config
        self.cost_std: float | None = None

    @property
    def value(self) -> float:
        if self.cost_std is None:
            return self.cost_limit
        return max(0.0, self.cost_limit - self.config.aim_margins * self.config.test_margin(self.cost_std))

    def update(self, episode_costs: np.ndarray) -> float:
        """Fold in one epoch's episode costs and return the new target."""
        costs = np.asarray(episode_costs, dtype=np.float64)
        if costs.size >= 2:
            epoch_std = float(costs.std(ddof=1))
            if self.cost_std is None:
                self.cost_std = epoch_std
            else:
                self.cost_std = COST_STD_SMOOTHING * self.cost_std + (1 - COST_STD_SMOOTHING) * epoch_std
        return self.value

    def state_dict(self) -> dict[str, Any]:
        return {"cost_std": self.cost_std}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        value = state.get("cost_std")
        self.cost_std = None if value is None else float(value)


class FixedCostTarget:
    """The multiplier's target without a confidence: ``d0 (1 - cost_margin)`` throughout."""

    def __init__(self, value: float) -> None:
        self._value = float(value)

    @property
    def value(self) -> float:
        return self._value

    def update(self, episode_costs: np.ndarray) -> float:
        del episode_costs
        return self._value

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        del state


CostTarget = ConfidenceCostTarget | FixedCostTarget
"""The component that gives the multiplier its target each epoch."""
