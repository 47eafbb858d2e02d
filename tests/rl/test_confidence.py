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
    predicted_bound,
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
    assert choose_candidate(exact, 25.0, config, 0.9) == 1  # 0 and 1 pass; 1 has the higher return
    # 20 + 2 * 1.2858 * 30 / sqrt(200) = 25.455 > 25: the noisy candidate is predicted to fail.
    noisy = [CandidateScore(20.0, 20.0, 30.0), CandidateScore(5.0, 24.9, 0.0)]
    assert choose_candidate(noisy, 25.0, config, 0.9) == 1
    failing = [CandidateScore(1.0, 30.0, 0.0), CandidateScore(2.0, 28.0, 0.0), CandidateScore(3.0, 28.0, 0.0)]
    assert choose_candidate(failing, 25.0, config, 0.9) == 2  # the lowest prediction; ties go to the later
    with pytest.raises(ValueError, match="no candidates"):
        choose_candidate([], 25.0, config, 0.9)


def test_a_fallback_splits_the_error_budget_between_two_tests() -> None:
    assert ConfidenceConfig(level=0.9).test_levels(15) == (0.9,)
    first, second = ConfidenceConfig(level=0.9, fallback_share=0.1).test_levels(15)
    assert (first, second) == (pytest.approx(0.91), pytest.approx(0.99))  # errors 0.09 + 0.01 = 0.1
    assert ConfidenceConfig(level=0.9, fallback_share=0.1).test_levels(1) == (0.9,)  # nothing to fall back on
    config = ConfidenceConfig(level=0.9, test_episodes=200, fallback_share=0.1)
    # A prediction at 0.91: 20 + 2 * t_{0.91, 199} * 30 / sqrt(200).
    score = CandidateScore(10.0, 20.0, 30.0)
    t_first, t_second = stats.t.ppf(0.91, 199), stats.t.ppf(0.99, 199)
    assert predicted_bound(score, config, 0.91) == pytest.approx(20.0 + 2 * t_first * 30.0 / math.sqrt(200))
    assert predicted_bound(score, config, 0.99) == pytest.approx(20.0 + 2 * t_second * 30.0 / math.sqrt(200))
    # The aim keeps the level's quantile, so a fallback share leaves training as it was.
    assert config.test_margin(30.0) == ConfidenceConfig(level=0.9, test_episodes=200).test_margin(30.0)


def test_the_fallback_choice_skips_the_tested_candidate_and_judges_at_its_own_level() -> None:
    config = ConfidenceConfig(level=0.9, test_episodes=200, fallback_share=0.1)
    # Predicted bounds at 0.99 (2 * 2.345 * std / sqrt(200) = 0.3317 std): candidate 1 (22 + 1.66 = 23.66)
    # passes, candidate 2 (20 + 3.32 = 23.32 at 0.99) too, and has the higher return.
    scores = [CandidateScore(30.0, 21.0, 5.0), CandidateScore(12.0, 22.0, 5.0), CandidateScore(14.0, 20.0, 10.0)]
    assert choose_candidate(scores, 25.0, config, 0.91) == 0
    assert choose_candidate(scores, 25.0, config, 0.99, exclude=[0]) == 2
    assert choose_candidate(scores, 23.5, config, 0.99, exclude=[0]) == 2  # only 2 passes (23.32 <= 23.5)
    assert choose_candidate(scores, 23.0, config, 0.99, exclude=[0]) == 2  # none passes: 2 is the lowest
    assert choose_candidate(scores, 25.0, config, 0.99, exclude=[0, 2]) == 1
    with pytest.raises(ValueError, match="no candidates"):
        choose_candidate(scores, 25.0, config, 0.91, exclude=[0, 1, 2])


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"level": 0.4}, r"confidence level must be in \[0.5, 1\), got 0.4"),
        ({"level": 1.0}, r"confidence level must be in \[0.5, 1\), got 1.0"),
        ({"test_episodes": 1}, r"test_episodes must be an integer in \[2, 131072\], got 1"),
        ({"test_episodes": 2**17 + 1}, r"test_episodes must be an integer in \[2, 131072\], got 131073"),
        ({"selection_episodes": 2.5}, r"selection_episodes must be an integer in \[2, 262144\], got 2.5"),
        ({"candidates": 0}, "candidates must be an integer >= 1, got 0"),
        ({"candidate_window": 0.0}, r"candidate_window must be a fraction in \(0, 1\], got 0.0"),
        ({"aim_margins": -1.0}, r"aim_margins must be in \[0, 10\], got -1.0"),
        ({"fallback_share": 1.0}, r"fallback_share must be a fraction in \[0, 1\), got 1.0"),
        ({"fallback_share": -0.1}, r"fallback_share must be a fraction in \[0, 1\), got -0.1"),
    ],
)
def test_bad_confidence_settings_are_refused_naming_the_value(change: dict, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ValueError, match=message):
        ConfidenceConfig(**change)
