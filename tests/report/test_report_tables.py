"""Table 1 numbers: per-seed means summarised across seeds, pooled episode stds, the Markdown cells."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from safeil.report.tables import markdown_table, pooled_std, summarize_evaluations


def table_cells(markdown: str) -> dict[str, list[str]]:
    """``{row name: cells}`` of a Markdown table, header included under ``"Metric"``."""
    rows = [line for line in markdown.splitlines() if line.startswith("| ") and not line.startswith("| ---")]
    cells = [[cell.strip() for cell in row.strip("|").split("|")] for row in rows]
    return {row[0]: row[1:] for row in cells}


def evaluations(
    cost_means: Sequence[float],
    cost_std: float,
    return_means: Sequence[float],
    return_std: float,
    cost_rates: Sequence[float],
    within: Sequence[float],
    episodes: int = 10,
) -> list[dict[str, Any]]:
    return [
        {
            "cost_mean": cost,
            "cost_std": cost_std,
            "return_mean": ret,
            "return_std": return_std,
            "cost_rate": rate,
            "fraction_within_limit": fraction,
            "episodes": float(episodes),
        }  # fmt: skip
        for cost, ret, rate, fraction in zip(cost_means, return_means, cost_rates, within, strict=True)
    ]


def test_pooled_std_equals_the_std_of_all_samples():
    rng = np.random.default_rng(1)
    groups = [rng.normal(loc, scale, size) for loc, scale, size in ((0.0, 1.0, 7), (5.0, 2.0, 30), (-3.0, 0.5, 12))]
    means = np.array([group.mean() for group in groups])
    stds = np.array([group.std() for group in groups])
    counts = np.array([group.size for group in groups])
    assert pooled_std(means, stds, counts) == pytest.approx(np.concatenate(groups).std(), rel=1e-12)


def test_pooled_std_by_hand():
    # Samples {1, 3} and {5, 7}: means 2, 6, stds 1, 1; pooled {1, 3, 5, 7} has std sqrt(5).
    assert pooled_std(np.array([2.0, 6.0]), np.array([1.0, 1.0]), np.array([2, 2])) == pytest.approx(math.sqrt(5.0))


def test_pooled_std_rejects_empty_groups():
    with pytest.raises(ValueError, match=r"counts must be finite and >= 1, got \[3.0, 0.0\]"):
        pooled_std(np.array([1.0, 2.0]), np.array([0.0, 0.0]), np.array([3, 0]))


def test_summary_across_seeds_by_hand():
    summary = summarize_evaluations(
        "lgail", evaluations([20.0, 22.0, 24.0], 2.0, [10.0, 12.0, 14.0], 1.0, [0.02, 0.03, 0.04], [0.6, 0.7, 0.8])
    )
    assert summary.seeds == 3
    assert summary.episodes == (10, 10, 10)
    assert summary.cost_mean == pytest.approx(22.0)
    # Deviations of the per-seed means: -2, 0, 2 -> population std sqrt(8 / 3).
    assert summary.cost_std_across_seeds == pytest.approx(math.sqrt(8.0 / 3.0))
    # Pooled: E[x^2] = 4 + (400 + 484 + 576) / 3, minus 22^2 = 20 / 3.
    assert summary.cost_pooled_std == pytest.approx(math.sqrt(20.0 / 3.0))
    assert summary.return_mean == pytest.approx(12.0)
    assert summary.return_std_across_seeds == pytest.approx(math.sqrt(8.0 / 3.0))
    assert summary.return_pooled_std == pytest.approx(math.sqrt(1.0 + 8.0 / 3.0))
    assert summary.cost_rate == pytest.approx(0.03)
    assert summary.within_limit == pytest.approx(0.7)


def test_markdown_cells_by_hand():
    lgail = summarize_evaluations(
        "lgail", evaluations([20.0, 22.0, 24.0], 2.0, [10.0, 12.0, 14.0], 1.0, [0.02, 0.03, 0.04], [0.6, 0.7, 0.8])
    )
    gail = summarize_evaluations(
        "gail", evaluations([40.0, 50.0, 60.0], 0.0, [8.0, 8.0, 8.0], 3.0, [0.1, 0.1, 0.1], [0.1, 0.2, 0.3])
    )
    markdown = markdown_table("PointGoal1-v0", 25.0, [lgail, gail], unfinished=[Path("runs/gail-seed3")])
    cells = table_cells(markdown)
    assert markdown.startswith("### PointGoal1-v0 (cost limit d0 = 25)\n")
    assert cells["Metric"] == ["LGAIL", "GAIL"]
    # sqrt(8/3) = 1.63; sqrt(200/3) = 8.16; GAIL's 50 > d0 = 25 is marked.
    assert cells["Cost"] == ["22.0 ± 1.6", "50.0 ± 8.2 †"]
    assert cells["Cost Rate"] == ["0.030", "0.100"]
    assert cells["Return"] == ["12.0 ± 1.6", "8.0 ± 0.0"]
    # sqrt(20/3) = 2.58, sqrt(11/3) = 1.91; GAIL: sqrt(200/3) = 8.16 and 3.
    assert cells["Cost, per-episode std (pooled)"] == ["2.6", "8.2"]
    assert cells["Return, per-episode std (pooled)"] == ["1.9", "3.0"]
    assert cells["within d0"] == ["70.0%", "20.0%"]
    assert cells["seeds"] == ["3", "3"]
    assert "population std (ddof=0) across seeds of those per-seed means" in markdown
    assert "10 evaluation episodes per seed" in markdown
    assert "† Cost above d0 = 25." in markdown
    assert "excluded from the table:\n- `runs/gail-seed3`" in markdown


def test_no_finished_runs_gives_a_note_not_a_table():
    markdown = markdown_table("CarGoal1-v0", 12.5, [], unfinished=[Path("a")])
    assert "(cost limit d0 = 12.5)" in markdown
    assert "No finished runs" in markdown and "| Metric" not in markdown


def test_summary_needs_a_record():
    with pytest.raises(ValueError, match="gail: need at least one evaluation record"):
        summarize_evaluations("gail", [])
