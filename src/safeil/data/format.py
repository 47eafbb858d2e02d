"""The on-disk format of expert datasets (HDF5 through h5py, no pickle), and its writer.

The layout is documented in ``docs/data_format.md``; in short, the first 512 bytes are a text header
block (an HDF5 user block, which HDF5 ignores): the line ``safeil.expert_dataset``, a JSON line with
``format_version``, ``hdf5_offset`` (512), ``hdf5_bytes`` and the ``sha256`` of those bytes, and the
SHA-256 of that JSON line. The HDF5 data that follows is::

    /                      attrs: format="safeil.expert_dataset", format_version=1, env_id, metadata (JSON),
                                  num_trajectories, created_by, sha256 (of the header, below)
    /spaces/observation_low, observation_high   [obs_dim] float64 (may be +-inf)
    /spaces/action_low, action_high             [act_dim] float64
    /trajectories/000000/  attrs: expert, seed (absent when unknown), length, episode_return, episode_cost,
                                  sha256 (of the arrays and these attrs)
        observations [T+1, obs_dim] float64, actions [T, act_dim] float64, rewards [T] float64,
        costs [T] float64, terminations [T] bool, truncations [T] bool

:func:`write_dataset` writes to a temporary file and renames it, so a crash never leaves a partial file
under the target name. The digests and the header block are ``safeil.data.integrity``'s; the reader
that checks all of them before returning anything, :func:`read_dataset`, is ``safeil.data.reader``'s.
Their public names are importable from here too.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from safeil._processes import process_alive
from safeil.data.dataset import ExpertDataset, Trajectory
from safeil.data.integrity import (
    FORMAT_NAME,
    FORMAT_VERSION,
    HASH_CHUNK_BYTES,
    OPTIONAL_TRAJECTORY_ATTRIBUTES,
    ROOT_ATTRIBUTES,
    SPACE_ARRAYS,
    TRAJECTORY_ATTRIBUTES,
    USER_BLOCK_SIZE,
    canonical_json,
    content_checksum,
    header_checksum,
    seal,
    seal_handle,
    trajectory_checksum,
    trajectory_group_name,
    verify_seal,
)
from safeil.data.reader import read_content_checksum, read_dataset

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "HASH_CHUNK_BYTES",
    "OPTIONAL_TRAJECTORY_ATTRIBUTES",
    "ROOT_ATTRIBUTES",
    "SPACE_ARRAYS",
    "TRAJECTORY_ATTRIBUTES",
    "USER_BLOCK_SIZE",
    "canonical_json",
    "content_checksum",
    "header_checksum",
    "partial_prefix",
    "read_content_checksum",
    "read_dataset",
    "remove_stale_partials",
    "seal",
    "seal_handle",
    "trajectory_checksum",
    "trajectory_group_name",
    "verify_seal",
    "write_dataset",
]


def _provenance(trajectory: Trajectory) -> dict[str, Any]:
    return {
        "expert": trajectory.expert,
        "seed": None if trajectory.seed is None else int(trajectory.seed),
        "length": trajectory.length,
        "episode_return": trajectory.episode_return,
        "episode_cost": trajectory.episode_cost,
    }


def _created_by() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"safeil {version('safeil')}"
    except PackageNotFoundError:
        return "safeil"


def write_dataset(dataset: ExpertDataset, path: str | Path) -> Path:
    """Write ``dataset`` to ``path`` (HDF5), replacing any file there only once the write is complete.

    Returns:
        The path written.
    """
    path = Path(path)
    if not isinstance(dataset, ExpertDataset):
        raise TypeError(f"expected an ExpertDataset, got {type(dataset).__name__}")
    spaces = {
        "observation_low": np.asarray(dataset.observation_space.low, np.float64),
        "observation_high": np.asarray(dataset.observation_space.high, np.float64),
        "action_low": np.asarray(dataset.action_space.low, np.float64),
        "action_high": np.asarray(dataset.action_space.high, np.float64),
    }
    provenances = [_provenance(trajectory) for trajectory in dataset.trajectories]
    checksums = [
        trajectory_checksum(trajectory.arrays(), provenance)
        for trajectory, provenance in zip(dataset.trajectories, provenances, strict=True)
    ]
    root: dict[str, Any] = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "env_id": dataset.env_id,
        "metadata": canonical_json(dict(dataset.metadata)),
        "num_trajectories": dataset.num_trajectories,
        "created_by": _created_by(),
    }
    root["sha256"] = header_checksum(root, spaces, checksums)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_partials(path)
    # mkstemp creates the file with O_EXCL (never through a link planted at its name); h5py writes through
    # that same handle, which is renamed into place only once sealed.
    descriptor, name = tempfile.mkstemp(prefix=f"{partial_prefix(path)}{os.getpid()}-", dir=path.parent)
    temporary = Path(name)
    try:
        with os.fdopen(descriptor, "w+b") as handle:
            with h5py.File(handle, "w", userblock_size=USER_BLOCK_SIZE) as file:
                for key, value in root.items():
                    file.attrs[key] = value
                space_group = file.create_group("spaces")
                for space_name, array in spaces.items():
                    space_group.create_dataset(space_name, data=array)
                trajectory_groups = file.create_group("trajectories")
                for index, (trajectory, provenance, checksum) in enumerate(
                    zip(dataset.trajectories, provenances, checksums, strict=True)
                ):
                    group = trajectory_groups.create_group(trajectory_group_name(index))
                    for array_name, array in trajectory.arrays().items():
                        group.create_dataset(array_name, data=np.ascontiguousarray(array))
                    for key, value in provenance.items():
                        if value is not None:
                            group.attrs[key] = value
                    group.attrs["sha256"] = checksum
            seal_handle(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()
    return path


def partial_prefix(path: Path) -> str:
    """Name prefix of the temporary files a write to ``path`` goes through (``.NAME.partial-PID-…``)."""
    return f".{path.name}.partial-"


def remove_stale_partials(path: Path) -> list[Path]:
    """Delete the temporary files that writers of ``path`` left when killed (their PID no longer runs)."""
    removed = []
    for candidate in path.parent.glob(f"{partial_prefix(path)}*"):
        owner = candidate.name[len(partial_prefix(path)) :].split("-", 1)[0]
        if owner.isdigit() and not process_alive(int(owner)) and not candidate.is_symlink():
            candidate.unlink(missing_ok=True)
            removed.append(candidate)
    return removed
