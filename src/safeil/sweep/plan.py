"""A campaign's jobs as they stand on disk: which are done, running, partial or to do, and which done
jobs must run again because a job still to run needs a product that is not on this machine (a dataset
of a fresh clone, which only its record's checksum describes)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from rich.console import Console
from rich.table import Table

from safeil.sweep.campaign import Job
from safeil.sweep.commands import DATASET_PRODUCT
from safeil.sweep.durations import Durations
from safeil.sweep.jobs import DONE, PARTIAL, Roots, command_line, job_state, product_complete, product_path

REGENERATE = "to do (regenerate)"


@dataclass(frozen=True)
class PlannedJob:
    job: Job
    state: str
    expected_s: float | None

    @property
    def to_run(self) -> bool:
        return self.state != DONE


def plan_jobs(jobs: Sequence[Job], roots: Roots, campaign_jobs: Sequence[Job]) -> list[PlannedJob]:
    """Each job's state and expected duration, in the campaign's dependency order.

    ``jobs`` may be a selection (``--only``, ``--where``) of ``campaign_jobs``; the durations are measured
    on the whole campaign's runs and records, so a selection of seeds learns from the seeds already done.
    """
    states = {job.directory: job_state(job, roots) for job in jobs}
    by_directory = {job.directory: job for job in jobs}
    changed = True
    while changed:  # a job to run needs its inputs' products: done jobs without one run again
        changed = False
        for job in jobs:
            if states[job.directory] == DONE:
                continue
            for needed in job.input_directories:
                source = by_directory[needed]
                if (
                    states[needed] == DONE
                    and source.command.product == DATASET_PRODUCT
                    and not product_complete(source, roots)
                ):
                    states[needed] = REGENERATE
                    changed = True
    durations = Durations(campaign_jobs, roots)
    planned = []
    for job in jobs:
        inputs = {
            role: [product_path(by_directory[directory], roots) for directory in directories]
            for role, directories in job.inputs.items()
        }
        expected = (
            None if states[job.directory] == DONE else durations.expected_seconds(job, command_line(job, roots, inputs))
        )
        planned.append(PlannedJob(job, states[job.directory], expected))
    return planned


def submission_order(to_run: Sequence[PlannedJob]) -> list[PlannedJob]:
    """The order in which the sweep offers its jobs (``safeil.sweep.runner.JobQueue``). Partial jobs come
    first, those whose inputs are not to run, the least time left first: a sweep under a budget that started
    new jobs while partial ones waited would end with more partial runs. The rest keep the campaign's
    dependency order, so every job still follows its inputs."""
    directories = {item.job.directory for item in to_run}

    def resumable_now(item: PlannedJob) -> bool:
        return item.state == PARTIAL and not any(directory in directories for directory in item.job.input_directories)

    partial = sorted(
        (item for item in to_run if resumable_now(item)),
        key=lambda item: math.inf if item.expected_s is None else item.expected_s,
    )
    return partial + [item for item in to_run if not resumable_now(item)]


def format_minutes(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def print_plan(planned: Sequence[PlannedJob], console: Console, every_job: bool) -> None:
    """A table per grid (jobs per state, expected worker time of those to run), and with ``every_job`` a
    table of every job."""
    if every_job:
        table = Table(title="jobs")
        for column in ("job", "state", "expected"):
            table.add_column(column, overflow="fold")
        for item in planned:
            table.add_row(item.job.directory, item.state, format_minutes(item.expected_s) if item.to_run else "")
        console.print(table)
    states = list(dict.fromkeys(item.state for item in planned))
    summary = Table(title="campaign")
    for column in ("grid", "command", *states, "expected"):
        summary.add_column(column, justify="left" if column in ("grid", "command") else "right")
    grids = list(dict.fromkeys(item.job.grid for item in planned))
    for grid in grids:
        items = [item for item in planned if item.job.grid == grid]
        counts = [str(sum(item.state == state for item in items) or "") for state in states]
        summary.add_row(grid, items[0].job.command.name, *counts, _expected_text(items))
    summary.add_row("all", "", *(str(sum(item.state == state for item in planned)) for state in states),
                    _expected_text(planned), style="bold")  # fmt: skip
    console.print(summary)


def _expected_text(items: Sequence[PlannedJob]) -> str:
    """Worker time of the jobs to run: the known total, and how many are not yet measured."""
    to_run = [item for item in items if item.to_run]
    if not to_run:
        return ""
    known = [item.expected_s for item in to_run if item.expected_s is not None]
    unknown = len(to_run) - len(known)
    text = format_minutes(sum(known)) if known else ""
    return text + (f" + {unknown} unmeasured" if unknown else "")
