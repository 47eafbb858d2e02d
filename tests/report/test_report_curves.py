"""Curves over seeds against hand-computed means and bands; smoothing; alignment; the PNG itself."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from safeil.report.curves import aggregate_group, aggregate_metric, align_seeds, moving_average, plot_learning_curves
from safeil.report.runs import ReportWarning, group_runs, read_runs


def reference_moving_average(values: list[float], window: int) -> list[float]:
    result = []
    for index in range(len(values)):
        chunk = values[max(0, index - window + 1) : index + 1]
        result.append(sum(chunk) / len(chunk))
    return result


def test_moving_average_by_hand():
    np.testing.assert_allclose(moving_average(np.array([1.0, 2.0, 3.0, 4.0, 5.0]), 3), [1.0, 1.5, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(moving_average(np.array([4.0, 0.0, 8.0]), 10), [4.0, 2.0, 4.0])
    np.testing.assert_array_equal(moving_average(np.array([3.0, -1.0]), 1), [3.0, -1.0])


def test_moving_average_against_a_loop():
    values = np.random.default_rng(0).normal(size=50)
    for window in (1, 2, 5, 49, 50, 80):
        np.testing.assert_allclose(moving_average(values, window), reference_moving_average(list(values), window))


@pytest.mark.parametrize("window", [0, -2, 1.5, True])
def test_moving_average_rejects_bad_windows(window: object):
    with pytest.raises(ValueError, match=f"window must be a whole number >= 1, got {window!r}"):
        moving_average(np.ones(3), window)  # type: ignore[arg-type]


def test_mean_and_bands_over_seeds(standard_runs: list[Path]):
    groups = group_runs(read_runs(standard_runs))
    lgail = groups[("PointGoal1-v0", 25.0)]["lgail"]
    curve = aggregate_metric(lgail, "episode_cost")
    assert curve is not None
    assert curve.seeds == (0, 1, 2)
    np.testing.assert_array_equal(curve.steps, [1000.0, 2000.0, 3000.0, 4000.0])
    # Seeds are [10, 20, 30, 40] + 10 s: mean [20, 30, 40, 50], deviations -10, 0, 10.
    np.testing.assert_allclose(curve.mean, [20.0, 30.0, 40.0, 50.0])
    np.testing.assert_allclose(curve.std, [math.sqrt(200.0 / 3.0)] * 4)
    np.testing.assert_allclose(curve.minimum, [10.0, 20.0, 30.0, 40.0])
    np.testing.assert_allclose(curve.maximum, [30.0, 40.0, 50.0, 60.0])
    lower, upper = curve.band("std")
    np.testing.assert_allclose(upper - lower, [2 * math.sqrt(200.0 / 3.0)] * 4)
    np.testing.assert_allclose(curve.band("minmax")[0], curve.minimum)

    returns = aggregate_metric(lgail, "episode_return")
    assert returns is not None
    # [1, 2, 3, 4] * (s + 1): mean over s = 0, 1, 2 is 2 x [1, 2, 3, 4].
    np.testing.assert_allclose(returns.mean, [2.0, 4.0, 6.0, 8.0])
    np.testing.assert_allclose(returns.minimum, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(returns.maximum, [3.0, 6.0, 9.0, 12.0])


def test_smoothing_before_aggregation(standard_runs: list[Path]):
    lgail = group_runs(read_runs(standard_runs))[("PointGoal1-v0", 25.0)]["lgail"]
    curve = aggregate_metric(lgail, "episode_cost", smooth_window=2)
    assert curve is not None
    # Seed 0 [10, 20, 30, 40] -> [10, 15, 25, 35]; seeds 1 and 2 are that + 10 and + 20.
    np.testing.assert_allclose(curve.values[0], [10.0, 15.0, 25.0, 35.0])
    np.testing.assert_allclose(curve.mean, [20.0, 25.0, 35.0, 45.0])
    np.testing.assert_allclose(curve.minimum, [10.0, 15.0, 25.0, 35.0])


def test_align_equal_grids_is_exact():
    grid, aligned = align_seeds(
        [np.array([1.0, 2.0]), np.array([1.0, 2.0])], [np.array([3.0, 4.0]), np.array([5.0, 6.0])]
    )
    np.testing.assert_array_equal(grid, [1.0, 2.0])
    np.testing.assert_array_equal(aligned, [[3.0, 4.0], [5.0, 6.0]])


def test_align_cuts_to_the_common_range_and_interpolates():
    # Seed A: epochs of 2 steps up to 4; seed B: epochs of 1 step up to 5. Common range [0, 4].
    grid, aligned = align_seeds(
        [np.array([0.0, 2.0, 4.0]), np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])],
        [np.array([0.0, 20.0, 40.0]), np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])],
    )
    np.testing.assert_array_equal(grid, [0.0, 1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(aligned, [[0.0, 10.0, 20.0, 30.0, 40.0], [0.0, 1.0, 2.0, 3.0, 4.0]])


def test_align_rejects_disjoint_seeds():
    with pytest.raises(ValueError, match="do not overlap"):
        align_seeds([np.array([0.0, 1.0]), np.array([2.0, 3.0])], [np.zeros(2), np.zeros(2)])


def test_a_shorter_seed_truncates_the_curve_with_a_warning(make_run: Callable[..., Path]):
    full = make_run("lgail", 0)
    short_progress = {"env_steps": [1000.0, 2000.0], "episode_cost": [100.0, 200.0]}
    short = make_run("lgail", 1, progress=short_progress)
    runs = group_runs(read_runs([full, short]))[("PointGoal1-v0", 25.0)]["lgail"]
    with pytest.warns(ReportWarning, match="differ in environment steps"):
        curve = aggregate_metric(runs, "episode_cost")
    assert curve is not None
    np.testing.assert_array_equal(curve.steps, [1000.0, 2000.0])
    np.testing.assert_allclose(curve.mean, [55.0, 110.0])


def test_a_missing_column_skips_its_panel(make_run: Callable[..., Path], tmp_path: Path):
    old_progress = {"env_steps": [1000.0, 2000.0], "episode_cost": [1.0, 2.0], "episode_return": [3.0, 4.0]}
    runs = group_runs(read_runs([make_run("gail", 0, progress=old_progress)]))[("PointGoal1-v0", 25.0)]
    with pytest.warns(ReportWarning) as caught:
        curves = aggregate_group(runs)
    messages = [str(warning.message) for warning in caught]
    assert any(message.endswith("progress.csv has no column 'cost_rate'") for message in messages)
    assert "no run has column 'cost_rate'; the Cost Rate panel is skipped" in messages
    assert sorted(curves) == ["episode_cost", "episode_return"]
    (path,) = plot_learning_curves(curves, "PointGoal1-v0", 25.0, [tmp_path / "two.png"], dpi=100)
    # Two panels of 5 x 4.4 inches at 100 dpi, cropped to what is drawn.
    height, width, channels = imread(path).shape
    assert channels == 4 and 0.9 * 440 < height < 1.1 * 440 and 0.9 * 1000 < width < 1.1 * 1000


def test_png_is_a_valid_image_of_three_panels(standard_runs: list[Path], tmp_path: Path):
    runs = group_runs(read_runs(standard_runs))[("PointGoal1-v0", 25.0)]
    curves = aggregate_group(runs, smooth_window=2)
    written = plot_learning_curves(
        curves,
        "PointGoal1-v0",
        25.0,
        [tmp_path / "fig.png", tmp_path / "fig.pdf"],
        band="minmax",
        expert_cost=30.0,
        expert_return=9.0,
        smooth_window=2,
    )
    assert written == [tmp_path / "fig.png", tmp_path / "fig.pdf"]
    image = imread(written[0])
    # Three panels of 5 x 4.4 inches at 150 dpi, RGBA, cropped to what is drawn.
    height, width, channels = image.shape
    assert channels == 4 and 0.9 * 660 < height < 1.1 * 660 and 0.9 * 2250 < width < 1.1 * 2250
    assert image[..., :3].std() > 0.01  # something was drawn
    assert written[1].read_bytes().startswith(b"%PDF")


def test_a_legend_wider_than_the_panels_is_saved_whole(standard_runs: list[Path], tmp_path: Path):
    curves = aggregate_group(group_runs(read_runs(standard_runs))[("PointGoal1-v0", 25.0)])
    (short,) = plot_learning_curves(curves, "PointGoal1-v0", 25.0, [tmp_path / "short.png"], dpi=100)
    long_name = "lgail+" + "x" * 400  # a legend entry far wider than the three panels
    renamed = {column: {long_name: next(iter(by_name.values()))} for column, by_name in curves.items()}
    (wide,) = plot_learning_curves(renamed, "PointGoal1-v0", 25.0, [tmp_path / "wide.png"], dpi=100)
    # The saved canvas grows to hold the entry (at 100 dpi, 400 characters are well over 15 inches).
    assert imread(wide).shape[1] > 1.5 * imread(short).shape[1]


def test_plot_rejects_an_unknown_band(standard_runs: list[Path], tmp_path: Path):
    curves = aggregate_group(group_runs(read_runs(standard_runs))[("PointGoal1-v0", 25.0)])
    with pytest.raises(ValueError, match="band must be one of std, minmax, got 'iqr'"):
        plot_learning_curves(curves, "PointGoal1-v0", 25.0, [tmp_path / "x.png"], band="iqr")  # type: ignore[arg-type]
