"""Helpers shared by the fault-injection tests: the toy expert run they train, and its progress rows."""

from __future__ import annotations

import sys
from pathlib import Path

from safeil.algos.runs import read_progress

# ``safeil expert train`` on the toy task, small networks, 400-step epochs of 4 environments.
TOY_TRAIN = ["expert", "train", "--env", "toy", "--cost-limit", "1", "--num-envs", "4", "--hidden-sizes", "16,16",
             "--steps-per-epoch", "400", "--no-progress", "--no-tensorboard"]  # fmt: skip


def toy_train_command(out: Path, steps: int, *extra: str) -> list[str]:
    """The command line of a toy expert run of ``steps`` steps in ``out``, as a separate process."""
    return [sys.executable, "-m", "safeil.cli", *TOY_TRAIN, "--steps", str(steps), "--out", str(out), *extra]


def progress_without_timings(directory: Path) -> list[dict[str, float]]:
    """``progress.csv`` rows without the wall-clock columns, which differ between identical runs."""
    return [
        {key: value for key, value in row.items() if not key.startswith("time_") and key != "steps_per_second"}
        for row in read_progress(directory)
    ]
