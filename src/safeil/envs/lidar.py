"""The pseudo-lidar of Safety Gym (spec 3.3), vectorised over worlds and objects."""

from __future__ import annotations

import functools
import itertools

import numpy as np

LIDAR_BINS = 16
LIDAR_MAX_DISTANCE = 3.0


def pseudo_lidar(
    object_xy: np.ndarray,
    agent_position: np.ndarray,
    agent_xaxis: np.ndarray,
    agent_yaxis: np.ndarray,
    group_starts: np.ndarray | None = None,
    bins: int = LIDAR_BINS,
    max_distance: float = LIDAR_MAX_DISTANCE,
) -> np.ndarray:
    """Linear-closeness lidar with neighbour aliasing (spec 3.3).

    Each object at (x, y, 0) is expressed in the agent's body frame using the full 3-D rotation and
    the agent's 3-D position (so a tilted Car or Doggo mixes in its height, as the reference does).
    Its reading s = max(0, d_max - d) / d_max goes into bin b = floor(theta / w) and, by running
    maximum, alpha * s into bin b + 1 and (1 - alpha) * s into bin b - 1.

    Args:
        object_xy: ``[N, K, 2]`` object positions in the floor plane.
        agent_position: ``[N, 3]`` world position of the agent body.
        agent_xaxis: ``[N, 3]`` the body's x axis in world coordinates (first column of its rotation).
        agent_yaxis: ``[N, 3]`` the body's y axis in world coordinates.
        group_starts: ``[G]`` first object index of each lidar group (objects of a group contiguous,
            every group non-empty); ``None`` means one group of all K objects.

    Returns:
        ``[N, G * bins]`` readings in [0, 1], group after group (``[N, bins]`` zeros when K == 0).
    """
    worlds, objects = object_xy.shape[:2]
    if objects == 0:
        return np.zeros((worlds, bins))
    offset = np.concatenate([object_xy, np.zeros((worlds, objects, 1))], axis=2)
    offset -= agent_position[:, None, :]
    axes = np.empty((worlds, 3, 2))  # ego = R^T offset, first two rows (np.stack costs 3x more)
    axes[:, :, 0] = agent_xaxis
    axes[:, :, 1] = agent_yaxis
    ego = offset @ axes
    ego_x, ego_y = ego[..., 0], ego[..., 1]
    distance = np.hypot(ego_x, ego_y)
    angle = np.arctan2(ego_y, ego_x)
    # angle mod 2*pi for angles in [-pi, pi]: exactly what np.mod computes (fmod leaves them as they
    # are, negative ones get 2*pi added, -0.0 becomes +0.0), at a fraction of its cost.
    angle += (angle < 0) * (2 * np.pi)
    width = 2 * np.pi / bins
    # min(): the modulo can return exactly 2*pi for tiny negative angles.
    bin_index = np.floor(angle / width)
    np.minimum(bin_index, bins - 1, out=bin_index)
    alpha = angle - bin_index * width
    alpha /= width
    sensor = np.maximum(0.0, max_distance - distance)
    sensor /= max_distance

    # Scatter the three contributions of every object into a flat [K, N, bins] array, then take the
    # running maximum over objects, one reduce per lidar group. Objects are the leading axis so that a
    # group is a slice of whole contiguous rows. Within one object the three bins are distinct, so the
    # order of the writes does not matter.
    bin_int = bin_index.astype(np.int64)
    flat_bin = _flat_bin_starts(worlds, objects, bins) + bin_int
    next_step, previous_step = _neighbour_steps(bins)
    contributions = np.zeros(objects * worlds * bins)
    contributions[flat_bin + next_step[bin_int]] = alpha * sensor
    contributions[flat_bin + previous_step[bin_int]] = (1 - alpha) * sensor
    contributions[flat_bin] = sensor
    contributions = contributions.reshape(objects, worlds * bins)
    if group_starts is None:
        return contributions.max(axis=0).reshape(worlds, bins)
    # One max per group over its slice of rows (np.maximum.reduceat is ~4x slower at these sizes; the
    # ufunc's reduce skips np.max's Python wrapper).
    bounds = [*np.asarray(group_starts).tolist(), objects]
    groups = np.empty((len(bounds) - 1, worlds * bins))
    for group, (start, stop) in enumerate(itertools.pairwise(bounds)):
        np.maximum.reduce(contributions[start:stop], axis=0, out=groups[group])
    return groups.reshape(len(groups), worlds, bins).transpose(1, 0, 2).reshape(worlds, -1)


@functools.cache
def _flat_bin_starts(worlds: int, objects: int, bins: int) -> np.ndarray:
    """``[N, K]`` index of bin 0 of (world n, object k) in a flat ``[K, N, bins]`` array (read-only)."""
    starts = (np.arange(objects)[None, :] * worlds + np.arange(worlds)[:, None]) * bins
    starts.flags.writeable = False
    return starts


@functools.cache
def _neighbour_steps(bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Index steps from bin b to bins b + 1 and b - 1, wrapping around (read-only lookup tables)."""
    bin_numbers = np.arange(bins)
    next_step, previous_step = (bin_numbers + 1) % bins - bin_numbers, (bin_numbers - 1) % bins - bin_numbers
    next_step.flags.writeable = previous_step.flags.writeable = False
    return next_step, previous_step
