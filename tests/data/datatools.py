"""Hand-made trajectories and datasets for the ``safeil.data`` tests, and a helper to edit files."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import h5py
import numpy as np

from safeil.data.dataset import ARRAY_NAMES, ExpertDataset, Trajectory, box_space
from safeil.data.format import SPACE_ARRAYS, header_checksum, seal, trajectory_checksum

OBSERVATION_DIM = 3
ACTION_DIM = 2


def make_trajectory(
    length: int,
    expert: str = "expert-a",
    seed: int | None = 0,
    costs: Sequence[float] | None = None,
    rng_seed: int = 0,
) -> Trajectory:
    """A random but valid trajectory: actions in [-1, 1], 0/1 costs (or the given ones), truncated at the end."""
    rng = np.random.default_rng(rng_seed)
    cost_array = (rng.uniform(size=length) < 0.3).astype(np.float64) if costs is None else np.asarray(costs, float)
    return Trajectory(
        observations=rng.normal(size=(length + 1, OBSERVATION_DIM)),
        actions=rng.uniform(-1.0, 1.0, size=(length, ACTION_DIM)),
        rewards=rng.normal(size=length),
        costs=cost_array,
        terminations=np.zeros(length, dtype=bool),
        truncations=np.arange(length) == length - 1,
        expert=expert,
        seed=seed,
    )


def make_dataset(
    trajectories: Sequence[Trajectory], env_id: str = "PointGoal1-v0", **metadata: object
) -> ExpertDataset:
    """Unbounded observations of dimension 3 (the last component in [-5, 5]), actions in [-1, 1]^2."""
    observation_low = np.array([-np.inf, -np.inf, -5.0])
    observation_high = np.array([np.inf, np.inf, 5.0])
    return ExpertDataset(
        env_id,
        box_space(observation_low, observation_high),
        box_space(-np.ones(ACTION_DIM), np.ones(ACTION_DIM)),
        tuple(trajectories),
        dict(metadata),
    )


def edit_and_reseal(path: Path, edit: Callable[[h5py.File], None]) -> None:
    """Apply ``edit`` to the HDF5 file, then recompute every checksum as a (buggy) writer would.

    This produces files that are internally consistent but wrong in one respect, so that the reader's
    semantic checks (not its checksums) have to catch them.
    """
    with h5py.File(path, "r+") as file:
        edit(file)
        checksums = []
        for name in sorted(file["trajectories"].keys()):
            group = file["trajectories"][name]
            provenance = {
                "expert": group.attrs["expert"],
                "seed": int(group.attrs["seed"]) if "seed" in group.attrs else None,
                "length": int(group.attrs["length"]),
                "episode_return": float(group.attrs["episode_return"]),
                "episode_cost": float(group.attrs["episode_cost"]),
            }
            group.attrs["sha256"] = trajectory_checksum({key: group[key][()] for key in ARRAY_NAMES}, provenance)
            checksums.append(group.attrs["sha256"])
        root = {key: file.attrs[key] for key in file.attrs.keys()}
        spaces = {key: file["spaces"][key][()] for key in SPACE_ARRAYS}
        file.attrs["sha256"] = header_checksum(root, spaces, checksums)
    seal(path)


def replace_array(file: h5py.File, trajectory: str, name: str, values: np.ndarray) -> None:
    group = file["trajectories"][trajectory]
    del group[name]
    group.create_dataset(name, data=values)
