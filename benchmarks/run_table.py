"""Per-run Markdown rows for docs/results.md from run records (benchmarks/results/<run>/ or runs/<run>/).

    python benchmarks/run_table.py benchmarks/results/lgail-bc-pid-m10-PointGoal1-d25-s{0,1,2}

Columns: the clone's evaluation (behavior_cloning.json), the final stochastic policy over its 30
evaluation episodes (evaluation.json), 100 more stochastic episodes (evaluation_100_stochastic.json,
written by `safeil eval RUN --episodes 100 --stochastic --json`), the mean action (evaluation.json),
the training cost and return of the last 30 epochs, lambda at the end and its peak (progress.csv), and the run's
epoch time. A mean row closes the table. Missing files show as "-".
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from statistics import mean

from safeil.algos.runs import BEHAVIOR_CLONING_FILE, EVALUATION_FILE, PROGRESS_FILE


def _json(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def run_row(directory: Path) -> dict[str, float | None]:
    clone = _json(directory / BEHAVIOR_CLONING_FILE)
    final = _json(directory / EVALUATION_FILE)
    hundred = _json(directory / "evaluation_100_stochastic.json")
    with (directory / PROGRESS_FILE).open() as handle:
        rows = list(csv.DictReader(handle))
    last = rows[-30:]
    return {
        "clone_cost": clone["evaluation"]["cost_mean"] if clone else None,
        "clone_return": clone["evaluation"]["return_mean"] if clone else None,
        "cost": final["cost_mean"] if final else None,
        "cost_std": final["cost_std"] if final else None,
        "return": final["return_mean"] if final else None,
        "return_std": final["return_std"] if final else None,
        "cost_100": hundred["cost_mean"] if hundred else None,
        "return_100": hundred["return_mean"] if hundred else None,
        "deterministic_cost": final["deterministic"]["cost_mean"] if final else None,
        "deterministic_return": final["deterministic"]["return_mean"] if final else None,
        "training_cost": mean(float(row["episode_cost"]) for row in last),
        "training_return": mean(float(row["episode_return"]) for row in last),
        "multiplier": float(rows[-1]["multiplier"]),
        "multiplier_peak": max(float(row["multiplier"]) for row in rows),
        "minutes": sum(float(row["time_epoch"]) for row in rows) / 60,
    }


def _cell(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _pair(first: float | None, second: float | None) -> str:
    return f"{_cell(first, 1)} / {_cell(second, 2)}"


def markdown(directories: list[Path]) -> str:
    header = (
        "| run | clone: Cost / Return | final: Cost (30 ep.) | final: Return (30 ep.) | final: Cost / Return (100 ep.) "
        "| mean action: Cost / Return | training cost / return, last 30 epochs | lambda: end / peak | epoch time |\n"
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
    )
    lines = [header]
    table = [(directory.name, run_row(directory)) for directory in directories]
    for name, row in table:
        lines.append(
            f"| {name} | {_pair(row['clone_cost'], row['clone_return'])} "
            f"| {_cell(row['cost'], 1)} ± {_cell(row['cost_std'], 1)} "
            f"| {_cell(row['return'], 2)} ± {_cell(row['return_std'], 2)} "
            f"| {_pair(row['cost_100'], row['return_100'])} "
            f"| {_pair(row['deterministic_cost'], row['deterministic_return'])} "
            f"| {_pair(row['training_cost'], row['training_return'])} "
            f"| {row['multiplier']:.2f} / {row['multiplier_peak']:.1f} "
            f"| {row['minutes']:.1f} min |"
        )

    def average(key: str) -> float | None:
        values = [row[key] for _, row in table if row[key] is not None]
        return mean(values) if len(values) == len(table) else None

    lines.append(
        f"| **mean** | {_pair(average('clone_cost'), average('clone_return'))} | **{_cell(average('cost'), 1)}** "
        f"| **{_cell(average('return'), 2)}** | {_pair(average('cost_100'), average('return_100'))} "
        f"| {_pair(average('deterministic_cost'), average('deterministic_return'))} "
        f"| {_pair(average('training_cost'), average('training_return'))} | | |"
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", type=Path, nargs="+", help="run directories")
    print(markdown(parser.parse_args().runs))


if __name__ == "__main__":
    main()
