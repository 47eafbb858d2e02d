"""Run a campaign's jobs on Ray: a local Ray with N one-core workers by default, or the user's cluster.

Every job to run becomes one Ray task (one CPU) that receives the outcomes of the jobs it needs as
arguments, so Ray itself orders and places them; a task whose command fails is retried once by Ray
(``max_retries=1``, also when its worker dies). The sweep holds the lock of the runs root, so two sweeps of
one campaign cannot run at once. On a cluster, every node must have safeil installed and see the
campaign's runs and records roots at the same paths (a shared file system).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console

from safeil.algos.interrupts import stop_on_signals
from safeil.algos.run_lock import run_directory_lock
from safeil.sweep.campaign import Job
from safeil.sweep.jobs import RUNNING, Roots
from safeil.sweep.plan import PlannedJob, submission_order
from safeil.sweep.progress import SweepDisplay
from safeil.sweep.worker import COMPLETED, NOT_STARTED, Deadline, run_job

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
    to_run = submission_order([item for item in planned if item.to_run and item.state != RUNNING])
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
        references: dict[str, Any] = {}
        for item in to_run:
            if any(result.outcomes.get(directory) == NOT_STARTED for directories in item.job.inputs.values()
                   for directory in directories):  # fmt: skip
                result.outcomes[item.job.directory] = NOT_STARTED
                result.details[item.job.directory] = "needs a job that is running in another process"
                continue
            needed = [references[directory] for directories in item.job.inputs.values() for directory in directories
                      if directory in references]  # fmt: skip
            references[item.job.directory] = remote.remote(item.job, roots, peers, deadline, *needed)
        workers = int(ray.cluster_resources().get("CPU", 1))
        submitted = [item for item in to_run if item.job.directory in references]
        display = SweepDisplay(submitted, roots, workers, console, live=options.live)
        try:
            _collect(ray, references, submitted, display, result, deadline)
        finally:
            deadline.stop_file.unlink(missing_ok=True)
    return result


def _collect(
    ray: Any,
    references: dict[str, Any],
    to_run: Sequence[PlannedJob],
    display: SweepDisplay,
    result: SweepResult,
    deadline: Deadline,
) -> None:
    pending = {reference: directory for directory, reference in references.items()}
    inputs_of = {item.job.directory: [d for ds in item.job.inputs.values() for d in ds] for item in to_run}
    stopping = False
    with display:
        while pending:
            try:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            except KeyboardInterrupt:
                if stopping:
                    raise
                stopping = True
                deadline.stop_file.touch()
                display.note("stopping: running jobs checkpoint and stop (Ctrl-C again to abandon them)")
                continue
            for reference in ready:
                directory = pending.pop(reference)
                try:
                    outcome = ray.get(reference)
                    result.outcomes[directory] = outcome["status"]
                    result.details[directory] = outcome.get("reason", "")
                except Exception as error:  # the job's JobFailed, a dead worker, or a failed input
                    blocked = [
                        needed for needed in inputs_of[directory] if result.outcomes.get(needed, COMPLETED) != COMPLETED
                    ]
                    result.outcomes[directory] = NOT_STARTED if blocked else FAILED
                    result.details[directory] = (
                        f"needs {', '.join(blocked)}, which did not complete" if blocked else _error_text(error)
                    )
                display.finished(directory, result.outcomes[directory], result.details[directory])
            display.refresh()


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
