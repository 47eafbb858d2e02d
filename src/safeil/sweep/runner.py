"""Run a campaign's jobs on Ray: a local Ray with N one-core workers by default, or the user's cluster.

Every job to run becomes one Ray task (one CPU), handed to Ray once the jobs it needs have completed; at
most as many are handed out as the cluster has CPUs, so the sweep chooses
which job runs next (:class:`JobQueue`) and Ray places it. A task whose command fails is retried once by
Ray (``max_retries=1``, also when its worker dies). The sweep holds the lock of the runs root, so two sweeps of
one campaign cannot run at once. On a cluster, every node must have safeil installed and see the
campaign's runs and records roots at the same paths (a shared file system).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console

from safeil.algos.interrupts import stop_on_signals
from safeil.algos.run_lock import run_directory_lock
from safeil.sweep.campaign import Job
from safeil.sweep.commands import EVALUATION_PRODUCT
from safeil.sweep.jobs import FINISHED, RUNNING, Roots
from safeil.sweep.plan import PlannedJob, submission_order
from safeil.sweep.progress import SweepDisplay
from safeil.sweep.worker import COMPLETED, NOT_STARTED, Deadline, run_job, stop_requested

FAILED = "failed"

DETAIL_LINES = 12
"""Jobs that did not complete whose reason the summary prints."""

RETRIES = 1
"""Times a failed job is tried again before it is reported."""

RAY_MISSING = 'safeil sweep runs on Ray, which is not installed: pip install "safeil[sweep]"'


@dataclass(frozen=True)
class SweepOptions:
    """How to run: ``workers`` local one-core workers (None: one per core) or the cluster at ``address``;
    ``budget_s`` of wall time from the start (None: no limit); a live display or one line per event."""

    workers: int | None = None
    address: str | None = None
    budget_s: float | None = None
    live: bool = True

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            raise ValueError(f"--jobs must be >= 1, got {self.workers}")
        if self.budget_s is not None and not self.budget_s > 0:
            raise ValueError(f"--budget must be positive, got {self.budget_s} s")


@dataclass
class SweepResult:
    """Outcome per job directory (``completed``, ``stopped``, ``not started``, ``failed``) and the reasons."""

    outcomes: dict[str, str] = field(default_factory=dict)
    details: dict[str, str] = field(default_factory=dict)

    @property
    def failed(self) -> list[str]:
        return [job for job, outcome in self.outcomes.items() if outcome == FAILED]


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ValueError(RAY_MISSING) from None
    return ray


@contextlib.contextmanager
def ray_session(options: SweepOptions, runs_root: Path) -> Iterator[Any]:
    """Connect to the cluster at ``options.address``, or start a local Ray for the sweep's lifetime."""
    ray = import_ray()
    # Workers import safeil from the environment this command runs in; keep their start quiet.
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")
    if options.address:
        ray.init(address=options.address, log_to_driver=False, logging_level="ERROR")
    else:
        workers = options.workers or os.cpu_count() or 1
        # Ray runs its workers at nice 15 by default; behind any other load on the machine the jobs then
        # crawl (docs/experiments.md). A local sweep's workers are the machine's main work: nice 0.
        ray.init(
            address="local",  # a new instance, never a cluster that `ray start` left running here
            num_cpus=workers,
            include_dashboard=False,
            log_to_driver=False,
            logging_level="ERROR",
            _system_config={"worker_niceness": 0},
        )
    # ray.init makes SIGTERM exit the driver at once, leaving its jobs to die unstopped; a sweep stops on
    # SIGTERM (a cluster scheduler's time limit) as on Ctrl-C: its running jobs checkpoint and stop.
    stop_on_signals()
    try:
        yield ray
    finally:
        ray.shutdown()


def run_sweep(
    planned: Sequence[PlannedJob],
    campaign_jobs: Sequence[Job],
    roots: Roots,
    options: SweepOptions,
    console: Console,
) -> SweepResult:
    """Run the jobs of ``planned`` that are not done; return each one's outcome. ``campaign_jobs``, of
    which ``planned`` may be a selection, measure the durations the budget compares (docs/sweep.md)."""
    result = SweepResult()
    for item in planned:
        if item.state == RUNNING:  # held by a live process: left to it, not started twice
            result.outcomes[item.job.directory] = NOT_STARTED
            result.details[item.job.directory] = "running in another process on this host"
    to_run = [item for item in planned if item.to_run and item.state != RUNNING]
    if not to_run:
        return result
    roots.runs.mkdir(parents=True, exist_ok=True)
    started = time.time()
    deadline = Deadline(
        at=None if options.budget_s is None else started + options.budget_s,
        stop_file=roots.runs / f".sweep-stop-{os.getpid()}",
    )
    with run_directory_lock(roots.runs), ray_session(options, roots.runs) as ray:
        peers = ray.put(list(campaign_jobs))  # once, not with every job
        remote = ray.remote(run_job).options(num_cpus=1, max_retries=RETRIES, retry_exceptions=True)
        workers = int(ray.cluster_resources().get("CPU", 1))
        display = SweepDisplay(to_run, roots, workers, console, live=options.live)
        queue = JobQueue(to_run, result)
        try:
            with display:
                _run_queue(ray, lambda item: remote.remote(item.job, roots, peers, deadline), queue, display, result,
                           deadline)  # fmt: skip
        finally:
            deadline.stop_file.unlink(missing_ok=True)
    return result


class JobQueue:
    """The jobs of a sweep not yet handed to Ray, in :func:`submission_order`; ``result`` holds the outcomes of
    those that ended. A job is handed out once every input it has among the sweep's jobs has completed. Evaluations
    go first (a minute each, and they make a finished run reportable), then the dependents of a job this
    sweep finished, then the rest: a run's evaluation does not wait behind every other run of the campaign."""

    def __init__(self, to_run: Sequence[PlannedJob], result: SweepResult) -> None:
        self.waiting = submission_order(to_run)
        # With the jobs another process is running (already "not started" in ``result``): their dependents wait.
        self.in_sweep = {item.job.directory for item in to_run} | set(result.outcomes)
        self.result = result

    def _completed(self, directory: str) -> bool:
        return self.result.outcomes.get(directory) == COMPLETED

    def _inputs_in_sweep(self, item: PlannedJob) -> list[str]:
        return [directory for directory in item.job.input_directories if directory in self.in_sweep]

    def blocked(self) -> list[tuple[PlannedJob, list[str]]]:
        """Jobs that cannot run because an input of theirs ended without completing (removed from the queue)."""
        found = []
        for item in list(self.waiting):
            ended = [d for d in self._inputs_in_sweep(item) if d in self.result.outcomes and not self._completed(d)]
            if ended:
                self.waiting.remove(item)
                found.append((item, ended))
        return found

    def next_ready(self, stopping: bool) -> PlannedJob | None:
        """The next job whose inputs have all completed (None if none is): an evaluation, else a dependent of a
        job this sweep finished, else the first in order. Once the sweep is stopping, only jobs whose product
        is complete (their record is still to write)."""
        ready = [item for item in self.waiting if all(self._completed(d) for d in self._inputs_in_sweep(item))]
        if stopping:
            ready = [item for item in ready if item.state == FINISHED]
        if not ready:
            return None
        evaluations = (item for item in ready if item.job.command.product == EVALUATION_PRODUCT)
        dependents = (item for item in ready if self._inputs_in_sweep(item))
        chosen = next(evaluations, None) or next(dependents, ready[0])
        self.waiting.remove(chosen)
        return chosen


def _run_queue(
    ray: Any,
    submit: Callable[[PlannedJob], Any],
    queue: JobQueue,
    display: SweepDisplay,
    result: SweepResult,
    deadline: Deadline,
) -> None:
    """Keep as many jobs handed to Ray as the cluster has CPUs (Ray's pattern of limiting pending tasks with
    ``ray.wait``; re-read each round, so nodes that join are used), each handed out once its inputs
    completed, until the queue is empty or the sweep stops; collect the outcomes."""
    pending: dict[Any, str] = {}
    stopping = False
    while True:
        workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        for blocked, ended in queue.blocked():
            reason = f"needs {', '.join(ended)}, which did not complete"
            _finish(display, result, blocked.job.directory, NOT_STARTED, reason)
        stopping = stopping or stop_requested(deadline)
        while len(pending) < workers and (chosen := queue.next_ready(stopping)) is not None:
            pending[submit(chosen)] = chosen.job.directory
        if not pending:
            break
        try:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
        except KeyboardInterrupt:
            if stopping and deadline.stop_file.exists():
                raise
            stopping = True
            deadline.stop_file.touch()
            display.note("stopping: running jobs checkpoint and stop (Ctrl-C again to abandon them)")
            continue
        for reference in ready:
            directory = pending.pop(reference)
            try:
                outcome = ray.get(reference)
            except Exception as error:  # the job's JobFailed, or a worker that died twice
                _finish(display, result, directory, FAILED, _error_text(error))
                continue
            _finish(display, result, directory, outcome["status"], outcome.get("reason", ""))
        display.refresh()
    for left in queue.waiting:  # left when the sweep stopped
        _finish(display, result, left.job.directory, NOT_STARTED, "the sweep was stopping")


def _finish(display: SweepDisplay, result: SweepResult, directory: str, outcome: str, detail: str) -> None:
    result.outcomes[directory] = outcome
    result.details[directory] = detail
    display.finished(directory, outcome, detail)


def _error_text(error: BaseException) -> str:
    cause = getattr(error, "cause", None)
    text = str(cause if cause is not None else error)
    return text.strip()


def print_result(result: SweepResult, console: Console) -> None:
    counts: dict[str, int] = {}
    for outcome in result.outcomes.values():
        counts[outcome] = counts.get(outcome, 0) + 1
    if not counts:
        console.print("nothing to run: every job is done")
        return
    console.print("sweep: " + ", ".join(f"{count} {outcome}" for outcome, count in sorted(counts.items())))
    shown = [(directory, outcome) for directory, outcome in result.outcomes.items()
             if outcome != COMPLETED and result.details.get(directory)]  # fmt: skip
    shown.sort(key=lambda item: item[1] != FAILED)  # failures first, with their logs
    for directory, outcome in shown[:DETAIL_LINES]:
        console.print(f"[bold]{directory}[/bold] {outcome}: {result.details[directory]}", highlight=False)
    if len(shown) > DETAIL_LINES:
        console.print(f"... and {len(shown) - DETAIL_LINES} more not completed (see --dry-run)")
    sys.stdout.flush()
