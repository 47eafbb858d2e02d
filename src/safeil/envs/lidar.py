"""The pseudo-lidar of Safety Gym (docs/tasks.md, "Observation"), vectorised over worlds and objects."""

from __future__ import annotations

import functools
import itertools

import numpy as np

try:
    from numba import njit
except ImportError:  # numba is not installed: scatter_readings does the binning
    njit = None  # type: ignore[assignment]

LIDAR_BINS = 16
LIDAR_MAX_DISTANCE = 3.0
USE_KERNEL = njit is not None


def pseudo_lidar(
    object_xy: np.ndarray,
    agent_position: np.ndarray,
    agent_xaxis: np.ndarray,
    agent_yaxis: np.ndarray,
    group_starts: np.ndarray | None = None,
    bins: int = LIDAR_BINS,
    max_distance: float = LIDAR_MAX_DISTANCE,
) -> np.ndarray:
    """Linear-closeness lidar with neighbour aliasing (docs/tasks.md, "Observation").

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
    object_positions = np.concatenate([object_xy, np.zeros((worlds, objects, 1))], axis=2)
    return floor_lidar(object_positions, agent_position, agent_xaxis, agent_yaxis, group_starts, bins, max_distance)


def floor_lidar(
    object_positions: np.ndarray,
    agent_position: np.ndarray,
    agent_xaxis: np.ndarray,
    agent_yaxis: np.ndarray,
    group_starts: np.ndarray | None = None,
    bins: int = LIDAR_BINS,
    max_distance: float = LIDAR_MAX_DISTANCE,
) -> np.ndarray:
    """:func:`pseudo_lidar` of objects given as ``[N, K, 3]`` floor points (every z is 0), K > 0.

    The engine keeps its lidar objects in such an array, so that a step writes only the objects that
    move instead of assembling and padding every group anew.
    """
    worlds, objects = object_positions.shape[:2]
    offset = object_positions - agent_position[:, None, :]
    axes = np.empty((worlds, 3, 2))  # ego = R^T offset, first two rows (np.stack costs 3x more)
    axes[:, :, 0] = agent_xaxis
    axes[:, :, 1] = agent_yaxis
    ego = offset @ axes
    ego_x, ego_y = ego[..., 0], ego[..., 1]
    distance = np.hypot(ego_x, ego_y)
    angle = np.arctan2(ego_y, ego_x)
    contributions = np.empty(objects * worlds * bins)
    if USE_KERNEL:
        _scatter_kernel(distance, angle, bins, max_distance, contributions)
    else:
        scatter_readings(distance, angle, bins, max_distance, contributions)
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


def scatter_readings(
    distance: np.ndarray, angle: np.ndarray, bins: int, max_distance: float, contributions: np.ndarray
) -> None:
    """Write every object's three bin contributions into ``contributions`` (numpy; the kernel's reference).

    Args:
        distance: ``[N, K]`` planar distance of each object in the agent's frame.
        angle: ``[N, K]`` its bearing in [-pi, pi] (``arctan2``).
        contributions: flat ``[K * N * bins]`` output, zeros but for the three bins of each (object,
            world): objects are the leading axis so that a lidar group is a slice of whole rows.
    """
    worlds, objects = distance.shape
    angle = angle.copy()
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
    # Within one object the three bins are distinct, so the order of the writes does not matter.
    bin_int = bin_index.astype(np.int64)
    flat_bin = _flat_bin_starts(worlds, objects, bins) + bin_int
    next_step, previous_step = _neighbour_steps(bins)
    contributions[:] = 0.0
    contributions[flat_bin + next_step[bin_int]] = alpha * sensor
    contributions[flat_bin + previous_step[bin_int]] = (1 - alpha) * sensor
    contributions[flat_bin] = sensor


if njit is not None:

    @njit(cache=True)
    def _scatter_kernel(
        distance: np.ndarray, angle: np.ndarray, bins: int, max_distance: float, contributions: np.ndarray
    ) -> None:
        """:func:`scatter_readings` in one compiled pass (about 20 numpy calls fewer per observation).

        The same IEEE operations in the same order, compiled without fastmath (no reassociation, no
        fused multiply-add), so every contribution is bit-identical to the numpy path's. Only the
        transcendental functions (hypot, arctan2) and the running maxima, whose signed-zero ties depend
        on numpy's SIMD loops, stay in numpy.
        """
        worlds, objects = distance.shape
        width = 2 * np.pi / bins
        full_turn = 2 * np.pi
        contributions[:] = 0.0
        for world in range(worlds):
            for item in range(objects):
                theta = angle[world, item]
                theta = theta + (full_turn if theta < 0 else 0.0)
                bin_value = np.floor(theta / width)
                if bin_value > bins - 1:
                    bin_value = bins - 1.0
                if not 0.0 <= bin_value <= bins - 1:  # NaN: the numpy path fails to index too
                    raise IndexError("lidar bin out of range (non-finite object offset)")
                alpha = theta - bin_value * width
                alpha /= width
                reach = max_distance - distance[world, item]
                sensor = 0.0 if 0.0 >= reach else reach
                sensor /= max_distance
                index = int(bin_value)
                start = (item * worlds + world) * bins
                contributions[start + (index + 1) % bins] = alpha * sensor
                contributions[start + (index - 1) % bins] = (1 - alpha) * sensor
                contributions[start + index] = sensor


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
