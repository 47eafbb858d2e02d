"""``safeil report --sweep``: the paper's Fig. 4, one algorithm at several cost limits."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from safeil.commands import report
from safeil.report.runs import read_runs
from safeil.report.sweep import group_by_cost_limit, sweep_markdown_table
from safeil.report.tables import summarize_evaluations


def run_report(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="safeil")
    report.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["report", *argv])
    return int(args.handler(args))


def evaluation(cost: float) -> dict[str, float]:
    return {"cost_mean": cost, "cost_std": 5.0, "return_mean": 15.0, "return_std": 2.0, "cost_rate": 0.03,
            "fraction_within_limit": 0.5}  # fmt: skip


@pytest.fixture
def sweep_runs(make_run: Callable[..., Path]) -> list[Path]:
    """LGAIL at d0 = 70, 10, 30 (given out of order); d0 = 30 has two seeds with final costs 31 and 35."""
    return [
        make_run("lgail", 0, cost_limit=70.0, evaluation=evaluation(60.0)),
        make_run("lgail", 0, cost_limit=10.0, evaluation=evaluation(11.5)),
        make_run("lgail", 1, cost_limit=30.0, evaluation=evaluation(35.0)),
        make_run("lgail", 0, cost_limit=30.0, evaluation=evaluation(31.0)),
    ]


def test_runs_group_by_environment_and_algorithm_then_by_limit(sweep_runs: list[Path], make_run):
    groups = group_by_cost_limit(read_runs([*sweep_runs, make_run("gail", 2, cost_limit=30.0)]))
    assert list(groups) == [("PointGoal1-v0", "gail"), ("PointGoal1-v0", "lgail")]
    by_limit = groups[("PointGoal1-v0", "lgail")]
    assert list(by_limit) == [10.0, 30.0, 70.0]
    assert [run.seed for run in by_limit[30.0]] == [0, 1]


def test_table_checks_each_cost_against_its_limit_plus_ten_percent():
    summaries = {
        limit: summarize_evaluations("lgail", [{**evaluation(cost), "episodes": 30.0} for cost in costs])
        for limit, costs in {10.0: [11.0], 30.0: [31.0, 35.0], 70.0: [60.0]}.items()
    }
    table = sweep_markdown_table("PointGoal1-v0", "lgail", summaries, tolerance=0.1)
    # 11 <= 11 (the bound itself passes); mean 33 <= 33; 60 <= 77.
    assert "| 10 | 11.0 ± 0.0 | yes (<= 11) |" in table
    assert "| 30 | 33.0 ± 2.0 | yes (<= 33) | 15.0 ± 0.0 | 0.030 | 50.0% | 2 |" in table
    assert "| 70 | 60.0 ± 0.0 | yes (<= 77) |" in table
    strict = sweep_markdown_table("PointGoal1-v0", "lgail", summaries, tolerance=0.0)
    assert "| 10 | 11.0 ± 0.0 | no (<= 10) |" in strict and "| 30 | 33.0 ± 2.0 | no (<= 30) |" in strict
    with pytest.raises(ValueError, match="tolerance must be >= 0"):
        sweep_markdown_table("PointGoal1-v0", "lgail", summaries, tolerance=-0.1)


def test_sweep_report_writes_one_figure_and_table(sweep_runs: list[Path], tmp_path: Path, capsys):
    out = tmp_path / "out"
    assert run_report([*map(str, sweep_runs), "--sweep", "--out", str(out)]) == 0
    assert sorted(path.name for path in out.iterdir()) == [
        "PointGoal1-v0_lgail_sweep_curves.png",
        "PointGoal1-v0_lgail_sweep_table.md",
    ]
    table = (out / "PointGoal1-v0_lgail_sweep_table.md").read_text()
    assert "| 10 | 11.5 ± 0.0 | no (<= 11) |" in table
    assert table in capsys.readouterr().out
    image = imread(out / "PointGoal1-v0_lgail_sweep_curves.png")
    assert 0.9 * 2250 < image.shape[1] < 1.1 * 2250 and np.ptp(image[..., :3]) > 0
