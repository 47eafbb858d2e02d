"""A finished job's record: the small, committed part of its run, written atomically under the records root.

A record directory holds the command's ``record_files`` copied from the run, the slim final policy of a
training run (``policy.pt``, :func:`safeil.algos.policy_files.export_policy`), the summary, SHA-256 and
content digest of a dataset (``dataset.json``), and ``job.json``: the job's grid, command, parameters, inputs, command
line (paths relative to the runs root), each record file's SHA-256, and under ``"run"`` the host, the Ray
node and the wall time (of the whole run: a resumed run's logged epochs count), the only fields that
differ between two runs of the same job.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from safeil.algos.runs import EVALUATION_FILE, write_json_atomic
from safeil.sweep.campaign import Job
from safeil.sweep.commands import DATASET_FILE, DATASET_PRODUCT, DATASET_RECORD_FILE, JOB_FILE, POLICY_FILE, RUN_PRODUCT
from safeil.sweep.jobs import Roots

STAGING_SUFFIX = ".partial"
"""A record being written is staged in ``.<name>.<random>.partial`` beside its target, then renamed."""

VOLATILE_JOB_KEY = "run"
"""The ``job.json`` key whose content (host, wall time, attempt) differs between identical runs."""


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _dataset_summary(path: Path) -> dict[str, Any]:
    from safeil.commands.data import summarise
    from safeil.data.format import read_content_checksum, read_dataset
    from safeil.data.integrity import array_checksums

    dataset = read_dataset(path)
    limit = dataset.metadata.get("label_limit")
    label_limit = float(limit) if isinstance(limit, int | float) else None
    summary = summarise(dataset, label_limit, bins=8)
    return {
        "file": DATASET_FILE,
        "sha256": file_sha256(path),
        "content_sha256": read_content_checksum(path),
        "array_sha256": array_checksums([trajectory.arrays() for trajectory in dataset.trajectories]),
        "bytes": path.stat().st_size,
        **summary,
    }


def _fill_record(job: Job, run_directory: Path, staging: Path) -> None:
    for name in job.command.record_files:
        optional = name.endswith("?")
        name = name.rstrip("?")
        source = run_directory / name
        if source.is_file():
            shutil.copyfile(source, staging / name)
        elif not optional:
            raise FileNotFoundError(f"{job.directory}: the finished run has no {name}")
    if job.command.product == RUN_PRODUCT:
        from safeil.algos.policy_files import export_policy

        export_policy(run_directory, staging / POLICY_FILE)
    elif job.command.product == DATASET_PRODUCT:
        write_json_atomic(staging / DATASET_RECORD_FILE, _dataset_summary(run_directory / DATASET_FILE))
    else:
        shutil.copyfile(run_directory / EVALUATION_FILE, staging / EVALUATION_FILE)


def _input_datasets(
    roots: Roots, inputs: Mapping[str, Sequence[str]], checksum: Callable[[Path], str] = file_sha256
) -> dict[str, str]:
    """``checksum`` (the file's SHA-256, or its content digest) of each dataset the job read, by its path
    relative to the runs root."""
    return {
        path: checksum(roots.runs / path)
        for paths in inputs.values()
        for path in paths
        if path.endswith(DATASET_FILE) and (roots.runs / path).is_file()
    }


def _content_checksum(path: Path) -> str:
    from safeil.data.format import read_content_checksum

    return read_content_checksum(path)


def _staging_prefix(target: Path) -> str:
    return f".{target.name}."


def _retired(target: Path) -> Path:
    return target.with_name(f".{target.name}.retired")


def remove_stale_staging(target: Path) -> list[Path]:
    """Remove what a writer of ``target``'s record killed mid-write left beside it; return what was removed.

    Only one worker runs a job at a time (the runs root is locked, :mod:`safeil.sweep.runner`), so whatever
    staging or retired directory of this record exists before a write starts belongs to a dead writer.
    """
    prefix, removed = _staging_prefix(target), list[Path]()
    if not target.parent.is_dir():
        return removed
    for path in target.parent.iterdir():
        middle = path.name[len(prefix) : -len(STAGING_SUFFIX)]
        staging = path.name.startswith(prefix) and path.name.endswith(STAGING_SUFFIX) and "." not in middle
        if staging or path == _retired(target):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def write_directory_atomic(target: Path, fill: Callable[[Path], None]) -> Path:
    """Replace the directory ``target`` whole by one that ``fill(staging)`` writes: staged beside it, then
    renamed, so a reader sees the old or the new directory, never a mixture (a record, a carry)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_staging(target)
    staging = Path(tempfile.mkdtemp(prefix=_staging_prefix(target), suffix=STAGING_SUFFIX, dir=target.parent))
    try:
        fill(staging)
        if target.exists():
            retired = _retired(target)
            target.rename(retired)
            staging.rename(target)
            shutil.rmtree(retired, ignore_errors=True)
        else:
            staging.rename(target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target


def write_record(
    job: Job, roots: Roots, command_line: Sequence[str], inputs: Mapping[str, Sequence[str]], run: Mapping[str, Any]
) -> Path:
    """Write the record of a finished job (replacing an older one whole) and return its directory."""

    def fill(staging: Path) -> None:
        _fill_record(job, roots.run(job), staging)
        files = {path.name: file_sha256(path) for path in sorted(staging.iterdir())}
        write_json_atomic(
            staging / JOB_FILE,
            {
                "grid": job.grid,
                "command": job.command.name,
                "parameters": dict(job.parameters),
                "inputs": {role: list(directories) for role, directories in job.inputs.items()},
                # Which data it used: a dataset rebuilt on another machine may differ (docs/sweep.md).
                "input_datasets": _input_datasets(roots, inputs),
                # The same trajectories give the same content digest, whatever the file's metadata says.
                "input_dataset_contents": _input_datasets(roots, inputs, _content_checksum),
                # Without --resume, which says only how this attempt started.
                "command_line": ["safeil", *(word for word in command_line if word != "--resume")],
                "files": files,
                VOLATILE_JOB_KEY: dict(run),
            },
        )

    return write_directory_atomic(roots.record(job), fill)


def read_dataset_record(record_directory: Path) -> dict[str, Any]:
    """``dataset.json`` of a dataset job's record (empty when there is none)."""
    try:
        value = json.loads((Path(record_directory) / DATASET_RECORD_FILE).read_text())
    except (OSError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}


def read_job_record(record_directory: Path) -> dict[str, Any] | None:
    """``job.json`` of a record, or None when there is none (or it is unreadable)."""
    try:
        value = json.loads((Path(record_directory) / JOB_FILE).read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def rebuilt_dataset_note(job: Job, roots: Roots) -> str:
    """What a sweep says of a done dataset it built again on this machine (its record is never replaced).

    The same recipe and experts give the same trajectories on one machine, but not always on another: the
    experts' sampled actions go through torch's CPU kernels, whose rounding depends on the processor, and
    the tasks' chaotic contacts turn a last-bit difference into another episode. Same trajectories may
    still make another file: its metadata names where the experts were read from (their run directories,
    or on a fresh clone their records' policies). The content digest tells the two apart; when it differs
    while every trajectory's seed, return and cost agree, the per-array digests name the arrays that
    differ. A record written before the content digest existed is compared by each trajectory's seed,
    return and cost (docs/sweep.md)."""
    recorded = read_dataset_record(roots.record(job))
    path = roots.run(job) / DATASET_FILE
    rebuilt = file_sha256(path)
    if recorded.get("sha256") == rebuilt:
        return "rebuilt, identical to its record"
    recorded_file = str(recorded.get("sha256"))[:12]
    content = _content_checksum(path)
    if recorded.get("content_sha256") == content:
        return (
            f"rebuilt with the same trajectories as its record (content SHA-256 {content[:12]}); the file "
            f"differs in its metadata only (SHA-256 {rebuilt[:12]}, its record's {recorded_file})"
        )
    summary = _dataset_summary(path)
    if _trajectory_rows(recorded.get("trajectories")) == _trajectory_rows(summary["trajectories"]):
        if "content_sha256" not in recorded:
            return (
                f"rebuilt with the same seed, return and cost in every trajectory as its record; the file's "
                f"SHA-256 {rebuilt[:12]} is not its record's {recorded_file}, which has no content digest to "
                "compare in full"
            )
        return (
            f"rebuilt with the same seed, return and cost in every trajectory as its record, but other bytes in "
            f"{_differing_arrays(recorded, summary)} (content SHA-256 {content[:12]}, its record's "
            f"{str(recorded['content_sha256'])[:12]}); jobs that use it train on the rebuilt dataset, and the record "
            "is kept"
        )
    return (
        f"rebuilt on this machine with other trajectories than its record (SHA-256 {rebuilt[:12]}, not "
        f"{recorded_file}); jobs that use it train on the rebuilt dataset, and the record is kept"
    )


def _differing_arrays(recorded: dict[str, Any], rebuilt: dict[str, Any]) -> str:
    """Which arrays of two dataset summaries differ, by their per-array digests: "its actions and
    observations"; "its arrays" when the record has no such digests; its space bounds or environment
    (the rest of the content digest) when every array agrees."""
    theirs, ours = recorded.get("array_sha256"), rebuilt.get("array_sha256")
    if not isinstance(theirs, dict) or not isinstance(ours, dict):
        return "its arrays"
    differing = sorted(name for name in ours if theirs.get(name) != ours[name])
    return "its " + " and ".join(differing) if differing else "its space bounds or environment id"


def _trajectory_rows(trajectories: Any) -> list[tuple[Any, ...]] | None:
    """``(expert, seed, length, return, cost)`` of each trajectory of a dataset summary, in order."""
    if not isinstance(trajectories, list):
        return None
    keys = ("expert", "seed", "length", "episode_return", "episode_cost")
    return [tuple(row.get(key) for key in keys) for row in trajectories if isinstance(row, dict)]
