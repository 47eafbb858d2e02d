"""Run directories: resolved config, ``progress.csv``, TensorBoard scalars and atomic checkpoints.

Layout of a run directory::

    config.json       the resolved OnPolicyConfig (written once, read back on resume)
    progress.csv      one row per epoch
    tensorboard/      the same scalars as TensorBoard events
    checkpoint.pt     latest full training state (torch.save of tensors and plain containers only;
                      loaded with weights_only=True, so no pickled code is ever executed), behind a
                      header line with the SHA-256 of that payload, verified on every load
    checkpoint.previous.pt  the checkpoint before it, which resume falls back to when the latest fails
                      its check (a run killed while writing, a damaged file)
    imitation.json    imitation runs: the resolved ImitationConfig
    evaluation.json   imitation runs, once finished: the final evaluation
    behavior_cloning.json  imitation runs with a behaviour-cloned start: the clone's evaluation
    run.lock          the lock of a live run (safeil.algos.run_lock)
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

# The run directory's file names, defined here only (training, evaluation, report and sweep import them).
CONFIG_FILE = "config.json"
PROGRESS_FILE = "progress.csv"
CHECKPOINT_FILE = "checkpoint.pt"
PREVIOUS_CHECKPOINT_FILE = "checkpoint.previous.pt"
TENSORBOARD_DIRECTORY = "tensorboard"
IMITATION_CONFIG_FILE = "imitation.json"
"""Imitation runs: the resolved :class:`~safeil.algos.imitation.ImitationConfig`."""
EVALUATION_FILE = "evaluation.json"
"""A finished run's final evaluation (imitation runs; a sweep's ``eval`` jobs too)."""
BEHAVIOR_CLONING_FILE = "behavior_cloning.json"
"""Imitation runs with a behaviour-cloned start: the clone's own evaluation."""
CANDIDATES_DIRECTORY = "candidates"
"""Runs with a confidence: the slim policy snapshots the delivery selects from (``epoch-NNNNNN.pt``)."""
DELIVERED_POLICY_FILE = "delivered.pt"
"""Runs with a confidence: the selected candidate, the run's policy from then on (:func:`resolve_checkpoint`)."""
DELIVERY_FILE = "delivery.json"
"""Runs with a confidence: every candidate's selection episodes, the choice and the safety test."""
CHECKPOINT_MAGIC = b"safeil-checkpoint\n"
PROGRESS_ROW_KEY = "progress_row"
"""A checkpoint's copy of its epoch's ``progress.csv`` row (:class:`ProgressLog`)."""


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


class CheckpointError(ValueError):
    """A checkpoint that fails its checks; the message is one line naming the file and the check."""

    def __init__(self, path: Path, problem: str) -> None:
        super().__init__(f"{path}: not a usable checkpoint: {problem}")
        self.path = path
        self.problem = problem


def encode_checkpoint(state: dict[str, Any]) -> bytes:
    """The file content of a checkpoint: ``CHECKPOINT_MAGIC``, a JSON line with the payload's length and
    SHA-256, then the payload (``torch.save`` of ``state``)."""
    import torch  # here and below, not with the module: the run-directory names load without torch (the CLI)

    buffer = io.BytesIO()
    torch.save(state, buffer)
    payload = buffer.getvalue()
    header = json.dumps({"bytes": len(payload), "sha256": hashlib.sha256(payload).hexdigest()}, sort_keys=True)
    return CHECKPOINT_MAGIC + header.encode() + b"\n" + payload


def save_checkpoint(path: Path, state: dict[str, Any], keep_previous: bool = False) -> None:
    """Atomically write a state made of tensors, numbers, strings, lists and dicts, with its checksum.

    With ``keep_previous``, the checkpoint already at ``path`` is kept as ``PREVIOUS_CHECKPOINT_FILE``
    next to it, if it verifies; killed between the two renames, a run still has that one to resume from.
    A damaged checkpoint at ``path`` is overwritten instead, so that it never replaces a good previous one.
    """
    content = encode_checkpoint(state)
    path = Path(path)
    if keep_previous and path.exists() and checkpoint_verifies(path):
        os.replace(path, path.with_name(PREVIOUS_CHECKPOINT_FILE))
    atomic_write_bytes(path, lambda handle: handle.write(content))


def checkpoint_verifies(path: Path) -> bool:
    """Whether the checkpoint at ``path`` passes its checksum (without loading it: this runs every epoch)."""
    try:
        _checked_payload(path, path.read_bytes())
    except (CheckpointError, OSError):
        return False
    return True


def _checked_payload(path: Path, content: bytes) -> bytes:
    """The ``torch.save`` payload of a checkpoint's ``content``, after its header's length and SHA-256 checks."""
    if content.startswith(CHECKPOINT_MAGIC):
        header_end = content.find(b"\n", len(CHECKPOINT_MAGIC))
        try:
            header = json.loads(content[len(CHECKPOINT_MAGIC) : header_end])
            expected_bytes, expected_digest = int(header["bytes"]), str(header["sha256"])
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            raise CheckpointError(path, "its header line is damaged") from None
        payload = content[header_end + 1 :]
        if len(payload) != expected_bytes:
            raise CheckpointError(path, f"{len(payload)} payload bytes, the header says {expected_bytes} (truncated?)")
        if hashlib.sha256(payload).hexdigest() != expected_digest:
            raise CheckpointError(path, "SHA-256 mismatch of its payload (the file was altered or damaged)")
    elif content.startswith(b"PK\x03\x04"):
        payload = content  # a checkpoint written before checksums: a bare torch.save archive
    elif not content:
        raise CheckpointError(path, "the file is empty")
    else:
        raise CheckpointError(path, f"not a safeil checkpoint (it starts with {content[:16]!r})")
    return payload


def decode_checkpoint(path: Path, content: bytes) -> dict[str, Any]:
    """Verify and load a checkpoint's ``content`` (read from ``path``, named in errors)."""
    import torch

    payload = _checked_payload(path, content)
    try:
        state = torch.load(io.BytesIO(payload), map_location="cpu", weights_only=True)
    except Exception as error:  # torch reports a damaged archive with several exception types
        raise CheckpointError(path, f"torch cannot read it ({type(error).__name__})") from None
    if not isinstance(state, dict) or "format" not in state:
        raise CheckpointError(path, "it holds no safeil training state")
    bad = _non_finite_tensor(state)
    if bad is not None:
        raise CheckpointError(path, f"non-finite values in {bad}")
    return state


def _non_finite_tensor(value: Any, where: str = "state") -> str | None:
    """The location of the first floating tensor with NaN/inf in a nested state, or None."""
    import torch

    if isinstance(value, torch.Tensor):
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            return where
    elif isinstance(value, dict):
        for key, item in value.items():
            found = _non_finite_tensor(item, f"{where}/{key}")
            if found is not None:
                return found
    elif isinstance(value, list | tuple):
        for index, item in enumerate(value):
            found = _non_finite_tensor(item, f"{where}/{index}")
            if found is not None:
                return found
    return None


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Load a checkpoint with ``weights_only=True`` (tensors and plain containers only), verified.

    Raises:
        FileNotFoundError: when there is no file at ``path``.
        CheckpointError: when it fails a check (header, length, SHA-256, torch's reader, non-finite weights).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    return decode_checkpoint(path, path.read_bytes())


def load_resume_checkpoint(run_directory: Path) -> tuple[dict[str, Any], Path]:
    """The state to resume a run from: its latest checkpoint, or the previous one when the latest is
    missing or fails its check (said on stderr).

    Raises:
        FileNotFoundError: when the run directory holds neither.
        CheckpointError: when neither is good, naming each file and the check it failed.
    """
    run_directory = Path(run_directory)
    problems = []
    for name in (CHECKPOINT_FILE, PREVIOUS_CHECKPOINT_FILE):
        candidate = run_directory / name
        try:
            state = load_checkpoint(candidate)
        except FileNotFoundError:
            problems.append(f"{name} is missing")
            continue
        except CheckpointError as error:
            problems.append(f"{name}: {error.problem}")
            continue
        if name == PREVIOUS_CHECKPOINT_FILE:
            print(
                f"warning: {problems[0]}; resuming from {name} (epoch {int(state['epoch'])})",
                file=sys.stderr,
            )
        return state, candidate
    if all(problem.endswith("is missing") for problem in problems):
        raise FileNotFoundError(f"no checkpoint in {run_directory} to resume from")
    raise CheckpointError(run_directory, "no good checkpoint to resume from (" + "; ".join(problems) + ")")


def write_config_record(path: Path, record: dict[str, Any]) -> None:
    """Write a resolved config (its JSON-ready dict) as the run's record: indented, key-sorted JSON."""
    Path(path).write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")


def start_or_resume(
    run_directory: Path,
    config_file: str,
    record: dict[str, Any],
    read_record: Callable[[dict[str, Any]], dict[str, Any]],
    resume: bool,
) -> None:
    """Open ``run_directory`` for a new run, or check that the run to resume there is the same run.

    A new run is refused in a directory that already holds a checkpoint; otherwise the directory is
    created and ``record`` written to ``config_file``. On resume, the recorded config read back through
    ``read_record`` (the config's own parser and dict form, so its defaults and checks apply as to
    ``record``) must equal ``record``. The checkpoint itself is loaded by the trainer.

    Args:
        run_directory: the run directory.
        config_file: the record's file name in it (``CONFIG_FILE``, ``IMITATION_CONFIG_FILE``).
        record: the JSON-ready dict of the config the caller runs.
        read_record: the recorded JSON object to the dict of the config it describes.
        resume: whether the caller resumes the run.
    """
    run_directory = Path(run_directory)
    path = run_directory / config_file
    if resume:
        if read_record(json.loads(path.read_text())) != record:
            raise ValueError(f"config differs from the run's {path}; resume with the saved config")
        return
    if (run_directory / CHECKPOINT_FILE).exists():
        raise ValueError(f"{run_directory} already holds a run; resume it or choose another directory")
    run_directory.mkdir(parents=True, exist_ok=True)
    write_config_record(path, record)


def resolve_checkpoint(path: Path) -> Path:
    """A run directory resolves to its delivered policy when it has one (a run with a confidence,
    ``safeil.algos.delivery``), else to its ``checkpoint.pt``; a file is returned as is."""
    path = Path(path)
    if path.is_dir():
        delivered = path / DELIVERED_POLICY_FILE
        return delivered if delivered.is_file() else path / CHECKPOINT_FILE
    return path


def candidate_file(run_directory: Path, epoch: int) -> Path:
    """The candidate policy kept after ``epoch``."""
    return Path(run_directory) / CANDIDATES_DIRECTORY / f"epoch-{epoch:06d}.pt"


class ProgressLog:
    """``progress.csv`` plus TensorBoard scalars, one row per epoch.

    Row ``k`` is written when epoch ``k`` completes, just after its checkpoint if one is due. On resume
    from a checkpoint taken after ``completed_epochs`` epochs, rows beyond it (written by a run that was
    killed before its next checkpoint) are dropped, and so are TensorBoard events after that step. A run
    killed between the checkpoint and its row lacks that row: ``checkpointed_row``, the checkpoint's copy
    (``PROGRESS_ROW_KEY``), is written in its place, its checkpoint time unknown (NaN).
    """

    def __init__(
        self,
        directory: Path,
        completed_epochs: int,
        tensorboard: bool = True,
        checkpointed_row: dict[str, float] | None = None,
    ) -> None:
        self.path = directory / PROGRESS_FILE
        self.columns: list[str] | None = None
        kept: list[dict[str, str]] = []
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
        last_epoch = int(float(kept[-1]["epoch"])) if kept else 0
        if checkpointed_row is not None and last_epoch < completed_epochs == int(checkpointed_row["epoch"]):
            self.write(checkpointed_row)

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
