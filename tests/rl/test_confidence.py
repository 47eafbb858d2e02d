"""The statistics of a delivery with a confidence (safeil.rl.confidence), against scipy's t-test, hand
calculations and a Monte Carlo check of the aiming rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from safeil.rl.confidence import (
    CandidateScore,
    ConfidenceConfig,
    ConfidenceCostTarget,
    FixedCostTarget,
    candidate_epochs,
    choose_candidate,
    upper_confidence_bound,
)


def test_the_bound_is_where_scipys_one_sided_t_test_gives_one_minus_the_level() -> None:
    costs = np.random.default_rng(0).gamma(0.6, 30.0, size=57)
    for level in (0.5, 0.9, 0.95, 0.99):
        bound = upper_confidence_bound(costs, level)
        p_value = stats.ttest_1samp(costs, popmean=bound, alternative="less").pvalue
        assert p_value == pytest.approx(1 - level, abs=1e-9)
    with pytest.raises(ValueError, match="at least 2 episodes"):
        upper_confidence_bound([3.0], 0.9)


def test_the_target_is_d0_less_twice_the_tests_margin_with_a_smoothed_std() -> None:
    config = ConfidenceConfig(level=0.9, test_episodes=200)
    target = ConfidenceCostTarget(25.0, config)
    assert target.value == 25.0  # nothing measured yet
    t = stats.t.ppf(0.9, 199)
    first = target.update(np.array([0.0, 10.0]))  # sample std 7.0711
    assert first == pytest.approx(25.0 - 2 * t * math.sqrt(50.0) / math.sqrt(200))
    second = target.update(np.array([0.0, 20.0]))  # std 14.142; EMA 0.95 * 7.0711 + 0.05 * 14.142
    assert second == pytest.approx(25.0 - 2 * t * (0.95 * math.sqrt(50.0) + 0.05 * math.sqrt(200.0)) / math.sqrt(200))
    assert target.update(np.array([4.0])) == second  # one episode gives no std
    assert ConfidenceCostTarget(1.0, config).update(np.array([0.0, 100.0])) == 0.0  # never below 0
    restored = ConfidenceCostTarget(25.0, config)
    restored.load_state_dict(target.state_dict())
    assert restored.value == second
    assert FixedCostTarget(22.5).update(np.array([0.0, 99.0])) == 22.5
    one_margin = ConfidenceCostTarget(25.0, ConfidenceConfig(level=0.9, test_episodes=200, aim_margins=1.0))
    assert one_margin.update(np.array([0.0, 10.0])) == pytest.approx(25.0 - t * math.sqrt(50.0) / math.sqrt(200))


def test_a_policy_at_the_target_passes_the_test_with_the_confidence_level() -> None:
    """The aiming rule's derivation: true mean cost d0 - 2 t s / sqrt(M), per-episode std s. Its test bound,
    mean + t s_hat / sqrt(M), is <= d0 in a fraction ``level`` of tests (here 4000, so +-0.015)."""
    config = ConfidenceConfig(level=0.9, test_episodes=200)
    std, limit = 30.0, 25.0
    mean = limit - 2 * config.test_margin(std)
    rng = np.random.default_rng(1)
    passed = [upper_confidence_bound(rng.normal(mean, std, 200), 0.9) <= limit for _ in range(4000)]
    assert np.mean(passed) == pytest.approx(0.9, abs=0.015)


def test_candidates_span_the_end_of_training() -> None:
    config = ConfidenceConfig(candidates=5, candidate_window=0.2)
    assert candidate_epochs(300, config) == [252, 264, 276, 288, 300]
    assert candidate_epochs(3, config) == [3]  # a window shorter than the candidates: the last epoch only
    assert candidate_epochs(5, ConfidenceConfig(candidates=2, candidate_window=1.0)) == [3, 5]


def test_the_choice_is_the_best_return_predicted_to_pass_else_the_lowest_prediction() -> None:
    config = ConfidenceConfig(level=0.9, test_episodes=200)
    exact = [CandidateScore(10.0, 20.0, 0.0), CandidateScore(15.0, 24.0, 0.0), CandidateScore(20.0, 30.0, 0.0)]
    assert choose_candidate(exact, 25.0, config) == 1  # 0 and 1 pass; 1 has the higher return
    # 20 + 2 * 1.2858 * 30 / sqrt(200) = 25.455 > 25: the noisy candidate is predicted to fail.
    noisy = [CandidateScore(20.0, 20.0, 30.0), CandidateScore(5.0, 24.9, 0.0)]
    assert choose_candidate(noisy, 25.0, config) == 1
    failing = [CandidateScore(1.0, 30.0, 0.0), CandidateScore(2.0, 28.0, 0.0), CandidateScore(3.0, 28.0, 0.0)]
    assert choose_candidate(failing, 25.0, config) == 2  # the lowest prediction; ties go to the later
    with pytest.raises(ValueError, match="no candidates"):
        choose_candidate([], 25.0, config)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"level": 0.4}, r"confidence level must be in \[0.5, 1\), got 0.4"),
        ({"level": 1.0}, r"confidence level must be in \[0.5, 1\), got 1.0"),
        ({"test_episodes": 1}, "test_episodes must be an integer >= 2, got 1"),
        ({"selection_episodes": 2.5}, "selection_episodes must be an integer >= 2, got 2.5"),
        ({"candidates": 0}, "candidates must be an integer >= 1, got 0"),
        ({"candidate_window": 0.0}, r"candidate_window must be a fraction in \(0, 1\], got 0.0"),
        ({"aim_margins": -1.0}, r"aim_margins must be in \[0, 10\], got -1.0"),
    ],
)
def test_bad_confidence_settings_are_refused_naming_the_value(change: dict, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ValueError, match=message):
        ConfidenceConfig(**change)
