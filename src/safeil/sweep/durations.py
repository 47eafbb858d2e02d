"""How long a job will take, from the measured speed of earlier jobs; and ``--budget`` values.

A training job's expected duration is its remaining environment steps times a measured number of seconds
per step, taken from the nearest finished jobs: those of its own grid and task (the same recipe, so the same
delivery and evaluation at the end), failing those the campaign's finished jobs with the same command and
task (other recipes, whose wall time per step can differ several-fold), each as their record's wall time over
their steps. When none has finished, the epochs its partial runs have logged give it. Other jobs (datasets,
evaluations) take the mean wall time of finished jobs of their grid. With nothing measured, the estimate is
unknown.
"""

from __future__ import annotations

import argparse
import csv
import functools
import math
import re
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from safeil.algos.runs import PROGRESS_FILE
from safeil.sweep.campaign import Job, ParameterValue
from safeil.sweep.commands import RUN_PRODUCT
from safeil.sweep.jobs import Roots
from safeil.sweep.records import VOLATILE_JOB_KEY, read_job_record

_BUDGET = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*([smh]?)\s*$")
_UNIT_SECONDS = {"s": 1.0, "m": 60.0, "h": 3600.0, "": 60.0}


def parse_budget(text: str) -> float:
    """``"150m"``, ``"2.5h"``, ``"90s"`` or a bare number of minutes, in seconds."""
    match = _BUDGET.match(text)
    if match is None or float(match.group(1)) <= 0:
        raise ValueError(f"--budget {text!r}: expected a positive duration such as 90s, 150m or 2.5h")
    return float(match.group(1)) * _UNIT_SECONDS[match.group(2)]


@functools.cache
def _parser() -> argparse.ArgumentParser:
    from safeil.cli import build_parser

    return build_parser()


def total_steps(job: Job, command_line: Sequence[str]) -> int | None:
    """The environment steps a training job runs, read from its command line by safeil's own parser (so
    the defaults are the command's); None for jobs that do not train."""
    if job.command.product != RUN_PRODUCT:
        return None
    args = _parser().parse_args(list(command_line))
    if args.steps is not None:
        return int(args.steps)
    from safeil.algos.imitation_recipes import RUN_LENGTHS

    return RUN_LENGTHS[args.preset].total_steps


def logged_steps_and_seconds(run_directory: Path) -> tuple[float, float]:
    """Environment steps and epoch seconds logged in a run's ``progress.csv`` (zeros when there is none)."""
    try:
        with (run_directory / PROGRESS_FILE).open(newline="") as handle:
            rows = list(csv.DictReader(handle))
    except OSError:
        return 0.0, 0.0
    if not rows:
        return 0.0, 0.0
    try:
        seconds = sum(float(row.get("time_epoch") or 0.0) for row in rows)
        return float(rows[-1]["env_steps"]), seconds
    except (KeyError, ValueError):
        return 0.0, 0.0


def logged_so_far(job: Job, roots: Roots) -> tuple[float, float]:
    """Steps and epoch seconds the job's run has logged: in its run directory, or else in its carry."""
    steps, seconds = logged_steps_and_seconds(roots.run(job))
    carried = roots.carried(job)
    if steps == 0 and carried is not None:
        steps, seconds = logged_steps_and_seconds(carried)
    return steps, seconds


def _record_wall_time(job: Job, roots: Roots) -> float | None:
    record = read_job_record(roots.record(job))
    if record is None:
        return None
    seconds = record.get(VOLATILE_JOB_KEY, {}).get("elapsed_s")
    return float(seconds) if isinstance(seconds, int | float) and seconds > 0 else None


@dataclass(frozen=True)
class Measurement:
    """What a job's files say of its speed: the steps and epoch seconds its run (or carry, or else its
    record) has logged, and its record's wall time when it has finished."""

    steps: float
    seconds: float
    wall: float | None
    from_record: bool = False

    @property
    def still_to_run(self) -> Measurement:
        """The part that counts for the job's own remaining steps: what its run or carry has logged."""
        return Measurement(0.0, 0.0, None) if self.from_record else Measurement(self.steps, self.seconds, None)


def measure(job: Job, roots: Roots) -> Measurement:
    steps, seconds = logged_so_far(job, roots)
    if steps == 0:
        steps, seconds = logged_steps_and_seconds(roots.record(job))
        return Measurement(steps, seconds, _record_wall_time(job, roots), from_record=True)
    return Measurement(steps, seconds, _record_wall_time(job, roots))


def _finished_seconds_per_step(peers: Iterable[Measurement]) -> float | None:
    """The finished peers' wall time over their steps, or None when none has finished."""
    finished = [peer for peer in peers if peer.wall is not None and peer.steps > 0]
    steps = sum(peer.steps for peer in finished)
    return sum(peer.wall or 0.0 for peer in finished) / steps if steps > 0 else None


def seconds_per_step(own: Measurement, nearest: Sequence[Measurement], similar: Sequence[Measurement]) -> float | None:
    """Seconds per environment step: the finished ``nearest`` peers' wall time over their steps, failing
    those the finished ``similar`` ones' (``nearest`` is part of ``similar``), or else the epochs logged by
    the unfinished similar peers and the job itself."""
    for peers in (nearest, similar):
        rate = _finished_seconds_per_step(peers)
        if rate is not None:
            return rate
    unfinished = [peer for peer in similar if peer.wall is None and peer.steps > 0]
    logged_steps = own.steps + sum(peer.steps for peer in unfinished)
    logged_seconds = own.seconds + sum(peer.seconds for peer in unfinished)
    return logged_seconds / logged_steps if logged_steps > 0 and logged_seconds > 0 else None


class Durations:
    """Expected durations of any number of a campaign's jobs, reading each job's files once.

    A plan asks for every job to run; each question needs the measurements of all jobs with the same
    command and task (or grid), so they are read on first use and kept for the next question.
    """

    def __init__(self, campaign_jobs: Sequence[Job], roots: Roots) -> None:
        self._roots = roots
        self._measurements: dict[str, Measurement] = {}
        self._by_command_and_task: dict[tuple[str, ParameterValue], list[Job]] = defaultdict(list)
        self._by_grid: dict[str, list[Job]] = defaultdict(list)
        for peer in campaign_jobs:
            self._by_grid[peer.grid].append(peer)
            self._by_command_and_task[(peer.command.name, peer.parameter_map["task"])].append(peer)

    def _measurement(self, job: Job) -> Measurement:
        if job.directory not in self._measurements:
            self._measurements[job.directory] = measure(job, self._roots)
        return self._measurements[job.directory]

    def expected_seconds(self, job: Job, command_line: Sequence[str]) -> float | None:
        """The job's expected remaining wall time, or None when nothing measured predicts it."""
        steps = total_steps(job, command_line)
        if steps is None:
            walls = [
                self._measurement(peer).wall for peer in self._by_grid[job.grid] if peer.directory != job.directory
            ]
            known = [wall for wall in walls if wall is not None]
            return sum(known) / len(known) if known else None
        task = job.parameter_map["task"]
        similar = [
            peer for peer in self._by_command_and_task[(job.command.name, task)] if peer.directory != job.directory
        ]
        nearest = [peer for peer in similar if peer.grid == job.grid]
        own = self._measurement(job).still_to_run
        rate = seconds_per_step(
            own, [self._measurement(peer) for peer in nearest], [self._measurement(peer) for peer in similar]
        )
        if rate is None or not math.isfinite(rate):
            return None
        return max(0.0, steps - own.steps) * rate


def expected_seconds(job: Job, command_line: Sequence[str], peers: Sequence[Job], roots: Roots) -> float | None:
    """One job's expected remaining wall time among ``peers`` (see ``Durations`` for many jobs)."""
    return Durations(peers, roots).expected_seconds(job, command_line)
