"""The on-disk format of expert datasets (HDF5 through h5py, no pickle): write, read, checksum.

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

:func:`read_dataset` reads the whole file into memory and validates it before returning anything:
the header block and the SHA-256 of the whole HDF5 data (before HDF5 parses a byte of it, so a
damaged file can neither hang nor mislead the HDF5 library), the schema and dtypes, every inner
checksum, then shapes, lengths, finite values and bounds (see
:class:`~safeil.data.dataset.ExpertDataset`), then the recorded returns and costs. Any problem raises
the specific :class:`~safeil.data.errors.DatasetError` subclass naming the file and the trajectory.
:func:`write_dataset` writes to a temporary file and renames it, so a crash never leaves a partial file
under the target name.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any, BinaryIO

import h5py
import numpy as np

from safeil._processes import process_alive
from safeil.data.dataset import ARRAY_DTYPES, ARRAY_NAMES, ExpertDataset, Trajectory, box_space
from safeil.data.errors import (
    ChecksumError,
    DatasetError,
    EmptyDatasetError,
    LengthError,
    MetadataError,
    SchemaError,
    ShapeError,
    TruncatedFileError,
    UnreadableFileError,
)

FORMAT_NAME = "safeil.expert_dataset"
FORMAT_VERSION = 1
USER_BLOCK_SIZE = 512
HASH_CHUNK_BYTES = 1 << 20
SPACE_ARRAYS = ("observation_low", "observation_high", "action_low", "action_high")
ROOT_ATTRIBUTES = ("format", "format_version", "env_id", "metadata", "num_trajectories", "created_by", "sha256")
TRAJECTORY_ATTRIBUTES = ("expert", "length", "episode_return", "episode_cost", "sha256")
OPTIONAL_TRAJECTORY_ATTRIBUTES = ("seed",)


def trajectory_group_name(index: int) -> str:
    """``3 -> "000003"``: trajectories are stored in order under zero-padded names."""
    return f"{index:06d}"


def _array_bytes(name: str, array: np.ndarray) -> bytes:
    """Canonical bytes of one named array: name, little-endian dtype, shape, C-order data."""
    little_endian = np.ascontiguousarray(array, dtype=array.dtype.newbyteorder("<"))
    shape = json.dumps(list(little_endian.shape), separators=(",", ":"))
    header = f"{name}\0{little_endian.dtype.str}\0{shape}\0"
    return header.encode() + little_endian.tobytes()


def trajectory_checksum(arrays: Mapping[str, np.ndarray], provenance: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of a trajectory's six arrays and its provenance attributes.

    The digest runs over, for each array in :data:`~safeil.data.dataset.ARRAY_NAMES` order, the bytes
    ``name NUL dtype NUL shape NUL data`` (dtype string and data little-endian, data in C order, shape
    as compact JSON such as ``[1001,60]``), then the compact canonical JSON (sorted keys) of
    ``provenance``: ``expert``, ``seed`` (null when unknown), ``length``, ``episode_return``,
    ``episode_cost``.

    Args:
        arrays: the six arrays by name.
        provenance: the trajectory's attributes other than ``sha256``.
    """
    digest = hashlib.sha256()
    for name in ARRAY_NAMES:
        digest.update(_array_bytes(name, np.asarray(arrays[name])))
    digest.update(_canonical_json(provenance).encode())
    return digest.hexdigest()


def header_checksum(root: Mapping[str, Any], spaces: Mapping[str, np.ndarray], trajectory_checksums: list[str]) -> str:
    """SHA-256 (hex) of the file header: root attributes (but ``sha256``), space bounds, trajectory digests.

    It ties the trajectories to the file: a removed, added or reordered trajectory changes it.
    """
    digest = hashlib.sha256()
    digest.update(_canonical_json({key: root[key] for key in ROOT_ATTRIBUTES if key != "sha256"}).encode())
    for name in SPACE_ARRAYS:
        digest.update(_array_bytes(name, np.asarray(spaces[name])))
    digest.update(_canonical_json(trajectory_checksums).encode())
    return digest.hexdigest()


def _canonical_json(value: Any) -> str:
    return json.dumps(_plain(value), sort_keys=True, separators=(",", ":"), allow_nan=False)


def _plain(value: Any) -> Any:
    """numpy scalars to Python scalars, so that JSON and checksums do not depend on the reader."""
    if isinstance(value, Mapping):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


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
        "metadata": _canonical_json(dict(dataset.metadata)),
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


def read_dataset(path: str | Path) -> ExpertDataset:
    """Read and fully validate the dataset at ``path``; nothing is returned from a damaged file.

    Raises:
        FileNotFoundError: when there is no file at ``path``.
        DatasetError: the specific subclass (``EmptyDatasetError``, ``TruncatedFileError``,
            ``UnreadableFileError``, ``SchemaError``, ``ChecksumError``, ``ShapeError``, ``LengthError``,
            ``NonFiniteError``, ``BoundsError``, ``MetadataError``), naming the file and the trajectory.
    """
    path = Path(path)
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
                return _read_open_file(file, hdf5_bytes)
        except DatasetError as error:
            raise error.located(path=path) from None
        except (OSError, KeyError, RuntimeError, TypeError, UnicodeDecodeError) as error:
            # h5py reports inconsistent object headers, heaps and B-trees this way, mid-read.
            raise UnreadableFileError(
                f"the HDF5 structure is inconsistent ({type(error).__name__}: {error})", path=path
            ) from None


def seal(path: str | Path) -> None:
    """Write the header block of an HDF5 file created with a ``USER_BLOCK_SIZE`` user block.

    The block (ignored by HDF5) holds the format name, then a JSON line with the format version, the
    offset and length of the HDF5 data and the SHA-256 of those bytes, then the SHA-256 of that JSON
    line; NUL padding fills it. :func:`read_dataset` checks it before HDF5 parses anything.
    """
    with Path(path).open("r+b") as handle:
        seal_handle(handle)


def seal_handle(handle: BinaryIO) -> None:
    """:func:`seal` on an open read-write binary handle."""
    handle.seek(USER_BLOCK_SIZE)
    digest = hashlib.sha256()
    length = 0
    while chunk := handle.read(HASH_CHUNK_BYTES):
        digest.update(chunk)
        length += len(chunk)
    fields = {
        "format_version": FORMAT_VERSION,
        "hdf5_offset": USER_BLOCK_SIZE,
        "hdf5_bytes": length,
        "sha256": digest.hexdigest(),
    }
    line = json.dumps(fields, sort_keys=True, separators=(",", ":"))
    block = f"{FORMAT_NAME}\n{line}\n{hashlib.sha256(line.encode()).hexdigest()}\n".encode()
    if len(block) > USER_BLOCK_SIZE:
        raise RuntimeError(f"header block of {len(block)} bytes does not fit in {USER_BLOCK_SIZE}")
    handle.seek(0)
    handle.write(block.ljust(USER_BLOCK_SIZE, b"\0"))


def verify_seal(handle: BinaryIO) -> int:
    """Check the header block of the file open as ``handle``; return the length of its HDF5 data.

    Only the header block is read before its checks pass (so a large file that is not a dataset is
    refused at once); the data are then hashed in chunks of ``HASH_CHUNK_BYTES``.

    Raises:
        EmptyDatasetError: for zero bytes.
        UnreadableFileError: when the file does not start with the safeil header block.
        TruncatedFileError: when the file is shorter than the header block says.
        ChecksumError: when the header block or the data do not match their SHA-256.
        SchemaError: for an unsupported format version.
    """
    size = os.fstat(handle.fileno()).st_size
    handle.seek(0)
    header = handle.read(USER_BLOCK_SIZE)
    if size == 0:
        raise EmptyDatasetError("the file is empty (0 bytes)")
    magic = f"{FORMAT_NAME}\n".encode()
    if not header.startswith(magic):
        if header.startswith(b"\x89HDF\r\n\x1a\n"):
            raise UnreadableFileError("an HDF5 file without the safeil header block: not written by safeil.data")
        if len(header) < len(magic) and magic.startswith(header):
            raise TruncatedFileError(f"the file is truncated to {len(header)} bytes, inside its header block")
        raise UnreadableFileError(f"not a safeil expert dataset: it does not start with {magic!r}")
    if size < USER_BLOCK_SIZE:
        raise TruncatedFileError(
            f"the file is truncated to {size} bytes, inside its {USER_BLOCK_SIZE}-byte header block"
        )
    lines = header.rstrip(b"\0").split(b"\n")
    if len(lines) != 4 or lines[3] != b"":
        raise ChecksumError("the header block is damaged (expected 3 lines)")
    line, line_digest = lines[1], lines[2]
    if hashlib.sha256(line).hexdigest().encode() != line_digest:
        raise ChecksumError("the header block is damaged: its SHA-256 does not match")
    try:
        fields = json.loads(line)
        version, offset, expected_length, expected_digest = (
            int(fields["format_version"]),
            int(fields["hdf5_offset"]),
            int(fields["hdf5_bytes"]),
            str(fields["sha256"]),
        )
    except (ValueError, KeyError, TypeError) as error:
        raise SchemaError(f"the header block is not the documented JSON ({error})") from None
    if version != FORMAT_VERSION:
        raise SchemaError(f"unsupported format_version {version}; this safeil reads version {FORMAT_VERSION}")
    if offset != USER_BLOCK_SIZE:
        raise SchemaError(f"hdf5_offset must be {USER_BLOCK_SIZE}, got {offset}")
    actual_length = size - offset
    if actual_length < expected_length:
        raise TruncatedFileError(
            f"the file is truncated: {size} bytes, the header block says {offset + expected_length}"
        )
    if actual_length > expected_length:
        raise UnreadableFileError(
            f"the file has {actual_length - expected_length} unexpected bytes after its recorded end "
            f"({offset + expected_length} bytes)"
        )
    digest = hashlib.sha256()
    handle.seek(offset)
    while chunk := handle.read(HASH_CHUNK_BYTES):
        digest.update(chunk)
    if digest.hexdigest() != expected_digest:
        raise ChecksumError(
            f"SHA-256 mismatch of the file's data: recorded {expected_digest}, computed {digest.hexdigest()} "
            "(the file was altered or damaged, e.g. a flipped bit)"
        )
    return actual_length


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


def _read_open_file(file: h5py.File, file_size: int) -> ExpertDataset:
    root_values = _attributes(file.attrs, ROOT_ATTRIBUTES, (), "the root group")
    file_format = _typed(root_values["format"], str, "format")
    if file_format != FORMAT_NAME:
        raise SchemaError(f"not a safeil expert dataset: format is {file_format!r}, expected {FORMAT_NAME!r}")
    version = _typed(root_values["format_version"], int, "format_version")
    if version != FORMAT_VERSION:
        raise SchemaError(f"unsupported format_version {version}; this safeil reads version {FORMAT_VERSION}")
    root: dict[str, Any] = {
        "format": file_format,
        "format_version": version,
        "env_id": _typed(root_values["env_id"], str, "env_id"),
        "metadata": _typed(root_values["metadata"], str, "metadata"),
        "num_trajectories": _typed(root_values["num_trajectories"], int, "num_trajectories"),
        "created_by": _typed(root_values["created_by"], str, "created_by"),
        "sha256": _typed(root_values["sha256"], str, "sha256"),
    }
    _keys_exactly(file, ("spaces", "trajectories"), "the root group")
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

    trajectories: list[Trajectory] = []
    recorded: list[dict[str, Any]] = []
    for index, name in enumerate(names):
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
            if actual_checksum != stored_checksums[index]:
                raise ChecksumError(
                    f"SHA-256 mismatch: stored {stored_checksums[index]}, computed {actual_checksum} "
                    "(the data was altered)"
                )
        except DatasetError as error:
            raise error.located(trajectory=location) from None
        recorded.append(provenance)
        trajectories.append(Trajectory(**arrays, expert=provenance["expert"], seed=provenance["seed"]))

    try:
        metadata = json.loads(root["metadata"])
    except json.JSONDecodeError as error:
        raise SchemaError(f"attribute metadata is not valid JSON ({error})") from None
    if not isinstance(metadata, dict):
        raise SchemaError(f"attribute metadata must be a JSON object, got {type(metadata).__name__}")

    try:
        dataset = ExpertDataset(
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
    return dataset
