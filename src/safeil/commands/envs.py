"""``safeil envs``: list the registered Safety Gym tasks."""

from __future__ import annotations

import argparse
import json
from typing import Any

from rich.table import Table

from safeil.commands._console import output_console
from safeil.commands._registry import COMMANDS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "envs",
        help=COMMANDS["envs"].summary,
        description="List the Safety Gym navigation tasks registered with Gymnasium as safeil/<id>.",
    )
    parser.add_argument("--robot", choices=["Point", "Car", "Doggo"], help="only this robot's tasks")
    parser.add_argument("--json", action="store_true", help="print the tasks as a JSON list, for scripts")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from safeil.envs import parse_task_id, task_ids
    from safeil.envs.robots import ROBOTS
    from safeil.envs.tasks import task_spec

    rows: list[dict[str, Any]] = []
    for env_id in task_ids():
        robot, task, level = parse_task_id(env_id)
        if args.robot and robot != args.robot:
            continue
        spec, robot_spec = task_spec(task, level), ROBOTS[robot]
        rows.append(
            {
                "id": env_id,
                "observation_size": robot_spec.observation_size + 16 * len(spec.lidar_blocks),
                "action_size": robot_spec.action_size,
                "step_seconds": robot_spec.timestep * robot_spec.substeps,
                "lidar_blocks": list(spec.lidar_blocks),
                "cost_terms": list(spec.cost_terms),
            }
        )
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    table = Table(title="safeil Safety Gym tasks (gymnasium.make('safeil/<id>'))")
    for column in ("id", "obs", "act", "timestep", "lidar blocks", "cost terms"):
        table.add_column(column)
    for row in rows:
        table.add_row(
            row["id"],
            str(row["observation_size"]),
            str(row["action_size"]),
            f"{row['step_seconds']:g} s",
            ", ".join(row["lidar_blocks"]),
            ", ".join(row["cost_terms"]) or "-",
        )
    output_console().print(table)
    return 0
