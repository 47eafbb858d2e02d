"""The errors of ``safeil.data``: one class per kind of problem, all subclasses of :class:`DatasetError`.

Every error names the file (when there is one), the trajectory (when the problem is inside one) and
the problem, e.g. ``experts.h5: trajectory 3 (/trajectories/000003): actions have shape (999, 2) but
rewards have length 1000``. ``DatasetError`` is a ``ValueError`` so that the ``safeil`` command line
reports it as a usage error.
"""

from __future__ import annotations

from pathlib import Path


class DatasetError(ValueError):
    """A dataset (in memory or on disk) that cannot be used.

    Args:
        problem: what is wrong, naming the bad value and what was expected.
        path: the file the dataset was read from, if any.
        trajectory: where in the dataset, e.g. ``"3 (/trajectories/000003)"``, if the problem is local
            to one trajectory.
    """

    def __init__(self, problem: str, path: str | Path | None = None, trajectory: str | None = None) -> None:
        self.problem = problem
        self.path = None if path is None else Path(path)
        self.trajectory = trajectory
        super().__init__(self._message())

    def _message(self) -> str:
        parts = []
        if self.path is not None:
            parts.append(str(self.path))
        if self.trajectory is not None:
            parts.append(f"trajectory {self.trajectory}")
        parts.append(self.problem)
        return ": ".join(parts)

    def located(self, path: str | Path | None = None, trajectory: str | None = None) -> DatasetError:
        """The same error (same class) with the file and/or trajectory filled in."""
        return type(self)(
            self.problem,
            path=self.path if path is None else path,
            trajectory=self.trajectory if trajectory is None else trajectory,
        )


class UnreadableFileError(DatasetError):
    """The file is not an HDF5 file, or its HDF5 structure is damaged."""


class TruncatedFileError(UnreadableFileError):
    """The file is shorter than its HDF5 superblock says (an interrupted copy or write)."""


class EmptyDatasetError(DatasetError):
    """A zero-byte file, or a dataset without trajectories."""


class SchemaError(DatasetError):
    """A missing or unexpected group, array or attribute, a wrong dtype, or an unsupported format version."""


class ShapeError(DatasetError):
    """An array whose dimensions do not match the dataset's observation or action space."""


class LengthError(DatasetError):
    """The arrays of one trajectory disagree about its number of steps (or it has none)."""


class NonFiniteError(DatasetError):
    """A NaN or infinite value in observations, actions, rewards or costs."""


class BoundsError(DatasetError):
    """An observation or action outside the bounds of its space."""


class ChecksumError(DatasetError):
    """The stored SHA-256 does not match the arrays read back (bit rot, a flipped bit, an edit)."""


class MetadataError(DatasetError):
    """Recorded metadata that contradicts the arrays (episode return or cost, end-of-episode flags)."""


class EnvironmentMismatchError(DatasetError):
    """The dataset belongs to another environment than the one it is used with."""
