"""An exclusive lock on a run directory, held for a run's lifetime (``fcntl.flock`` on ``run.lock``).

A second process that writes into the same directory is refused with the holder's PID. The kernel
releases a flock when its holder dies, however it dies, so a lock file left by a killed run is simply
taken over; the PID it names is reported. Within one process the lock is reentrant (imitation holds it
around the trainer, which takes it too).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import sys
from collections.abc import Iterator
from pathlib import Path

LOCK_FILE = "run.lock"

_held: dict[Path, int] = {}  # run directory -> nesting depth in this process


class RunLockedError(RuntimeError):
    """Another live process holds the run directory."""


def _read_pid(handle: int) -> int | None:
    os.lseek(handle, 0, os.SEEK_SET)
    text = os.read(handle, 64).decode(errors="replace").strip()
    return int(text) if text.isdigit() else None


@contextlib.contextmanager
def run_directory_lock(directory: Path) -> Iterator[None]:
    """Hold the exclusive lock of ``directory`` (created if needed) while the block runs.

    Raises:
        RunLockedError: when another live process holds it, naming that process.
    """
    directory = Path(directory).resolve()
    if directory in _held:
        _held[directory] += 1
        try:
            yield
        finally:
            _held[directory] -= 1
        return
    directory.mkdir(parents=True, exist_ok=True)
    handle = os.open(directory / LOCK_FILE, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_pid(handle)
            raise RunLockedError(
                f"{directory} is in use by process {holder if holder is not None else '(unknown)'}; "
                "wait for it to finish, or choose another --out"
            ) from None
        previous = _read_pid(handle)
        if previous is not None and previous != os.getpid():
            print(f"note: took over the lock of {directory} from process {previous}, which is gone", file=sys.stderr)
        os.ftruncate(handle, 0)
        os.lseek(handle, 0, os.SEEK_SET)
        os.write(handle, f"{os.getpid()}\n".encode())
        _held[directory] = 1
        try:
            yield
        finally:
            del _held[directory]
            os.ftruncate(handle, 0)
            fcntl.flock(handle, fcntl.LOCK_UN)
    finally:
        os.close(handle)
