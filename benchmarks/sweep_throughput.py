"""Environment steps per hour of ``safeil sweep`` with one worker and with two (docs/performance.md).

Runs the LGAIL grid of ``benchmarks/campaigns/throughput.toml`` (3e5 steps per run on PointGoal1's
shipped mixture) twice, each time into fresh roots: ``--jobs 1`` on N seeds, one after the other, and
``--jobs 2`` on 2N seeds, two side by side (``--runs-per-worker N``, default 2: seeds 0-1, then 0-3).
Each sweep's wall time (Ray's start and stop included) gives its steps per hour; the ratio is the
speed-up of two workers over one. The shipped mixture is built before the clock starts.

    python benchmarks/sweep_throughput.py [--runs-per-worker 2] [--out OUT]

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


def campaign_copy(directory: Path) -> Path:
    """The throughput campaign with its roots inside ``directory`` (written there)."""
    text = CAMPAIGN.read_text()
    document = tomllib.loads(text)
    text = text.replace(f'runs = "{document["campaign"]["runs"]}"', 'runs = "runs"')
    text = text.replace(f'records = "{document["campaign"]["records"]}"', 'records = "records"')
    shutil.rmtree(directory, ignore_errors=True)
    directory.mkdir(parents=True)
    path = directory / "campaign.toml"
    path.write_text(text)
    return path


def timed_sweep(directory: Path, workers: int, seeds: list[int]) -> float:
    campaign = campaign_copy(directory)
    where = "seed=" + ",".join(str(seed) for seed in seeds)
    command = [sys.executable, "-m", "safeil.cli", "sweep", campaign.name, "--jobs", str(workers), "--where", where,
               "--no-progress"]  # fmt: skip
    started = time.perf_counter()
    subprocess.run(command, cwd=directory, check=True)
    return time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "performance" / "sweep_throughput.json"
    )
    parser.add_argument("--scratch", type=Path, default=ROOT / "runs" / "throughput", help="where the runs go")
    parser.add_argument("--runs-per-worker", type=int, default=2, help="runs each worker does in each sweep")
    args = parser.parse_args()
    from safeil.data.shipped import default_dataset

    default_dataset("PointGoal1-v0")  # built (or found) before timing
    results = {}
    per_worker = args.runs_per_worker
    for workers, seeds in ((1, list(range(per_worker))), (2, list(range(2 * per_worker)))):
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
