"""Persistent reference workers: ``reference_worker.py serve`` processes that each import the reference
Safety-Gymnasium once and then run job after job, for benchmarks with many short jobs (the fidelity
benchmark's quick mode plays 27 tasks for 50 steps each, where importing the reference dominates)."""

from __future__ import annotations

import json
import queue
import subprocess
import tempfile
from pathlib import Path
from types import TracebackType
from typing import IO, Any

WORKER = Path(__file__).with_name("reference_worker.py")
"""The reference worker script, which every benchmark that plays the reference runs under its Python 3.10."""


class ReferenceWorkerError(RuntimeError):
    """A subcommand failed in a reference worker, or the worker died."""


class ReferencePool:
    """``size`` ``serve`` processes under the reference's ``python``; :meth:`run` is safe to call from
    ``size`` threads at once (each call takes an idle process). Use as a context manager, which ends them."""

    def __init__(self, python: str, size: int) -> None:
        if size < 1:
            raise ValueError(f"reference pool size {size}: expected >= 1")
        self._idle: queue.Queue[tuple[subprocess.Popen[str], IO[str]]] = queue.Queue()
        self._all: list[tuple[subprocess.Popen[str], IO[str]]] = []
        for _ in range(size):
            # stderr goes to a file: the reference warns at length, and an unread pipe would fill and block it.
            log = tempfile.TemporaryFile("a+")  # appended to, whatever this process reads from it
            process = subprocess.Popen(
                [python, str(WORKER), "serve"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log, text=True
            )
            self._all.append((process, log))
            self._idle.put((process, log))

    def run(self, arguments: list[str]) -> dict[str, Any]:
        """One subcommand (``["episodes", "--env", ...]``) in an idle worker: its JSON object.

        Raises:
            ReferenceWorkerError: when the subcommand fails or the worker has died, with the end of its stderr.
        """
        process, log = self._idle.get()
        try:
            assert process.stdin is not None and process.stdout is not None
            process.stdin.write(json.dumps(arguments) + "\n")
            process.stdin.flush()
            line = process.stdout.readline()
        except BrokenPipeError:
            line = ""
        finally:
            self._idle.put((process, log))
        if not line:
            raise ReferenceWorkerError(f"reference worker died on {arguments[:3]}: {_tail(log)}")
        result = json.loads(line)
        if "error" in result:
            raise ReferenceWorkerError(f"reference worker failed on {arguments[:3]}: {result['error']}; {_tail(log)}")
        return result

    def close(self) -> None:
        for process, log in self._all:
            if process.stdin is not None and not process.stdin.closed:
                process.stdin.close()
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            log.close()

    def __enter__(self) -> ReferencePool:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close()


def _tail(log: IO[str], characters: int = 500) -> str:
    log.flush()
    log.seek(0)
    return log.read().strip()[-characters:]
