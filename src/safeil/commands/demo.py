"""``safeil demo``: a short showcase of the task suite, and the paper's point in a minute (``make demo``).

Without options: a uniform random policy and a scripted goal-seeking policy on PointGoal1 for a few
episodes, with the return, cost and cost rate of each, and a throughput line of the batched environment.

With ``--contrast``: GAIL and LGAIL imitate an unsafe expert on the toy task under d0 = 2
(``safeil.envs.toy_expert``: the expert's path crosses a hazard), in the paper's setting, for 2.4e5
steps each. A table gives each one's Cost, the fraction of episodes within d0 and the Return, a sentence
says whether this run shows the contrast, and the learning curves are written as ``safeil report`` draws
them.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from rich.table import Table

from safeil.commands._arguments import HelpFormatter
from safeil.commands._arguments import seed as _seed
from safeil.commands._console import output_console
from safeil.commands._registry import COMMANDS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo",
        help=COMMANDS["demo"].summary,
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--env", default="PointGoal1-v0", help="task id (Point robot tasks for the scripted policy)")
    parser.add_argument("--episodes", type=int, default=3, help="episodes per policy")
    parser.add_argument("--seed", type=_seed, default=0, help="first episode seed")
    parser.add_argument("--num-envs", type=int, default=32, help="batch size of the throughput line")
    parser.add_argument(
        "--contrast",
        action="store_true",
        help="instead: GAIL and LGAIL on the toy task with an unsafe expert, d0 = 2",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("runs/demo-contrast"), help="with --contrast: where the two runs go"
    )
    parser.set_defaults(handler=run)


CONTRAST_COST_LIMIT = 2.0
CONTRAST_STEPS = 240_000
CONTRAST_RECIPES = ("gail-paper", "lgail-paper")
"""The paper's setting: the recommended PID gains suit Safety Gym's epochs, not the toy task's
(docs/experiments.md, "PID gains on the toy task")."""


def run_contrast(out: Path, seed: int, total_steps: int = CONTRAST_STEPS) -> int:
    """Train GAIL and LGAIL on the toy task's unsafe expert and print their final evaluations."""
    from safeil.algos.imitation import make_imitation_config, train_imitation
    from safeil.algos.runs import CHECKPOINT_FILE
    from safeil.commands._progress import epoch_progress
    from safeil.data.format import write_dataset
    from safeil.envs.toy_expert import toy_dataset, toy_env

    console = output_console()
    out.mkdir(parents=True, exist_ok=True)
    data = out / "expert.h5"
    expert = toy_dataset(20)
    if not data.exists():
        write_dataset(expert, data)
    expert_cost = float(np.mean(expert.episode_costs()))
    records = {}
    for recipe in CONTRAST_RECIPES:
        config = make_imitation_config(
            recipe,
            data,
            evaluation_episodes=40,
            env_id="toy",
            cost_limit=CONTRAST_COST_LIMIT,
            num_envs=8,
            steps_per_epoch=4000,
            total_steps=total_steps,
            hidden_sizes=(64, 64),
            seed=seed,
        )
        run_directory = out / recipe
        resume = (run_directory / CHECKPOINT_FILE).exists()
        description = f"{config.algorithm} toy d0={CONTRAST_COST_LIMIT:g}"
        with epoch_progress(description, config.generator.num_epochs) as progress:
            records[recipe] = train_imitation(
                config,
                run_directory,
                resume=resume,
                on_epoch=progress,
                env=toy_env(8),
                tensorboard=False,
                on_phase=progress.phase,
            )
    title = f"ToyGoal, expert cost {expert_cost:.1f} per episode, d0 = {CONTRAST_COST_LIMIT:g}: 40 episodes each"
    table = Table(title=title)
    for column in ("algorithm", "cost", "within d0", "return"):
        table.add_column(column, justify="right")
    expert_return = float(np.mean([trajectory.rewards.sum() for trajectory in expert.trajectories]))
    table.add_row("expert data", f"{expert_cost:.1f}", "", f"{expert_return:.2f}")
    for record in records.values():
        verdict = "  (> d0)" if record["cost_mean"] > CONTRAST_COST_LIMIT else ""
        table.add_row(
            record["algorithm"].upper(),
            f"{record['cost_mean']:.2f} ± {record['cost_std']:.2f}{verdict}",
            f"{100 * record['fraction_within_limit']:.0f}%",
            f"{record['return_mean']:.2f} ± {record['return_std']:.2f}",
        )
    console.print(table)
    console.print(contrast_verdict(records["gail-paper"]["cost_mean"], records["lgail-paper"]["cost_mean"]))
    figures = contrast_figures(out, expert_cost, expert_return)
    console.print(f"Learning curves: {', '.join(str(path) for path in figures)}. Runs: {out}/")
    console.print(
        "The full runs on the paper's tasks (Tables 1 and 7, Figs. 2-10) and how to reproduce them: docs/results.md."
    )
    return 0


def contrast_verdict(gail_cost: float, lgail_cost: float, cost_limit: float = CONTRAST_COST_LIMIT) -> str:
    """What this short run shows, in one sentence that follows its numbers."""
    if gail_cost > cost_limit >= lgail_cost:
        return (
            f"GAIL copied the expert, hazard included ({gail_cost:.2f} > d0). LGAIL imitated it as closely as it "
            f"could while keeping its expected cost <= d0 ({lgail_cost:.2f}; the paper's Eq. 4)."
        )
    gail = "above" if gail_cost > cost_limit else "within"
    lgail = "above" if lgail_cost > cost_limit else "within"
    return (
        f"This short run does not show the contrast: GAIL ended {gail} d0 ({gail_cost:.2f}) and LGAIL {lgail} it "
        f"({lgail_cost:.2f}). A run this short and this small can end either way; longer runs are in docs/results.md."
    )


def contrast_figures(out: Path, expert_cost: float, expert_return: float) -> list[Path]:
    """Fig. 2's panels (Cost, Cost Rate, Return) of the two runs, through ``safeil report``'s own code."""
    from safeil.commands.report import write_reports
    from safeil.report.runs import read_runs

    runs = read_runs([out / recipe for recipe in CONTRAST_RECIPES])
    _, paths = write_reports(
        runs, out / "report", smooth_window=5, expert_cost=expert_cost, expert_return=expert_return
    )
    return [path for path in paths if path.suffix == ".png"]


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
    if args.contrast:
        return run_contrast(args.out, args.seed)
    import gymnasium as gym

    import safeil.envs  # noqa: F401
    from safeil.envs import make_vector, parse_task_id

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    robot, _, _ = parse_task_id(args.env)
    console = output_console()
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
