"""Reading an expert dataset file: every check of ``docs/data_format.md`` ("Loading and its errors"), in order.

:func:`read_dataset` reads the whole file into memory and validates it before returning anything:
the header block and the SHA-256 of the whole HDF5 data (:func:`~safeil.data.integrity.verify_seal`,
before HDF5 parses a byte of it), the schema and dtypes, the header digest, every trajectory's digest,
then shapes, lengths, finite values and bounds (see :class:`~safeil.data.dataset.ExpertDataset`), then
the recorded returns and costs. Any problem raises the specific
:class:`~safeil.data.errors.DatasetError` subclass naming the file and the trajectory.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import h5py
import numpy as np

from safeil.data.dataset import ARRAY_DTYPES, ARRAY_NAMES, ExpertDataset, Trajectory, box_space
from safeil.data.errors import (
    ChecksumError,
    DatasetError,
    EmptyDatasetError,
    LengthError,
    MetadataError,
    SchemaError,
    ShapeError,
    UnreadableFileError,
)
from safeil.data.integrity import (
    FORMAT_NAME,
    FORMAT_VERSION,
    OPTIONAL_TRAJECTORY_ATTRIBUTES,
    ROOT_ATTRIBUTES,
    SPACE_ARRAYS,
    TRAJECTORY_ATTRIBUTES,
    content_checksum,
    header_checksum,
    trajectory_checksum,
    trajectory_group_name,
    verify_seal,
)

_Read = TypeVar("_Read")


def read_dataset(path: str | Path) -> ExpertDataset:
    """Read and fully validate the dataset at ``path``; nothing is returned from a damaged file.

    Raises:
        FileNotFoundError: when there is no file at ``path``.
        DatasetError: the specific subclass (``EmptyDatasetError``, ``TruncatedFileError``,
            ``UnreadableFileError``, ``SchemaError``, ``ChecksumError``, ``ShapeError``, ``LengthError``,
            ``NonFiniteError``, ``BoundsError``, ``MetadataError``), naming the file and the trajectory.
    """
    return _read_verified(Path(path), _read_open_file)


def _read_verified(path: Path, read: Callable[[h5py.File, int], _Read]) -> _Read:
    """``read(file, hdf5_bytes)`` on the HDF5 file at ``path`` once its file digest verifies, with every
    failure raised as the ``DatasetError`` that names the file."""
    if not path.is_file():
        raise FileNotFoundError(f"no dataset file at {path}")
    with path.open("rb") as handle:
        try:
            hdf5_bytes = verify_seal(handle)
        except DatasetError as error:
            raise error.located(path=path) from None
        handle.seek(0)
        try:
            # h5py parses through the same handle whose bytes were just verified (a writer replaces a
            # dataset by renaming a new file over it, which leaves this handle on the verified one).
            file = h5py.File(handle, "r")
        except OSError as error:
            raise UnreadableFileError(f"not a readable HDF5 file ({error})", path=path) from None
        try:
            with file:
                return read(file, hdf5_bytes)
        except DatasetError as error:
            raise error.located(path=path) from None
        except (OSError, KeyError, RuntimeError, TypeError, UnicodeDecodeError) as error:
            # h5py reports inconsistent object headers, heaps and B-trees this way, mid-read.
            raise UnreadableFileError(
                f"the HDF5 structure is inconsistent ({type(error).__name__}: {error})", path=path
            ) from None


def _keys_exactly(group: h5py.Group, expected: tuple[str, ...], where: str) -> None:
    actual = set(group.keys())
    missing, unexpected = sorted(set(expected) - actual), sorted(actual - set(expected))
    if missing or unexpected:
        raise SchemaError(f"{where} must hold exactly {list(expected)}; missing {missing}, unexpected {unexpected}")


def _attributes(
    attributes: h5py.AttributeManager, required: tuple[str, ...], optional: tuple[str, ...], where: str
) -> dict[str, Any]:
    values = {key: attributes[key] for key in attributes.keys()}
    missing = sorted(set(required) - set(values))
    unexpected = sorted(set(values) - set(required) - set(optional))
    if missing or unexpected:
        raise SchemaError(f"{where} attributes: missing {missing}, unexpected {unexpected}")
    return values


def _typed(value: Any, kind: type, name: str) -> Any:
    if kind is str:
        if isinstance(value, bytes):
            value = value.decode()
        if not isinstance(value, str):
            raise SchemaError(f"attribute {name} must be a string, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
            raise SchemaError(f"attribute {name} must be an integer, got {value!r}")
        return int(value)
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise SchemaError(f"attribute {name} must be a number, got {value!r}")
    return float(value)


def _read_array(group: h5py.Group, name: str, dtype: np.dtype, where: str, file_size: int) -> np.ndarray:
    node = group[name]
    if not isinstance(node, h5py.Dataset):
        raise SchemaError(f"{where}/{name} must be an array, got a {type(node).__name__}")
    if node.dtype != dtype:
        raise SchemaError(f"{where}/{name} must have dtype {dtype}, got {node.dtype}")
    # Arrays are stored uncompressed, so none can be larger than the file; a damaged shape field must
    # not make the reader allocate (and zero-fill) gigabytes.
    if node.nbytes > file_size:
        raise UnreadableFileError(
            f"{where}/{name} claims shape {node.shape} ({node.nbytes} bytes), more than the whole file ({file_size} "
            "bytes): the HDF5 structure is damaged"
        )
    return np.asarray(node[()])


def read_content_checksum(path: str | Path) -> str:
    """The content digest of the dataset file at ``path`` (``safeil.data.integrity.content_checksum``),
    from its verified file digest and header digest, without loading its arrays: what a learner would read
    from it, whatever its metadata says.

    Raises:
        FileNotFoundError: when there is no file at ``path``.
        DatasetError: as :func:`read_dataset`, for a damaged file or header.
    """
    return _read_verified(Path(path), _content_of_open_file)


def _content_of_open_file(file: h5py.File, hdf5_bytes: int) -> str:
    root = _read_root(file)
    spaces = _read_spaces(file, hdf5_bytes)
    _, trajectory_checksums = _trajectory_list(file, root, spaces)
    return content_checksum(root["env_id"], spaces, trajectory_checksums)


def _read_open_file(file: h5py.File, file_size: int) -> ExpertDataset:
    """Validate and load an open file whose HDF5 data (``file_size`` bytes) passed :func:`verify_seal`."""
    root = _read_root(file)
    _keys_exactly(file, ("spaces", "trajectories"), "the root group")
    spaces = _read_spaces(file, file_size)
    names, stored_checksums = _trajectory_list(file, root, spaces)
    trajectories: list[Trajectory] = []
    recorded: list[dict[str, Any]] = []
    for index, name in enumerate(names):
        trajectory, provenance = _read_trajectory(file, index, name, stored_checksums[index], file_size)
        recorded.append(provenance)
        trajectories.append(trajectory)
    dataset = _make_dataset(root, spaces, trajectories, _metadata(root), names)
    _check_recorded_totals(trajectories, recorded, names)
    return dataset


def _read_root(file: h5py.File) -> dict[str, Any]:
    """The root attributes, typed, after the format name and version checks."""
    root_values = _attributes(file.attrs, ROOT_ATTRIBUTES, (), "the root group")
    file_format = _typed(root_values["format"], str, "format")
    if file_format != FORMAT_NAME:
        raise SchemaError(f"not a safeil expert dataset: format is {file_format!r}, expected {FORMAT_NAME!r}")
    version = _typed(root_values["format_version"], int, "format_version")
    if version != FORMAT_VERSION:
        raise SchemaError(f"unsupported format_version {version}; this safeil reads version {FORMAT_VERSION}")
    return {
        "format": file_format,
        "format_version": version,
        "env_id": _typed(root_values["env_id"], str, "env_id"),
        "metadata": _typed(root_values["metadata"], str, "metadata"),
        "num_trajectories": _typed(root_values["num_trajectories"], int, "num_trajectories"),
        "created_by": _typed(root_values["created_by"], str, "created_by"),
        "sha256": _typed(root_values["sha256"], str, "sha256"),
    }


def _read_spaces(file: h5py.File, file_size: int) -> dict[str, np.ndarray]:
    """The four ``/spaces`` bound arrays, each pair ``[D]``, ordered and without NaN."""
    _keys_exactly(file["spaces"], SPACE_ARRAYS, "/spaces")
    spaces = {
        name: _read_array(file["spaces"], name, np.dtype(np.float64), "/spaces", file_size) for name in SPACE_ARRAYS
    }
    for prefix in ("observation", "action"):
        low, high = spaces[f"{prefix}_low"], spaces[f"{prefix}_high"]
        if low.ndim != 1 or low.shape != high.shape or low.size == 0:
            raise ShapeError(
                f"/spaces/{prefix}_low and _high must have the same shape [D], got {low.shape}, {high.shape}"
            )
        if np.isnan(low).any() or np.isnan(high).any() or (low > high).any():
            raise SchemaError(f"/spaces/{prefix}_low/_high must be ordered bounds without NaN")
    return spaces


def _trajectory_list(
    file: h5py.File, root: dict[str, Any], spaces: dict[str, np.ndarray]
) -> tuple[tuple[str, ...], list[str]]:
    """The trajectory group names, in order, and their stored digests, once the header digest over those
    digests matches and the groups are exactly ``000000 ... num_trajectories - 1``."""
    group_names = sorted(file["trajectories"].keys())
    if not group_names:
        raise EmptyDatasetError(f"the file holds no trajectories (num_trajectories = {root['num_trajectories']})")
    # The header checksum only needs the stored trajectory digests, so it is verified before any array
    # is read: a damaged count or bound is reported as such, and never drives an allocation.
    stored_checksums = []
    for name in group_names:
        node = file["trajectories"][name]
        if not isinstance(node, h5py.Group) or "sha256" not in node.attrs:
            raise SchemaError(f"/trajectories/{name} must be a group with a sha256 attribute")
        stored_checksums.append(_typed(node.attrs["sha256"], str, "sha256"))
    actual_header = header_checksum(root, spaces, stored_checksums)
    if actual_header != root["sha256"]:
        raise ChecksumError(
            f"header SHA-256 mismatch: stored {root['sha256']}, computed {actual_header} "
            "(root attributes, space bounds or the trajectory list were altered)"
        )
    count = root["num_trajectories"]
    names = tuple(trajectory_group_name(index) for index in range(min(count, len(group_names))))
    if count != len(group_names) or tuple(group_names) != names:
        raise SchemaError(
            f"/trajectories must hold the groups 000000 ... {trajectory_group_name(count - 1)} "
            f"(num_trajectories = {count}), got {group_names[:3]}{'...' if len(group_names) > 3 else ''}"
        )
    return names, stored_checksums


def _read_trajectory(
    file: h5py.File, index: int, name: str, stored_checksum: str, file_size: int
) -> tuple[Trajectory, dict[str, Any]]:
    """Trajectory ``index`` (group ``name``) and its recorded provenance, after its digest check."""
    where = f"/trajectories/{name}"
    location = f"{index} ({where})"
    try:
        group = file["trajectories"][name]
        _keys_exactly(group, ARRAY_NAMES, where)
        values = _attributes(group.attrs, TRAJECTORY_ATTRIBUTES, OPTIONAL_TRAJECTORY_ATTRIBUTES, where)
        provenance = {
            "expert": _typed(values["expert"], str, "expert"),
            "seed": _typed(values["seed"], int, "seed") if "seed" in values else None,
            "length": _typed(values["length"], int, "length"),
            "episode_return": _typed(values["episode_return"], float, "episode_return"),
            "episode_cost": _typed(values["episode_cost"], float, "episode_cost"),
        }
        arrays = {
            array_name: _read_array(group, array_name, ARRAY_DTYPES[array_name], where, file_size)
            for array_name in ARRAY_NAMES
        }
        actual_checksum = trajectory_checksum(arrays, provenance)
        if actual_checksum != stored_checksum:
            raise ChecksumError(
                f"SHA-256 mismatch: stored {stored_checksum}, computed {actual_checksum} (the data was altered)"
            )
    except DatasetError as error:
        raise error.located(trajectory=location) from None
    return Trajectory(**arrays, expert=provenance["expert"], seed=provenance["seed"]), provenance


def _metadata(root: dict[str, Any]) -> dict[str, Any]:
    """The ``metadata`` attribute, which must be a JSON object."""
    try:
        metadata = json.loads(root["metadata"])
    except json.JSONDecodeError as error:
        raise SchemaError(f"attribute metadata is not valid JSON ({error})") from None
    if not isinstance(metadata, dict):
        raise SchemaError(f"attribute metadata must be a JSON object, got {type(metadata).__name__}")
    return metadata


def _make_dataset(
    root: dict[str, Any],
    spaces: dict[str, np.ndarray],
    trajectories: list[Trajectory],
    metadata: dict[str, Any],
    names: tuple[str, ...],
) -> ExpertDataset:
    """The :class:`ExpertDataset` (which checks shapes, finite values and bounds), its errors located."""
    try:
        return ExpertDataset(
            env_id=root["env_id"],
            observation_space=box_space(spaces["observation_low"], spaces["observation_high"]),
            action_space=box_space(spaces["action_low"], spaces["action_high"]),
            trajectories=tuple(trajectories),
            metadata=metadata,
        )
    except DatasetError as error:
        if error.trajectory is not None and error.trajectory.isdigit():
            index = int(error.trajectory)
            raise error.located(trajectory=f"{index} (/trajectories/{names[index]})") from None
        raise


def _check_recorded_totals(
    trajectories: list[Trajectory], recorded: list[dict[str, Any]], names: tuple[str, ...]
) -> None:
    """Each trajectory's recorded length, return and cost must match its arrays."""
    for index, (trajectory, provenance) in enumerate(zip(trajectories, recorded, strict=True)):
        location = f"{index} (/trajectories/{names[index]})"
        if provenance["length"] != trajectory.length:
            raise LengthError(
                f"recorded length {provenance['length']} but the arrays have {trajectory.length} steps",
                trajectory=location,
            )
        for key, actual in (("episode_return", trajectory.episode_return), ("episode_cost", trajectory.episode_cost)):
            if not math.isclose(provenance[key], actual, rel_tol=1e-9, abs_tol=1e-9):
                raise MetadataError(
                    f"recorded {key} {provenance[key]!r} differs from the sum of the arrays, {actual!r}",
                    trajectory=location,
                )
