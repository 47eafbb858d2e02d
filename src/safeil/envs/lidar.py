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

    Returns:
        ``[N, bins]`` readings in [0, 1]; zeros when K == 0.
    """
    worlds, objects = object_xy.shape[:2]
    readings = np.zeros((worlds, bins))
    if objects == 0:
        return readings
    offset = np.concatenate([object_xy, np.zeros((worlds, objects, 1))], axis=2) - agent_position[:, None, :]
    ego_x = np.einsum("nkd,nd->nk", offset, agent_xaxis)
    ego_y = np.einsum("nkd,nd->nk", offset, agent_yaxis)
    distance = np.hypot(ego_x, ego_y)
    angle = np.mod(np.arctan2(ego_y, ego_x), 2 * np.pi)
    width = 2 * np.pi / bins
    bin_index = np.floor(angle / width).astype(np.int64)
    # arctan2 can return exactly 2*pi after the modulo for tiny negative angles.
    bin_index = np.minimum(bin_index, bins - 1)
    alpha = (angle - bin_index * width) / width
    sensor = np.maximum(0.0, max_distance - distance) / max_distance

    contributions = np.zeros((worlds, objects, bins))
    world_index = np.arange(worlds)[:, None]
    object_index = np.arange(objects)[None, :]
    contributions[world_index, object_index, bin_index] = sensor
    contributions[world_index, object_index, (bin_index + 1) % bins] = alpha * sensor
    contributions[world_index, object_index, (bin_index - 1) % bins] = (1 - alpha) * sensor
    return np.maximum(readings, contributions.max(axis=1))
