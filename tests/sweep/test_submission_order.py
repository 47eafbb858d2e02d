"""The sweep hands Ray the partial jobs first, so that a sweep under a budget finishes what it started before
it starts anything new; every job still comes after the jobs it needs (docs/sweep.md)."""

from __future__ import annotations

from pathlib import Path

from safeil.sweep.campaign import parse_campaign
from safeil.sweep.jobs import PARTIAL, TO_DO
from safeil.sweep.plan import PlannedJob, submission_order
from safeil.sweep.runner import FAILED, JobQueue, SweepResult
from safeil.sweep.worker import COMPLETED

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
    # Among partial jobs, the least time left first (an unknown time last).
    times = {"experts/toy/d1-s0": 600.0, "experts/toy/d1-s1": None, "experts/toy/d1-s2": 60.0}
    partial_experts = [PlannedJob(item.job, PARTIAL, times[item.job.directory]) for item in planned[:3]]
    assert [item.job.directory for item in submission_order(partial_experts)] == [
        "experts/toy/d1-s2",
        "experts/toy/d1-s0",
        "experts/toy/d1-s1",
    ]
    # Nothing partial: the campaign's order, unchanged.
    fresh = [PlannedJob(item.job, TO_DO, None) for item in planned]
    assert submission_order(fresh) == fresh


def test_the_queue_hands_out_a_finished_runs_dependent_next_and_drops_those_of_a_failed_one(tmp_path: Path) -> None:
    campaign = parse_campaign(DOCUMENT, tmp_path / "toy.toml")
    result = SweepResult()
    queue = JobQueue([PlannedJob(job, TO_DO, None) for job in campaign.jobs], result)

    def hand_out() -> str | None:
        item = queue.next_ready(stopping=False)
        return None if item is None else item.job.directory

    # Only the experts wait for nothing; the evaluations wait for their experts.
    assert [hand_out(), hand_out()] == ["experts/toy/d1-s0", "experts/toy/d1-s1"]
    result.outcomes["experts/toy/d1-s1"] = COMPLETED
    # s1's evaluation goes before expert s2, which the campaign lists first.
    assert hand_out() == "evaluation/toy/s1"
    result.outcomes["experts/toy/d1-s0"] = FAILED
    assert [(item.job.directory, ended) for item, ended in queue.blocked()] == [
        ("evaluation/toy/s0", ["experts/toy/d1-s0"])
    ]
    assert hand_out() == "experts/toy/d1-s2"
    assert hand_out() is None  # s2's evaluation waits for its expert
    # A stopping sweep hands out nothing new (only jobs whose product is complete and record still to write).
    result.outcomes["experts/toy/d1-s2"] = COMPLETED
    assert queue.next_ready(stopping=True) is None
    assert hand_out() == "evaluation/toy/s2"


def test_an_evaluation_of_a_run_done_before_the_sweep_goes_before_the_runs_still_to_do(tmp_path: Path) -> None:
    campaign = parse_campaign(DOCUMENT, tmp_path / "toy.toml")
    to_run = [
        PlannedJob(job, PARTIAL if job.directory == "experts/toy/d1-s2" else TO_DO, None)
        for job in campaign.jobs
        if job.directory != "experts/toy/d1-s0"  # done: evaluation/toy/s0 waits for nothing
    ]
    queue = JobQueue(to_run, SweepResult())
    handed_out = [queue.next_ready(stopping=False) for _ in range(3)]
    assert [item.job.directory if item else None for item in handed_out] == [
        "evaluation/toy/s0",
        "experts/toy/d1-s2",  # partial, before s1
        "experts/toy/d1-s1",
    ]
