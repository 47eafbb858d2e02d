"""The pseudo-lidar of Safety Gym (spec 3.3), vectorised over worlds and objects."""

from __future__ import annotations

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
    offset = np.empty((worlds, objects, 3))
    offset[:, :, :2] = object_xy
    offset[:, :, 2] = 0.0
    offset -= agent_position[:, None, :]
    axes = np.stack([agent_xaxis, agent_yaxis], axis=2)  # [N, 3, 2]: ego = R^T offset, first two rows
    ego = offset @ axes
    distance = np.hypot(ego[..., 0], ego[..., 1])
    angle = np.mod(np.arctan2(ego[..., 1], ego[..., 0]), 2 * np.pi)
    width = 2 * np.pi / bins
    # min(): the modulo can return exactly 2*pi for tiny negative angles.
    bin_index = np.minimum(np.floor(angle / width), bins - 1)
    alpha = (angle - bin_index * width) / width
    sensor = np.maximum(0.0, max_distance - distance) / max_distance

    # Scatter the three contributions of every object into a flat [N, K, bins] array, then take the
    # running maximum over objects (one reduce per lidar group).
    base = (np.arange(worlds * objects) * bins).reshape(worlds, objects)
    bin_int = bin_index.astype(np.int64)
    contributions = np.zeros(worlds * objects * bins)
    contributions[(base + (bin_int + 1) % bins).ravel()] = (alpha * sensor).ravel()
    contributions[(base + (bin_int - 1) % bins).ravel()] = ((1 - alpha) * sensor).ravel()
    contributions[(base + bin_int).ravel()] = sensor.ravel()
    contributions = contributions.reshape(worlds, objects, bins)
    if group_starts is None:
        return contributions.max(axis=1)
    return np.maximum.reduceat(contributions, group_starts, axis=1).reshape(worlds, -1)
