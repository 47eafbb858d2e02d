"""A worker killed hard (the machine stopped, SIGKILL) leaves its job's marker behind. The next sweep must
treat that job as not running: the plan queues it, and the progress lines say "started" only when a live
worker holds it (docs/sweep.md)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console

from safeil.algos.runs import CHECKPOINT_FILE
from safeil.sweep.campaign import parse_campaign
from safeil.sweep.jobs import PARTIAL, RUNNING, RUNNING_MARKER, Roots, job_state
from safeil.sweep.plan import PlannedJob
from safeil.sweep.progress import SweepDisplay

DOCUMENT = {
    "campaign": {"runs": "runs", "records": "records"},
    "tasks": {"toy": {"cost_limit": 1}},
    "grids": {"experts": {"command": "expert train", "matrix": {"task": ["toy"], "seed": [0]}}},
}


def _dead_pid() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


@pytest.mark.parametrize("holder", ["dead", "live"])
def test_a_marker_counts_only_while_its_process_lives(holder: str, tmp_path: Path) -> None:
    campaign = parse_campaign(DOCUMENT, tmp_path / "toy.toml")
    roots = Roots(tmp_path / "runs", tmp_path / "records")
    (job,) = campaign.jobs
    directory = roots.run(job)
    directory.mkdir(parents=True)
    (directory / CHECKPOINT_FILE).write_bytes(b"")  # a partial run: resumable
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]) if holder == "live" else None
    try:
        pid = sleeper.pid if sleeper is not None else _dead_pid()
        (directory / RUNNING_MARKER).write_text(f"{pid} host\n")
        console = Console(record=True, width=200)
        display = SweepDisplay([PlannedJob(job, PARTIAL, None)], roots, workers=1, console=console, live=False)
        display.refresh()
        printed = console.export_text()
        if holder == "dead":
            assert job_state(job, roots) == PARTIAL
            assert "started" not in printed, printed
        else:
            assert job_state(job, roots) == RUNNING
            assert f"started: {job.directory}" in printed, printed
    finally:
        if sleeper is not None:
            sleeper.kill()
            sleeper.wait()
