"""A job that Ray hands to a worker after the sweep began to stop (Ctrl-C, or the budget's end) is not
started: no run directory, no process, the outcome "not started" (docs/sweep.md); one stopped while its
command is still starting says so in its log."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from safeil.sweep.campaign import parse_campaign
from safeil.sweep.commands import LOG_FILE
from safeil.sweep.jobs import Roots, command_line
from safeil.sweep.worker import NOT_STARTED, Deadline, _run_command, run_job

DOCUMENT = {
    "campaign": {"runs": "runs", "records": "records"},
    "tasks": {"toy": {"cost_limit": 1}},
    "grids": {
        "experts": {
            "command": "expert train",
            "matrix": {"task": ["toy"], "seed": [0]},
            "options": {"steps": 200, "num_envs": 2, "steps_per_epoch": 100, "hidden_sizes": "16,16"},
        },
    },
}


@pytest.mark.parametrize("stop", ["stop file", "budget over"])
def test_a_job_handed_out_while_the_sweep_stops_is_not_started(
    stop: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    campaign = parse_campaign(DOCUMENT, tmp_path / "toy.toml")
    roots = Roots(tmp_path / "runs", tmp_path / "records")
    stop_file = tmp_path / "stop"
    if stop == "stop file":
        stop_file.touch()
    deadline = Deadline(at=time.time() - 1 if stop == "budget over" else None, stop_file=stop_file)
    (job,) = campaign.jobs
    outcome = run_job(job, roots, campaign.jobs, deadline)
    assert outcome["status"] == NOT_STARTED, outcome
    assert outcome["reason"] == "the sweep was stopping"
    assert not roots.run(job).exists()
    assert not roots.record(job).exists()


def test_a_job_stopped_while_its_command_starts_says_so_in_its_log(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The deadline has passed, so the worker sends SIGTERM at its first poll, microseconds after the
    # command's process started: Python is still starting, before safeil handles signals itself.
    monkeypatch.chdir(tmp_path)
    campaign = parse_campaign(DOCUMENT, tmp_path / "toy.toml")
    roots = Roots(tmp_path / "runs", tmp_path / "records")
    (job,) = campaign.jobs
    roots.run(job).mkdir(parents=True)
    deadline = Deadline(at=time.time() - 1, stop_file=tmp_path / "stop")
    code = _run_command(job, roots, command_line(job, roots, {}), deadline)
    assert code == 128 + signal.SIGTERM  # killed by the signal, as a shell reports it
    log = (roots.run(job) / LOG_FILE).read_text().splitlines()
    assert log[0].startswith("$ safeil expert train")
    assert log[-1] == "stopped by SIGTERM while starting, before its first epoch; files written so far are intact"
