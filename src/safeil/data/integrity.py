"""What makes an expert dataset file verifiable: its layout's names, the SHA-256 digests of its header
and of each trajectory, and the header block that seals the whole HDF5 data (``docs/data_format.md``,
"Checksums"). The writer (``safeil.data.format``) seals and the reader (``safeil.data.reader``) verifies.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from safeil.data.dataset import ARRAY_NAMES
from safeil.data.errors import ChecksumError, EmptyDatasetError, SchemaError, TruncatedFileError, UnreadableFileError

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
    digest.update(canonical_json(provenance).encode())
    return digest.hexdigest()


def header_checksum(root: Mapping[str, Any], spaces: Mapping[str, np.ndarray], trajectory_checksums: list[str]) -> str:
    """SHA-256 (hex) of the file header: root attributes (but ``sha256``), space bounds, trajectory digests.

    It ties the trajectories to the file: a removed, added or reordered trajectory changes it.
    """
    digest = hashlib.sha256()
    digest.update(canonical_json({key: root[key] for key in ROOT_ATTRIBUTES if key != "sha256"}).encode())
    for name in SPACE_ARRAYS:
        digest.update(_array_bytes(name, np.asarray(spaces[name])))
    digest.update(canonical_json(trajectory_checksums).encode())
    return digest.hexdigest()


def content_checksum(env_id: str, spaces: Mapping[str, np.ndarray], trajectory_checksums: list[str]) -> str:
    """SHA-256 (hex) of what a learner reads from a dataset: its environment, space bounds and trajectory
    digests in order, without the metadata and the writer's version that the header digest also covers.

    Two builds of the same trajectories have the same content digest whatever their metadata says, such
    as where the experts were read from (docs/data_format.md, "Checksums").
    """
    digest = hashlib.sha256()
    digest.update(canonical_json({"env_id": env_id}).encode())
    for name in SPACE_ARRAYS:
        digest.update(_array_bytes(name, np.asarray(spaces[name])))
    digest.update(canonical_json(trajectory_checksums).encode())
    return digest.hexdigest()


def array_checksums(trajectories: Sequence[Mapping[str, np.ndarray]]) -> dict[str, str]:
    """SHA-256 (hex) of each array name over all trajectories: for ``observations``, the bytes
    ``name NUL dtype NUL shape NUL data`` of every trajectory's observations in order, as in the
    trajectory digest; the same for the other five names.

    Not stored in a dataset file. A sweep's dataset record carries them, so that a rebuild whose content
    digest differs can say which arrays differ (docs/data_format.md, "Checksums")."""
    digests = {name: hashlib.sha256() for name in ARRAY_NAMES}
    for arrays in trajectories:
        for name in ARRAY_NAMES:
            digests[name].update(_array_bytes(name, np.asarray(arrays[name])))
    return {name: digest.hexdigest() for name, digest in digests.items()}


def canonical_json(value: Any) -> str:
    """Compact, key-sorted JSON with numpy scalars as Python scalars: what digests and ``metadata`` hold."""
    return json.dumps(plain(value), sort_keys=True, separators=(",", ":"), allow_nan=False)


def plain(value: Any) -> Any:
    """numpy scalars to Python scalars, so that JSON and checksums do not depend on the reader."""
    if isinstance(value, Mapping):
        return {str(key): plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [plain(item) for item in value]
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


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
