"""Environment steps per hour of ``safeil sweep`` with one worker and with two (docs/performance.md).

Runs the LGAIL grid of ``benchmarks/campaigns/throughput.toml`` (3e5 steps per run on PointGoal1's
shipped mixture) twice on the same N seeds (``--runs N``, default 4: seeds 0-3), each time into fresh
roots: ``--jobs 1``, one run after the other, and ``--jobs 2``, two side by side. Each sweep's wall time
(Ray's start and stop included) gives its steps per hour; the ratio is the speed-up of two workers over
one. The shipped mixture is built before the clock starts.

    python benchmarks/sweep_throughput.py [--runs 4] [--out OUT]

OUT defaults to ``benchmarks/results/performance/sweep_throughput.json``, the record docs/performance.md cites.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = ROOT / "benchmarks" / "campaigns" / "throughput.toml"
STEPS_PER_RUN = 300_000


def campaign_copy(directory: Path, seeds: list[int]) -> Path:
    """The throughput campaign with its roots inside ``directory`` and its grid on ``seeds`` (written there)."""
    text = CAMPAIGN.read_text()
    document = tomllib.loads(text)
    text = text.replace(f'runs = "{document["campaign"]["runs"]}"', 'runs = "runs"')
    text = text.replace(f'records = "{document["campaign"]["records"]}"', 'records = "records"')
    listed = "seed = [" + ", ".join(str(seed) for seed in document["grids"]["lgail"]["matrix"]["seed"]) + "]"
    if listed not in text:
        raise SystemExit(f"{CAMPAIGN}: expected its lgail grid's seeds written as {listed!r}")
    text = text.replace(listed, "seed = [" + ", ".join(str(seed) for seed in seeds) + "]")
    shutil.rmtree(directory, ignore_errors=True)
    directory.mkdir(parents=True)
    path = directory / "campaign.toml"
    path.write_text(text)
    return path


def timed_sweep(directory: Path, workers: int, seeds: list[int]) -> float:
    campaign = campaign_copy(directory, seeds)
    command = [sys.executable, "-m", "safeil.cli", "sweep", campaign.name, "--jobs", str(workers), "--no-progress"]
    started = time.perf_counter()
    subprocess.run(command, cwd=directory, check=True)
    return time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "performance" / "sweep_throughput.json"
    )
    parser.add_argument("--scratch", type=Path, default=ROOT / "runs" / "throughput", help="where the runs go")
    parser.add_argument("--runs", type=int, default=4, help="runs of each sweep (seeds 0 to N-1)")
    args = parser.parse_args()
    from safeil.data.shipped import default_dataset

    default_dataset("PointGoal1-v0")  # built (or found) before timing
    results = {}
    seeds = list(range(args.runs))
    for workers in (1, 2):
        seconds = timed_sweep(args.scratch / f"jobs{workers}", workers, seeds)
        steps = STEPS_PER_RUN * len(seeds)
        results[f"jobs{workers}"] = {
            "workers": workers, "runs": len(seeds), "environment_steps": steps, "wall_seconds": round(seconds, 1),
            "steps_per_hour": round(steps / seconds * 3600),
        }  # fmt: skip
        print(f"--jobs {workers}: {len(seeds)} runs, {steps} steps in {seconds:.0f} s", flush=True)
    ratio = results["jobs2"]["steps_per_hour"] / results["jobs1"]["steps_per_hour"]
    record = {"campaign": str(CAMPAIGN.relative_to(ROOT)), **results, "speedup_two_workers": round(ratio, 3)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"two workers: {ratio:.2f}x the steps per hour of one (target >= 1.8); wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
