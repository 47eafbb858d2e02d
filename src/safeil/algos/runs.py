"""Run directories: resolved config, ``progress.csv``, TensorBoard scalars and atomic checkpoints.

Layout of a run directory::

    config.json       the resolved OnPolicyConfig (written once, read back on resume)
    progress.csv      one row per epoch
    tensorboard/      the same scalars as TensorBoard events
    checkpoint.pt     latest full training state (torch.save of tensors and plain containers only;
                      loaded with weights_only=True, so no pickled code is ever executed)
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import torch

CONFIG_FILE = "config.json"
PROGRESS_FILE = "progress.csv"
CHECKPOINT_FILE = "checkpoint.pt"
TENSORBOARD_DIRECTORY = "tensorboard"


def atomic_write_bytes(path: Path, write: Any) -> None:
    """Write a file by calling ``write(file_object)`` on a temporary file in the same directory, then
    ``os.replace`` it over ``path``: a reader (or a run killed mid-write) sees the old or the new
    file, never a torn one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(descriptor, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp creates the file 0600; give the result the usual permissions (0666 less the umask).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_json_atomic(path: Path, value: Any) -> None:
    """Atomically write ``value`` as indented, key-sorted JSON (with a final newline)."""
    text = json.dumps(value, indent=2, sort_keys=True) + "\n"
    atomic_write_bytes(Path(path), lambda handle: handle.write(text.encode()))


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """Atomically ``torch.save`` a state made of tensors, numbers, strings, lists and dicts."""
    atomic_write_bytes(path, lambda handle: torch.save(state, handle))


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Load a checkpoint with ``weights_only=True`` (tensors and plain containers only)."""
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or "format" not in state:
        raise ValueError(f"{path} is not a safeil checkpoint")
    return state


def resolve_checkpoint(path: Path) -> Path:
    """A run directory resolves to its ``checkpoint.pt``; a file is returned as is."""
    path = Path(path)
    if path.is_dir():
        return path / CHECKPOINT_FILE
    return path


class ProgressLog:
    """``progress.csv`` plus TensorBoard scalars, one row per epoch.

    Row ``k`` is written when epoch ``k`` completes. On resume from a checkpoint taken after
    ``completed_epochs`` epochs, rows beyond it (written by a run that was killed before its next
    checkpoint) are dropped, and so are TensorBoard events after that step.
    """

    def __init__(self, directory: Path, completed_epochs: int, tensorboard: bool = True) -> None:
        self.path = directory / PROGRESS_FILE
        self.columns: list[str] | None = None
        if self.path.exists():
            with self.path.open(newline="") as handle:
                reader = csv.DictReader(handle)
                kept = [row for row in reader if int(float(row["epoch"])) <= completed_epochs]
                self.columns = list(reader.fieldnames or []) or None
            # Rewritten atomically: a crash here must not lose the rows that are kept.
            text = io.StringIO(newline="")
            if self.columns:
                writer = csv.DictWriter(text, fieldnames=self.columns)
                writer.writeheader()
                writer.writerows(kept)
            atomic_write_bytes(self.path, lambda handle: handle.write(text.getvalue().encode()))
        self.writer: Any = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(
                log_dir=str(directory / TENSORBOARD_DIRECTORY),
                purge_step=completed_epochs + 1 if completed_epochs else None,
            )

    def write(self, row: dict[str, float]) -> None:
        if self.columns is None:
            self.columns = list(row)
            with self.path.open("w", newline="") as handle:
                csv.DictWriter(handle, fieldnames=self.columns).writeheader()
        with self.path.open("a", newline="") as handle:
            csv.DictWriter(handle, fieldnames=self.columns, extrasaction="ignore", restval="").writerow(row)
        if self.writer is not None:
            epoch = int(row["epoch"])
            for key, value in row.items():
                if key != "epoch":
                    self.writer.add_scalar(key, float(value), global_step=epoch)
            self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def read_progress(directory: Path) -> list[dict[str, float]]:
    """Rows of ``progress.csv`` as floats."""
    with (Path(directory) / PROGRESS_FILE).open(newline="") as handle:
        return [{key: float(value) for key, value in row.items()} for row in csv.DictReader(handle)]
