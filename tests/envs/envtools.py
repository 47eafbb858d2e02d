"""Helpers shared by the environment tests: a slow reference lidar and state surgery through MuJoCo."""

from __future__ import annotations

import math

import mujoco
import numpy as np

BINS = 16
MAX_DISTANCE = 3.0


def slow_lidar(points_xy, agent_position, agent_xmat) -> np.ndarray:
    """Spec 3.3, one object at a time, in plain Python (the obviously-correct reference)."""
    rotation = np.asarray(agent_xmat, dtype=np.float64).reshape(3, 3)
    readings = [0.0] * BINS
    width = 2 * math.pi / BINS
    for point in points_xy:
        offset = np.array([point[0], point[1], 0.0]) - np.asarray(agent_position, dtype=np.float64)
        ego = rotation.T @ offset
        distance = math.hypot(ego[0], ego[1])
        angle = math.atan2(ego[1], ego[0]) % (2 * math.pi)
        index = min(int(angle // width), BINS - 1)
        alpha = (angle - index * width) / width
        reading = max(0.0, MAX_DISTANCE - distance) / MAX_DISTANCE
        readings[index] = max(readings[index], reading)
        readings[(index + 1) % BINS] = max(readings[(index + 1) % BINS], alpha * reading)
        readings[(index - 1) % BINS] = max(readings[(index - 1) % BINS], (1 - alpha) * reading)
    return np.array(readings)


def agent_joint_addresses(model: mujoco.MjModel) -> tuple[int, int]:
    """(first qpos index, first dof index) of the agent body's joints."""
    joint = model.body_jntadr[model.body("agent").id]
    return int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])


def teleport_point(engine, xy, world: int = 0, yaw: float | None = None) -> None:
    """Move the Point's body origin to world ``xy`` (and optionally set its yaw), at rest, then mj_forward.

    Works whatever frame the slide joints live in: their world axes are read from ``data.xaxis``.
    """
    model, data = engine.model, engine.datas[world]
    qpos, dof = agent_joint_addresses(model)
    joint = model.body_jntadr[model.body("agent").id]
    mujoco.mj_forward(model, data)
    axes = data.xaxis[joint : joint + 2, :2]
    delta = np.linalg.solve(axes.T, np.asarray(xy, dtype=np.float64) - data.body("agent").xpos[:2])
    data.qpos[qpos : qpos + 2] += delta
    if yaw is not None:
        current = math.atan2(data.body("agent").xmat[3], data.body("agent").xmat[0])
        data.qpos[qpos + 2] += yaw - current
    data.qvel[dof : dof + 3] = 0.0
    mujoco.mj_forward(model, data)
    assert np.allclose(data.body("agent").xpos[:2], xy, atol=1e-12)


def point_yaw(data: mujoco.MjData) -> float:
    xmat = data.body("agent").xmat
    return math.atan2(xmat[3], xmat[0])


def free_body_qpos(model: mujoco.MjModel, body: str) -> int:
    return int(model.jnt_qposadr[model.body_jntadr[model.body(body).id]])
