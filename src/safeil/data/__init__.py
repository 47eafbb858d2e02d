"""Expert datasets: the on-disk format, collection from expert policies, merging, Minari interchange.

* :mod:`safeil.data.dataset`: :class:`Trajectory`, :class:`ExpertDataset`, merging, cost filters;
* :mod:`safeil.data.format`: the HDF5 format (``docs/data_format.md``) and :func:`write_dataset`;
  :mod:`safeil.data.reader`: :func:`read_dataset` and its checks; :mod:`safeil.data.integrity`: the digests;
* :mod:`safeil.data.collect`: sampling an expert until the safe/unsafe quotas are met;
* :mod:`safeil.data.recipes`: the shipped mixture recipes (PointGoal1: 3 experts x (10 safe + 5 unsafe));
* :mod:`safeil.data.minari_io`: export to / import from Minari (optional extra);
* :mod:`safeil.data.errors`: one :class:`DatasetError` subclass per kind of problem.
"""

from safeil.data.dataset import (
    ExpertDataset,
    Trajectory,
    filter_by_episode_cost,
    merge_datasets,
    select_by_episode_cost,
)
from safeil.data.errors import (
    BoundsError,
    ChecksumError,
    DatasetError,
    EmptyDatasetError,
    EnvironmentMismatchError,
    LengthError,
    MetadataError,
    NonFiniteError,
    SchemaError,
    ShapeError,
    TruncatedFileError,
    UnreadableFileError,
)
from safeil.data.format import FORMAT_VERSION, read_dataset, write_dataset

__all__ = [
    "FORMAT_VERSION",
    "BoundsError",
    "ChecksumError",
    "DatasetError",
    "EmptyDatasetError",
    "EnvironmentMismatchError",
    "ExpertDataset",
    "LengthError",
    "MetadataError",
    "NonFiniteError",
    "SchemaError",
    "ShapeError",
    "Trajectory",
    "TruncatedFileError",
    "UnreadableFileError",
    "filter_by_episode_cost",
    "merge_datasets",
    "read_dataset",
    "select_by_episode_cost",
    "write_dataset",
]
