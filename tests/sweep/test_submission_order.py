"""The sweep hands Ray the partial jobs first, so that a sweep under a budget finishes what it started before
it starts anything new; every job still comes after the jobs it needs (docs/sweep.md)."""

from __future__ import annotations

from pathlib import Path

from safeil.sweep.campaign import parse_campaign
from safeil.sweep.jobs import PARTIAL, TO_DO
from safeil.sweep.plan import PlannedJob, submission_order

DOCUMENT = {
    "campaign": {"runs": "runs", "records": "records"},
    "tasks": {"toy": {"cost_limit": 1}},
    "grids": {
        "experts": {"command": "expert train", "matrix": {"task": ["toy"], "seed": [0, 1, 2]}},
        "evaluation": {
            "command": "eval",
            "matrix": {"task": ["toy"], "seed": [0, 1, 2]},
            "options": {"episodes": 4},
            "inputs": {"run": "experts"},
        },
    },
}


def test_partial_jobs_go_first_unless_they_wait_for_a_job_to_run(tmp_path: Path) -> None:
    campaign = parse_campaign(DOCUMENT, tmp_path / "toy.toml")
    partial = {"experts/toy/d1-s2", "evaluation/toy/s1", "evaluation/toy/s0"}
    planned = [PlannedJob(job, PARTIAL if job.directory in partial else TO_DO, None) for job in campaign.jobs]
    # evaluation/toy/s0 is partial and its expert is done (not to run); evaluation/toy/s1's expert is to run.
    to_run = [item for item in planned if item.job.directory != "experts/toy/d1-s0"]
    order = [item.job.directory for item in submission_order(to_run)]
    assert order == [
        "experts/toy/d1-s2",
        "evaluation/toy/s0",
        "experts/toy/d1-s1",
        "evaluation/toy/s1",
        "evaluation/toy/s2",
    ]
    # Nothing partial: the campaign's order, unchanged.
    fresh = [PlannedJob(item.job, TO_DO, None) for item in planned]
    assert submission_order(fresh) == fresh
