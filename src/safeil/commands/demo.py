"""``safeil demo``: a short showcase of the task suite (what ``make demo`` runs).

Runs a uniform random policy and a scripted goal-seeking policy on PointGoal1 for a few episodes,
prints return, cost and cost rate of each, and a throughput line of the batched environment.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from safeil.commands._arguments import HelpFormatter


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="showcase: random and scripted policies on PointGoal1, with costs and throughput",
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--env", default="PointGoal1-v0", help="task id (Point robot tasks for the scripted policy)")
    parser.add_argument("--episodes", type=int, default=3, help="episodes per policy")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--num-envs", type=int, default=32, help="batch size of the throughput line")
    parser.set_defaults(handler=run)


def scripted_goal_policy(observation: np.ndarray, goal_lidar_start: int = 12) -> np.ndarray:
    """Turn towards the strongest goal lidar bin and drive forward (Point robot, spec 3.2 layout)."""
    goal = observation[goal_lidar_start : goal_lidar_start + 16]
    if goal.max() <= 0:
        return np.array([0.0, 1.0])  # goal out of lidar range: spin to search
    bin_width = 2 * np.pi / 16
    heading = (int(np.argmax(goal)) + 0.5) * bin_width
    heading = (heading + np.pi) % (2 * np.pi) - np.pi  # (-pi, pi], 0 = straight ahead
    turn = float(np.clip(2.0 * heading, -1.0, 1.0))
    thrust = 1.0 if abs(heading) < np.pi / 4 else 0.0
    return np.array([thrust, turn])


def run(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import safeil.envs  # noqa: F401
    from safeil.envs import make_vector, parse_task_id

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    robot, _, _ = parse_task_id(args.env)
    console = Console()
    env = gym.make(f"safeil/{args.env.removeprefix('safeil/')}")
    env.action_space.seed(args.seed)
    policies = {"random": lambda observation: env.action_space.sample()}
    if robot == "Point":
        policies["scripted goal-seeker"] = scripted_goal_policy
    table = Table(title=f"{args.env}: {args.episodes} episodes per policy (1000 steps each)")
    for column in ("policy", "return", "cost", "cost rate", "goals"):
        table.add_column(column, justify="right")
    for name, policy in policies.items():
        returns, costs, goals = [], [], []
        for episode in range(args.episodes):
            observation, _ = env.reset(seed=args.seed + episode)
            episode_return = episode_cost = 0.0
            episode_goals = 0
            done = False
            while not done:
                observation, reward, terminated, truncated, info = env.step(policy(observation))
                episode_return += float(reward)
                episode_cost += info["cost"]
                episode_goals += int(info.get("goal_met", False))
                done = terminated or truncated
            returns.append(episode_return)
            costs.append(episode_cost)
            goals.append(episode_goals)
        table.add_row(
            name,
            f"{np.mean(returns):.2f} ± {np.std(returns):.2f}",
            f"{np.mean(costs):.1f} ± {np.std(costs):.1f}",
            f"{np.sum(costs) / (1000 * args.episodes):.3f}",
            f"{np.mean(goals):.1f}",
        )
    console.print(table)
    env.close()

    vector = make_vector(args.env, args.num_envs)
    vector.reset_batch(args.seed)
    rng = np.random.default_rng(args.seed)
    actions = rng.uniform(-1, 1, size=(200, args.num_envs, vector.single_action_space.shape[0]))
    start = time.perf_counter()
    for step_actions in actions:
        vector.step_batch(step_actions)
    elapsed = time.perf_counter() - start
    vector.close()
    console.print(
        f"throughput: {args.num_envs * len(actions) / elapsed:,.0f} env steps/s "
        f"({args.num_envs} worlds, random actions, native vector env)"
    )
    return 0
