"""What a sweep worker does with one job: run its ``safeil`` command line in a subprocess, stop it at the
budget's deadline or on the sweep's stop request, and write its record when it finishes.

The subprocess runs in the campaign's runs root with one BLAS/OpenMP thread (a worker is one core) and
dies with its worker (``PR_SET_PDEATHSIG`` on Linux), so a killed worker leaves no orphan holding a run
lock. A stop asks the command to checkpoint and exit (SIGTERM; training commands stop after their
current epoch), so a stopped job is resumed, not restarted.
"""

from __future__ import annotations

import ctypes
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from safeil.algos.runs import EVALUATION_FILE, atomic_write_bytes, write_json_atomic
from safeil.sweep.campaign import Job
from safeil.sweep.carry import remove_carry, restore_carry, write_carry
from safeil.sweep.commands import EVALUATION_PRODUCT, LOG_FILE, RECIPE_FILE
from safeil.sweep.durations import expected_seconds, logged_steps_and_seconds
from safeil.sweep.jobs import (
    DONE,
    FINISHED,
    RUNNING_MARKER,
    Roots,
    command_line,
    job_state,
    product_complete,
    product_path,
    recipe_document,
)
from safeil.sweep.records import rebuilt_dataset_note, write_record

LOG_TAIL_LINES = 15
POLL_SECONDS = 0.5
INTERRUPTED_EXIT_CODE = 130
SINGLE_THREAD_ENVIRONMENT = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}

COMPLETED, STOPPED, NOT_STARTED = "completed", "stopped", "not started"
"""Outcomes a worker returns; a failure raises :class:`JobFailed` instead (so Ray retries it)."""


class JobFailed(RuntimeError):
    """A job's command exited with an error; the message ends with the last lines of its log."""


@dataclass(frozen=True)
class Deadline:
    """When running jobs must stop (``at``, a POSIX time, or None) and the file whose presence stops them."""

    at: float | None
    stop_file: Path


def _set_parent_death_signal() -> None:
    if sys.platform.startswith("linux"):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1


def log_tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()
    except OSError:
        return "(no log)"
    return "\n".join(text[-lines:])


def _outcome(job: Job, status: str, **details: Any) -> dict[str, Any]:
    return {"job": job.directory, "status": status, **details}


def run_job(job: Job, roots: Roots, peers: Sequence[Job], deadline: Deadline) -> dict:
    """Run one job to completion, or until the deadline; returns its outcome (see ``COMPLETED``). The sweep
    hands a job out only once the jobs it takes inputs from have completed (``safeil.sweep.runner.JobQueue``).

    Raises:
        JobFailed: when its command fails, with the end of its log.
    """
    if not stop_requested(deadline):
        restore_carry(job, roots)  # a run stopped on another machine or clone resumes where it stopped
    by_directory = {peer.directory: peer for peer in peers}
    inputs = {
        role: [product_path(by_directory[directory], roots) for directory in directories]
        for role, directories in job.inputs.items()
    }
    arguments = command_line(job, roots, inputs)
    state = job_state(job, roots)
    if state == DONE and product_complete(job, roots):
        return _outcome(job, COMPLETED, reason="already done")
    if state != FINISHED and stop_requested(deadline):  # a job Ray hands out after Ctrl-C or the budget's end
        return _outcome(job, NOT_STARTED, reason="the sweep was stopping")
    started = time.time()
    # A job the campaign carries loses at most its current epoch when the budget stops it, so it starts
    # however long it has left: a run longer than one sitting goes on across sittings (docs/sweep.md).
    if state != FINISHED and deadline.at is not None and roots.carried(job) is None:
        expected = expected_seconds(job, arguments, peers, roots)
        if expected is not None and started + expected > deadline.at:
            return _outcome(job, NOT_STARTED, reason=f"expected {expected / 60:.0f} min, beyond the budget")
    run_directory = roots.run(job)
    run_directory.mkdir(parents=True, exist_ok=True)
    marker = run_directory / RUNNING_MARKER
    atomic_write_bytes(marker, lambda handle: handle.write(f"{os.getpid()} {socket.gethostname()}\n".encode()))
    try:
        if state != FINISHED:
            if job.command.name == "data build":
                write_json_atomic(run_directory / RECIPE_FILE, recipe_document(job, inputs["experts"]))
            code = _run_command(job, roots, arguments, deadline)
            if code == INTERRUPTED_EXIT_CODE or (code != 0 and stop_requested(deadline)):
                carried = write_carry(job, roots)
                reason = "stopped at the budget's end or on request; resumable" + (f"; {carried}" if carried else "")
                return _outcome(job, STOPPED, reason=reason)
            if code != 0:
                raise JobFailed(
                    f"{job.directory}: 'safeil {' '.join(arguments)}' exited with {code}; "
                    f"last lines of {run_directory / LOG_FILE}:\n{log_tail(run_directory / LOG_FILE)}"
                )
        # A resumed run's attempt is only part of its time: its logged epochs give the rest.
        _, epoch_seconds = logged_steps_and_seconds(run_directory)
        elapsed = max(time.time() - started if state != FINISHED else 0.0, epoch_seconds)
        run = {"host": socket.gethostname(), "node": _ray_node(), "elapsed_s": round(elapsed, 1)}
        if state == DONE:  # a done dataset rebuilt because this machine lacked it: its record stays
            return _outcome(job, COMPLETED, reason=rebuilt_dataset_note(job, roots), **run)
        write_record(job, roots, arguments, inputs, run)
        remove_carry(job, roots)
        return _outcome(job, COMPLETED, **run)
    finally:
        marker.unlink(missing_ok=True)


def _ray_node() -> str | None:
    """The id of the Ray node running this worker (None outside Ray)."""
    try:
        import ray
    except ImportError:
        return None
    return str(ray.get_runtime_context().get_node_id()) if ray.is_initialized() else None


def stop_requested(deadline: Deadline) -> bool:
    return (deadline.at is not None and time.time() >= deadline.at) or deadline.stop_file.exists()


def _run_command(job: Job, roots: Roots, arguments: Sequence[str], deadline: Deadline) -> int:
    """Run ``safeil ARGUMENTS`` in the runs root, its output appended to the job's log (an evaluation's
    JSON to ``evaluation.json``), and return its exit code."""
    run_directory = roots.run(job)
    log_path = run_directory / LOG_FILE
    evaluation = job.command.product == EVALUATION_PRODUCT
    output_path = run_directory / f".{EVALUATION_FILE}.partial"
    with log_path.open("a") as log, output_path.open("w") if evaluation else log as output:
        log.write(f"$ safeil {' '.join(arguments)}\n")
        log.flush()
        process = subprocess.Popen(
            [sys.executable, "-m", "safeil.cli", *arguments],
            cwd=roots.runs,
            stdout=output,
            stderr=log,
            stdin=subprocess.DEVNULL,
            env={**os.environ, **SINGLE_THREAD_ENVIRONMENT},
            preexec_fn=_set_parent_death_signal,
        )
        signalled = False
        while process.poll() is None:
            if not signalled and stop_requested(deadline):
                process.send_signal(signal.SIGTERM)
                signalled = True
            time.sleep(POLL_SECONDS)
        if signalled and process.returncode < 0:  # killed while starting, before it handles the signal itself
            log.write(
                f"stopped by {signal.Signals(-process.returncode).name} while starting, before its first epoch; "
                "files written so far are intact\n"
            )
    code = process.returncode if process.returncode >= 0 else 128 - process.returncode  # killed by a signal
    if evaluation:
        if code == 0:
            text = output_path.read_bytes()
            atomic_write_bytes(run_directory / EVALUATION_FILE, lambda handle: handle.write(text))
        output_path.unlink(missing_ok=True)
    return code
