"""Peak memory and epoch time of an imitation run on 1.5 million expert pairs (docs/performance.md, "Memory").

Builds a 1500-trajectory PointGoal1 dataset by repeating the safe trajectories of a 45-trajectory mixture
(the size of the paper's largest Fig. 10 set; only its size matters here), then trains on it and on the
mixture itself, side by side so that both see the same load, and records each run's peak RSS (the
child's ``ru_maxrss``) and median epoch time:

- ``gail`` (behaviour-cloned start; ``--bc-epochs 1``: cloning holds the same arrays for 1 epoch as for 20)
  gives the peak;
- ``gail-paper`` (random start) gives the epoch times, the clone's minutes kept out of the comparison.

    python benchmarks/expert_pairs_memory.py MIXTURE.h5 [--work DIR] [--out OUT]

OUT defaults to ``benchmarks/results/performance/expert_pairs_memory.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import subprocess
import sys
from pathlib import Path

from safeil.algos.runs import read_progress, write_json_atomic
from safeil.data.format import read_dataset, write_dataset

ROOT = Path(__file__).resolve().parents[1]
TRAJECTORIES = 1500
SAFE_COST = 25.0  # PointGoal1's d0 (Table 3): the mixture's safe trajectories
STEPS = 60_000  # 6 epochs of 10,000 steps


def large_dataset(mixture: Path, out: Path) -> int:
    """Write ``TRAJECTORIES`` trajectories (the mixture's safe ones, repeated) to ``out``; return its pairs."""
    source = read_dataset(mixture)
    safe = [trajectory for trajectory in source.trajectories if trajectory.episode_cost <= SAFE_COST]
    repeated = (safe * (TRAJECTORIES // len(safe) + 1))[:TRAJECTORIES]
    write_dataset(dataclasses.replace(source, trajectories=tuple(repeated)), out)
    return sum(trajectory.length for trajectory in repeated)


def _peak_command(arguments: list[str]) -> list[str]:
    """``arguments`` run by a Python that prints its child's peak RSS in KiB on its last line."""
    script = (
        "import resource, subprocess, sys; status = subprocess.call(sys.argv[1:]); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(status)"
    )
    return [sys.executable, "-c", script, *arguments]


def side_by_side(algorithm: str, datasets: dict[str, Path], work: Path) -> dict[str, dict[str, float]]:
    """Train ``algorithm`` on each dataset at once; each run's peak RSS and median epoch time."""
    processes = {}
    for name, data in datasets.items():
        out = work / f"{algorithm}-{name}"
        command = [
            sys.executable, "-m", "safeil.cli", "train", "--algo", algorithm, "--data", str(data),
            "--steps", str(STEPS), "--eval-episodes", "2", "--out", str(out), "--no-progress", "--no-tensorboard",
        ]  # fmt: skip
        if algorithm == "gail":
            command += ["--bc-epochs", "1"]
        processes[name] = (subprocess.Popen(_peak_command(command), stdout=subprocess.PIPE, text=True), out)
    results = {}
    for name, (process, out) in processes.items():
        output, _ = process.communicate()
        if process.returncode:
            raise SystemExit(f"{algorithm} on {name} failed (exit {process.returncode})")
        epochs = [row["time_epoch"] for row in read_progress(out)]
        results[name] = {
            "peak_rss_gib": int(output.strip().splitlines()[-1]) / 1024**2,
            "median_epoch_s": statistics.median(epochs),
        }
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mixture", type=Path, help="a 45-trajectory PointGoal1 mixture (safeil data build)")
    parser.add_argument("--work", type=Path, default=Path("runs/expert-pairs-memory"), help="runs and the dataset")
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "performance" / "expert_pairs_memory.json"
    )
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    large = args.work / "large.h5"
    pairs = large_dataset(args.mixture, large)
    datasets = {"mixture": args.mixture, "large": large}
    clone, paper = side_by_side("gail", datasets, args.work), side_by_side("gail-paper", datasets, args.work)
    record = {
        "large_pairs": pairs,
        "mixture_pairs": read_dataset(args.mixture).num_steps,
        "gail": clone,
        "gail-paper": paper,
        "epoch_time_ratio": paper["large"]["median_epoch_s"] / paper["mixture"]["median_epoch_s"],
        "peak_rss_gib": max(clone["large"]["peak_rss_gib"], paper["large"]["peak_rss_gib"]),
    }
    write_json_atomic(args.out, record)
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
