"""Hand-made run directories for the report tests.

The standard set is 2 algorithms x 3 seeds on PointGoal1-v0 with d0 = 25, 4 epochs of 1000 steps:

    LGAIL seed s: episode_cost = [10, 20, 30, 40] + 10 s, cost_rate = [0.01, 0.02, 0.03, 0.04] + 0.01 s,
                  episode_return = [1, 2, 3, 4] * (s + 1)
    GAIL  seed s: episode_cost = [50, 50, 50, 50] + 10 s, cost_rate = 0.05, episode_return = 5

    evaluation.json, LGAIL: cost_mean 20/22/24, cost_std 2, return_mean 10/12/14, return_std 1,
                            cost_rate 0.02/0.03/0.04, fraction_within_limit 0.6/0.7/0.8, 10 episodes
                    GAIL:   cost_mean 40/50/60, cost_std 0, return_mean 8, return_std 3,
                            cost_rate 0.1, fraction_within_limit 0.1/0.2/0.3, 10 episodes
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest

STEPS = [1000.0, 2000.0, 3000.0, 4000.0]

EVALUATIONS = {
    "lgail": [
        {"cost_mean": 20.0, "cost_std": 2.0, "return_mean": 10.0, "return_std": 1.0, "cost_rate": 0.02,
         "fraction_within_limit": 0.6},
        {"cost_mean": 22.0, "cost_std": 2.0, "return_mean": 12.0, "return_std": 1.0, "cost_rate": 0.03,
         "fraction_within_limit": 0.7},
        {"cost_mean": 24.0, "cost_std": 2.0, "return_mean": 14.0, "return_std": 1.0, "cost_rate": 0.04,
         "fraction_within_limit": 0.8},
    ],
    "gail": [
        {"cost_mean": 40.0, "cost_std": 0.0, "return_mean": 8.0, "return_std": 3.0, "cost_rate": 0.1,
         "fraction_within_limit": 0.1},
        {"cost_mean": 50.0, "cost_std": 0.0, "return_mean": 8.0, "return_std": 3.0, "cost_rate": 0.1,
         "fraction_within_limit": 0.2},
        {"cost_mean": 60.0, "cost_std": 0.0, "return_mean": 8.0, "return_std": 3.0, "cost_rate": 0.1,
         "fraction_within_limit": 0.3},
    ],
}  # fmt: skip


def write_progress(path: Path, columns: Mapping[str, Sequence[float]]) -> None:
    """A ``progress.csv`` like the trainer's: a header, then one row per epoch."""
    names = list(columns)
    length = len(next(iter(columns.values())))
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(names)
        for row in range(length):
            writer.writerow([columns[name][row] for name in names])


def standard_progress(algorithm: str, seed: int) -> dict[str, list[float]]:
    if algorithm == "lgail":
        cost = [value + 10.0 * seed for value in (10.0, 20.0, 30.0, 40.0)]
        rate = [value + 0.01 * seed for value in (0.01, 0.02, 0.03, 0.04)]
        returns = [value * (seed + 1) for value in (1.0, 2.0, 3.0, 4.0)]
    else:
        cost = [50.0 + 10.0 * seed] * 4
        rate = [0.05] * 4
        returns = [5.0] * 4
    return {
        "epoch": [1.0, 2.0, 3.0, 4.0],
        "env_steps": list(STEPS),
        "episode_return": returns,
        "episode_cost": cost,
        "episode_length": [1000.0] * 4,
        "episodes": [1.0] * 4,
        "cost_rate": rate,
        "multiplier": [1.0] * 4,
        "some_future_column": [7.0] * 4,
    }


def make_run_directory(
    root: Path,
    algorithm: str,
    seed: int,
    env_id: str = "PointGoal1-v0",
    cost_limit: float = 25.0,
    progress: Mapping[str, Sequence[float]] | None = None,
    evaluation: Mapping[str, Any] | None = None,
    finished: bool = True,
) -> Path:
    """An imitation run directory (imitation.json + the generator's config.json, as the trainer writes)."""
    directory = root / f"{env_id}-{algorithm}-d{cost_limit:g}-seed{seed}"
    directory.mkdir(parents=True)
    generator = {"algorithm": "trpo-lag", "env_id": env_id, "cost_limit": cost_limit, "seed": seed, "total_steps": 4000}
    (directory / "imitation.json").write_text(
        json.dumps({"algorithm": algorithm, "data_path": "experts.h5", "generator": generator})
    )
    (directory / "config.json").write_text(json.dumps(generator))
    write_progress(directory / "progress.csv", progress if progress is not None else standard_progress(algorithm, seed))
    if finished:
        record = evaluation if evaluation is not None else EVALUATIONS[algorithm][seed]
        full = {
            "algorithm": algorithm,
            "env_id": env_id,
            "cost_limit": cost_limit,
            "seed": seed,
            "episodes": 10.0,
            "expert_trajectories": 15,
            "total_env_steps": 4000,
            "finished": True,
            **record,
        }
        (directory / "evaluation.json").write_text(json.dumps(full))
    return directory


@pytest.fixture
def make_run(tmp_path: Path) -> Callable[..., Path]:
    """``make_run(algorithm, seed, **options)`` -> a run directory under ``tmp_path/runs``."""

    def make(algorithm: str, seed: int, **options: Any) -> Path:
        return make_run_directory(tmp_path / "runs", algorithm, seed, **options)

    return make


@pytest.fixture
def standard_runs(make_run: Callable[..., Path]) -> list[Path]:
    """The 2 algorithms x 3 seeds of the module docstring, GAIL first (the report reorders them)."""
    return [make_run(algorithm, seed) for algorithm in ("gail", "lgail") for seed in range(3)]
