"""``safeil report`` end to end on hand-made run directories."""

from __future__ import annotations

import argparse
import json
import sys
import types
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from safeil.commands import report
from safeil.report.curves import plot_learning_curves


def run_report(argv: Sequence[str]) -> int:
    """The ``report`` subcommand alone, registered as ``safeil.cli.main`` registers it."""
    parser = argparse.ArgumentParser(prog="safeil")
    report.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["report", *argv])
    return int(args.handler(args))


def test_through_the_cli(standard_runs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    from safeil.cli import main

    out = tmp_path / "reports"
    assert main(["report", *map(str, standard_runs), "--out", str(out), "--smooth", "2"]) == 0
    printed = capsys.readouterr().out
    table = (out / "PointGoal1-v0_d25_table.md").read_text()
    assert table in printed
    assert "| Cost | 22.0 ± 1.6 | 50.0 ± 8.2 † |" in table
    assert f"wrote {out / 'PointGoal1-v0_d25_curves.png'}" in printed
    height, width, _ = imread(out / "PointGoal1-v0_d25_curves.png").shape
    assert 0.9 * 660 < height < 1.1 * 660 and 0.9 * 2250 < width < 1.1 * 2250  # three 5 x 4.4-inch panels


def test_one_figure_and_table_per_environment_and_limit(
    make_run: Callable[..., Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    directories = [make_run("lgail", 0), make_run("lgail", 0, cost_limit=10.0), make_run("gail", 1, env_id="Car-v0")]
    out = tmp_path / "out"
    assert run_report([*map(str, directories), "--out", str(out), "--pdf"]) == 0
    assert sorted(path.name for path in out.iterdir()) == [
        "Car-v0_d25_curves.pdf",
        "Car-v0_d25_curves.png",
        "Car-v0_d25_table.md",
        "PointGoal1-v0_d10_curves.pdf",
        "PointGoal1-v0_d10_curves.png",
        "PointGoal1-v0_d10_table.md",
        "PointGoal1-v0_d25_curves.pdf",
        "PointGoal1-v0_d25_curves.png",
        "PointGoal1-v0_d25_table.md",
    ]
    # The d0 = 10 table holds LGAIL seed 0 only: cost 20 > 10 is marked.
    assert "| Cost | 20.0 ± 0.0 † |" in (out / "PointGoal1-v0_d10_table.md").read_text()


def test_unfinished_runs_are_listed_and_excluded(
    standard_runs: list[Path], make_run: Callable[..., Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    unfinished = make_run("gail", 3, finished=False)
    out = tmp_path / "out"
    assert run_report([*map(str, standard_runs), str(unfinished), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert f"warning: {unfinished} has no evaluation.json" in captured.err
    table = (out / "PointGoal1-v0_d25_table.md").read_text()
    assert "| seeds | 3 | 3 |" in table
    assert "| Cost | 22.0 ± 1.6 | 50.0 ± 8.2 † |" in table
    assert f"- `{unfinished}`" in table


def test_missing_run_directory_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    from safeil.cli import main

    missing = tmp_path / "nowhere"
    assert main(["report", str(missing), "--out", str(tmp_path / "out")]) == 2
    assert f"run directory {missing} does not exist" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_bad_smoothing_is_refused(standard_runs: list[Path], capsys: pytest.CaptureFixture[str]):
    with pytest.raises(SystemExit):
        run_report([str(standard_runs[0]), "--smooth", "0"])
    assert "must be an integer >= 1, got 0" in capsys.readouterr().err


class FakeDataset:
    env_id = "PointGoal1-v0"

    def episode_costs(self) -> np.ndarray:
        return np.array([10.0, 20.0, 60.0])

    def episode_returns(self) -> np.ndarray:
        return np.array([1.0, 2.0, 6.0])


@pytest.fixture
def expert_spy(monkeypatch: pytest.MonkeyPatch) -> tuple[list[Path], list[tuple[object, object]]]:
    """``(read_paths, drawn)``: the datasets read (a FakeDataset each) and the expert lines each figure got."""
    fake = types.ModuleType("safeil.data.format")
    read_paths: list[Path] = []
    fake.read_dataset = lambda path: read_paths.append(Path(path)) or FakeDataset()  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "safeil.data.format", fake)
    drawn: list[tuple[object, object]] = []

    def spy(*args: object, **kwargs: object) -> list[Path]:
        drawn.append((kwargs["expert_cost"], kwargs["expert_return"]))
        return plot_learning_curves(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(report, "plot_learning_curves", spy)
    return read_paths, drawn


def test_expert_levels_from_a_dataset(
    standard_runs: list[Path], tmp_path: Path, expert_spy: tuple[list[Path], list[tuple[object, object]]]
):
    read_paths, drawn = expert_spy
    data = tmp_path / "experts.h5"
    arguments = [*map(str, standard_runs), "--out", str(tmp_path / "out"), "--expert-data", str(data)]
    assert run_report([*arguments, "--expert-return", "9.5"]) == 0
    assert read_paths == [data]
    # Mean of [10, 20, 60] is 30; the explicit --expert-return wins over the data's 3.
    assert drawn == [(30.0, 9.5)]


def test_expert_lines_default_to_the_dataset_the_runs_recorded(
    standard_runs: list[Path],
    tmp_path: Path,
    expert_spy: tuple[list[Path], list[tuple[object, object]]],
    capsys: pytest.CaptureFixture[str],
):
    read_paths, drawn = expert_spy
    arguments = [*map(str, standard_runs), "--out", str(tmp_path / "out")]
    # The fixtures record data_path "experts.h5", which is not here: no lines, and a warning that says so.
    assert run_report(arguments) == 0
    assert drawn == [(None, None)] and read_paths == []
    assert "the runs' expert dataset experts.h5 is not on this machine" in capsys.readouterr().err
    data = tmp_path / "experts.h5"
    data.write_bytes(b"")  # the fake reader never opens it
    for run in standard_runs:
        record = json.loads((run / "imitation.json").read_text())
        (run / "imitation.json").write_text(json.dumps({**record, "data_path": str(data)}))
    assert run_report(arguments) == 0
    assert read_paths == [data] and drawn[-1] == (30.0, 3.0)  # the FakeDataset's means
    # Two recorded datasets: no guess.
    record = json.loads((standard_runs[0] / "imitation.json").read_text())
    (standard_runs[0] / "imitation.json").write_text(json.dumps({**record, "data_path": str(tmp_path / "b.h5")}))
    assert run_report(arguments) == 0
    assert drawn[-1] == (None, None)
    assert "the runs recorded 2 expert datasets; no expert lines (give --expert-data)" in capsys.readouterr().err


def test_every_option_has_help():
    parser = argparse.ArgumentParser()
    report.register(parser.add_subparsers())
    subparser = next(action for action in parser._actions if isinstance(action, argparse._SubParsersAction)).choices[
        "report"
    ]
    for action in subparser._actions:
        if not isinstance(action, argparse._HelpAction):
            assert action.help, f"{action.dest} has no help"


def test_file_stem():
    assert report.file_stem("PointGoal1-v0", 25.0) == "PointGoal1-v0_d25"
    assert report.file_stem("Car Goal/1", 12.5) == "Car_Goal_1_d12.5"
