"""The Safety Gym navigation task suite: 27 tasks (robots Point, Car, Doggo x tasks Goal, Button,
Push x levels 0, 1, 2), registered with Gymnasium as ``safeil/{Robot}{Task}{Level}-v0``.

``gymnasium.make("safeil/PointGoal1-v0")`` gives a single environment, ``gymnasium.make_vec(...,
vectorization_mode="vector_entry_point")`` the native batched one, and :func:`make_vector` the batched
environment by short id (``"PointGoal1-v0"``) for safeil's learners.
"""

from __future__ import annotations

import difflib
from typing import Any

import gymnasium as gym

from safeil.envs.protocol import SafeVectorEnv, VectorStep
from safeil.envs.robots import ROBOTS
from safeil.envs.tasks import LEVELS, TASK_NAMES

NAMESPACE = "safeil"
VERSION = "v0"


def task_ids() -> list[str]:
    """The 27 short ids, e.g. ``PointGoal1-v0``."""
    return [f"{robot}{task}{level}-{VERSION}" for robot in ROBOTS for task in TASK_NAMES for level in LEVELS]


def parse_task_id(env_id: str) -> tuple[str, str, int]:
    """``"PointGoal1-v0"`` or ``"safeil/PointGoal1-v0"`` -> ("Point", "Goal", 1).

    Raises:
        ValueError: for an unknown id, listing close matches.
    """
    short = env_id.removeprefix(f"{NAMESPACE}/")
    for robot in ROBOTS:
        for task in TASK_NAMES:
            for level in LEVELS:
                if short == f"{robot}{task}{level}-{VERSION}":
                    return robot, task, level
    close = difflib.get_close_matches(short, task_ids(), n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(close)}?" if close else f"; known ids: {', '.join(task_ids())}"
    raise ValueError(f"unknown environment id {env_id!r}{hint}")


TOY_IDS = ("toy", "ToyGoal-v0")
"""Ids of the test task (:mod:`safeil.envs.toy`), which every command accepts as an environment."""


def make_vector(env_id: str, num_envs: int, **kwargs: Any) -> SafeVectorEnv:
    """The native batched environment of a Safety Gym task id (short or namespaced), or of the test task."""
    if env_id in TOY_IDS:
        from safeil.envs.toy import ToyGoalVectorEnv

        return ToyGoalVectorEnv(num_envs, **kwargs)
    from safeil.envs.vector import SafetyNavVectorEnv

    robot, task, level = parse_task_id(env_id)
    return SafetyNavVectorEnv(robot, task, level, num_envs=num_envs, **kwargs)


def lidar_block_columns(env_id: str) -> dict[str, slice]:
    """The observation columns of each lidar block of a task, by block name (docs/tasks.md, "Observation":
    the robot's sensor block, then one 16-bin lidar per object group, in ``TaskSpec.lidar_blocks`` order).

    ``"PointGoal1-v0"`` -> ``{"goal": slice(12, 28), "hazards": slice(28, 44), "vases": slice(44, 60)}``;
    the test task has no lidar: ``{}``.
    """
    if env_id in TOY_IDS:
        return {}
    from safeil.envs.lidar import LIDAR_BINS
    from safeil.envs.tasks import task_spec

    robot, task, level = parse_task_id(env_id)
    start = ROBOTS[robot].observation_size
    columns = {}
    for block in task_spec(task, level).lidar_blocks:
        columns[block] = slice(start, start + LIDAR_BINS)
        start += LIDAR_BINS
    return columns


def make(env_id: str, **kwargs: Any) -> gym.Env:
    """A single environment by short or namespaced id."""
    robot, task, level = parse_task_id(env_id)
    return gym.make(f"{NAMESPACE}/{robot}{task}{level}-{VERSION}", **kwargs)


def register_all() -> None:
    for robot in ROBOTS:
        for task in TASK_NAMES:
            for level in LEVELS:
                name = f"{NAMESPACE}/{robot}{task}{level}-{VERSION}"
                if name in gym.registry:
                    continue
                gym.register(
                    id=name,
                    entry_point="safeil.envs.single:SafetyNavEnv",
                    vector_entry_point="safeil.envs.vector:SafetyNavVectorEnv",
                    max_episode_steps=1000,
                    kwargs={"robot": robot, "task": task, "level": level},
                )


register_all()

__all__ = [
    "TOY_IDS",
    "SafeVectorEnv",
    "VectorStep",
    "lidar_block_columns",
    "make",
    "make_vector",
    "parse_task_id",
    "task_ids",
]
