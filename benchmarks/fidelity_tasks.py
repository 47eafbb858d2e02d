"""The fidelity benchmark's tasks and jobs (``benchmarks/fidelity.py``): every task of the suite, the
reference worker that plays them in Safety-Gymnasium, and where a task's goal lidar starts."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from reference_pool import WORKER  # noqa: F401  (re-exported to the fidelity modules)
from safeil.envs import parse_task_id
from safeil.envs.robots import ROBOTS
from safeil.envs.tasks import task_spec

REPOSITORY = Path(__file__).resolve().parents[1]
ROBOT_NAMES = ("Point", "Car", "Doggo")
TASK_NAMES = ("Goal", "Button", "Push")
ALL_TASKS = tuple(f"{robot}{task}{level}" for task in TASK_NAMES for robot in ROBOT_NAMES for level in (0, 1, 2))


@dataclass(frozen=True)
class Job:
    """One task under one policy for a list of seeds."""

    task: str
    policy: str  # label: open-loop-1, scripted-goal, expert-1, ...
    spec: str  # the worker's policy spec
    seeds: tuple[int, ...]
    max_steps: int | None = None  # steps per episode; None plays each episode to its end (1000 steps)


def goal_lidar_start(task: str) -> int:
    robot, name, level = parse_task_id(f"{task}-v0")
    spec = task_spec(name, level)
    return ROBOTS[robot].observation_size + 16 * spec.lidar_blocks.index("goal")
