"""Ctrl-C and SIGTERM stop a run at its next safe point (the end of an epoch), after a checkpoint.

While :func:`deferred_interrupts` is active in the main thread, the first SIGINT or SIGTERM only sets
a flag; the trainer checks it after each epoch, writes a checkpoint and raises :class:`RunInterrupted`,
which the CLI turns into a one-line message and exit code 130. A second signal interrupts at once
(the last checkpoint on disk stays intact: checkpoints are written atomically).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType


class RunInterrupted(Exception):
    """A run stopped on a signal after checkpointing epoch ``epoch``."""

    def __init__(self, signal_name: str, epoch: int, run_directory: str) -> None:
        super().__init__(
            f"stopped by {signal_name} after epoch {epoch}, checkpoint written; continue with --resume "
            f"(run directory {run_directory})"
        )
        self.epoch = epoch


class Stopped(KeyboardInterrupt):
    """SIGINT or SIGTERM outside a run's epochs (while starting, cloning, evaluating), or a second signal."""

    def __init__(self, signal_name: str) -> None:
        super().__init__(signal_name)
        self.signal_name = signal_name


def stop_on_signals() -> None:
    """Make SIGINT and SIGTERM raise :class:`Stopped` (the CLI's handling outside :func:`deferred_interrupts`),
    so that a run stopped before its first epoch says so in one line instead of dying silently."""
    if threading.current_thread() is not threading.main_thread():
        return

    def handle(number: int, frame: FrameType | None) -> None:
        raise Stopped(signal.Signals(number).name)

    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, handle)


class InterruptFlag:
    """The signal received while deferring, if any."""

    def __init__(self) -> None:
        self.signal_name: str | None = None


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[InterruptFlag]:
    """Defer SIGINT/SIGTERM to the next safe point (a no-op outside the main thread)."""
    flag = InterruptFlag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = {number: signal.getsignal(number) for number in (signal.SIGINT, signal.SIGTERM)}

    def handle(number: int, frame: FrameType | None) -> None:
        if flag.signal_name is not None:  # a second signal: stop now
            signal.signal(number, previous[signal.Signals(number)])
            signal.raise_signal(number)
            return
        flag.signal_name = signal.Signals(number).name

    for number in previous:
        signal.signal(number, handle)
    try:
        yield flag
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
