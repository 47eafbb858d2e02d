"""``safeil envs``: list the registered Safety Gym tasks."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "envs",
        help="list the 27 Safety Gym tasks (ids, observation and action sizes)",
        description="List the Safety Gym navigation tasks registered with Gymnasium as safeil/<id>.",
    )
    parser.add_argument("--robot", choices=["Point", "Car", "Doggo"], help="only this robot's tasks")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from safeil.envs import parse_task_id, task_ids
    from safeil.envs.robots import ROBOTS
    from safeil.envs.tasks import task_spec

    table = Table(title="safeil Safety Gym tasks (gymnasium.make('safeil/<id>'))")
    for column in ("id", "obs", "act", "timestep", "lidar blocks", "cost terms"):
        table.add_column(column)
    for env_id in task_ids():
        robot, task, level = parse_task_id(env_id)
        if args.robot and robot != args.robot:
            continue
        spec, robot_spec = task_spec(task, level), ROBOTS[robot]
        observation_size = robot_spec.observation_size + 16 * len(spec.lidar_blocks)
        table.add_row(
            env_id,
            str(observation_size),
            str(robot_spec.action_size),
            f"{robot_spec.timestep * robot_spec.substeps:g} s",
            ", ".join(spec.lidar_blocks),
            ", ".join(spec.cost_terms) or "-",
        )
    Console().print(table)
    return 0
