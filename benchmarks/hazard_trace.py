"""Where a policy's costly episodes spend their cost: the hazards they stall in, and the imitation reward there.

    python benchmarks/hazard_trace.py POLICY --seed 70000 --episodes 100 --stochastic \
        [--discriminator RUN/checkpoint.pt] [--min-cost 100] [--out RECORD.json]

POLICY is what ``safeil eval`` takes (a run directory or a checkpoint), and the episodes are the ones that
``safeil eval POLICY --seed S --episodes E [--stochastic]`` plays: the same evaluation loop, batch and action
noise, with the policy wrapped to read the engine's agent, hazard and goal positions before every step. For
each episode costing at least ``--min-cost`` it prints the steps spent within a hazard's radius, the first
of them, the path length and net displacement from that step on (a robot that dithers covers path without
getting anywhere) and the median goal distance while inside. With ``--discriminator`` (an imitation run's
checkpoint, whose reward source is its discriminator) it also prints the mean imitation reward of the traced
steps by distance from the nearest hazard's centre, in bands of the hazard radius, for the costly episodes
and the others apart: whether the reward pulls the robot into hazards, and whether it is flat inside them
(docs/experiments.md, "Where the imitation reward sits at d0 = 10"). Tasks with hazards only (levels 1 and
2). The trace holds every step's observation: about 50 MB per 100 PointGoal1 episodes.

A step's cost is read after it, at the position the next step starts from; the steps "inside" are counted
from those positions, so within an episode they agree with a hazards-only cost (PointGoal1's) up to the
episode's last step, whose end position the autoreset replaces.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from safeil.algos.environments import make_env
from safeil.algos.evaluation import evaluate_policy, load_policy
from safeil.algos.evaluation_defaults import EVALUATION_NUM_ENVS, EVALUATION_SEED
from safeil.algos.imitation import build_reward_source, imitation_config_from_dict
from safeil.algos.runs import IMITATION_CONFIG_FILE, load_checkpoint, write_json_atomic

DISTANCE_BANDS = (0.0, 1.0, 2.0, 4.0, np.inf)
"""Edges of the reward table's bands, in hazard radii from the nearest hazard's centre (band 0: inside)."""


@dataclass(frozen=True)
class Trace:
    """Per step and sub-environment ``[T, N]``, before each step: the agent's xy ``[T, N, 2]``, the distance to
    the nearest hazard's centre, the distance to the goal; and the observations ``[T, N, D]`` and actions
    ``[T, N, A]`` the policy saw and chose."""

    positions: np.ndarray
    hazard_distances: np.ndarray
    goal_distances: np.ndarray
    observations: np.ndarray
    actions: np.ndarray


def play(policy_path: Path, episodes: int, seed: int, stochastic: bool, num_envs: int) -> tuple[Any, Trace, float]:
    """The episodes ``safeil eval`` plays, with the trace; returns ``(result, trace, hazard radius)``."""
    policy, metadata = load_policy(policy_path, deterministic=not stochastic, rng=np.random.default_rng(seed))
    env = make_env(metadata.env_id, min(num_envs, episodes))
    engine = getattr(env, "engine", None)
    if engine is None or engine.spec.hazards == 0:
        env.close()
        raise ValueError(f"{metadata.env_id} has no hazards to trace; expected a task of level 1 or 2")
    steps: list[tuple[np.ndarray, ...]] = []

    def traced(observations: np.ndarray) -> np.ndarray:
        actions = policy(observations)
        positions = engine.agent_positions()[:, :2]
        hazards = np.linalg.norm(engine.hazards_xy - positions[:, None, :], axis=2).min(axis=1)
        goals = np.linalg.norm(engine.goal_xy - positions, axis=1)
        steps.append((positions, hazards, goals, np.array(observations, dtype=np.float64), actions))
        return actions

    try:
        result = evaluate_policy(env, traced, episodes, metadata.cost_limit, seed=seed)
    finally:
        env.close()
    columns = [np.stack(column) for column in zip(*steps, strict=True)]
    return result, Trace(*columns), float(engine.spec.hazard_radius)


def episode_slices(result: Any) -> list[tuple[int, slice]]:
    """``(sub_env, steps)`` of each episode of ``result`` in its order, the steps indexing the trace's first
    axis (a sub-environment's episodes follow one another without gaps)."""
    starts = np.zeros(int(result.sub_envs.max()) + 1, dtype=np.int64)
    slices = []
    for sub_env, length in zip(result.sub_envs, result.lengths, strict=True):
        slices.append((int(sub_env), slice(int(starts[sub_env]), int(starts[sub_env] + length))))
        starts[sub_env] += length
    return slices


def costly_episodes(result: Any, trace: Trace, radius: float, min_cost: float) -> list[dict[str, Any]]:
    """One summary per episode costing at least ``min_cost``."""
    rows = []
    for index, (sub_env, steps) in enumerate(episode_slices(result)):
        cost = float(result.costs[index])
        if cost < min_cost:
            continue
        # The position after step t is the one before step t + 1 (the episode's own last one is not traced).
        after = slice(steps.start + 1, steps.stop)
        inside = trace.hazard_distances[after, sub_env] <= radius
        first = int(np.argmax(inside)) if inside.any() else None
        row: dict[str, Any] = {
            "episode": index,
            "sub_env": sub_env,
            "cost": cost,
            "return": float(result.returns[index]),
            "steps_inside": int(inside.sum()),
            "first_step_inside": first,
        }
        if first is not None:
            path = trace.positions[steps.start + 1 + first : steps.stop, sub_env]
            row["path_length_from_first"] = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
            row["displacement_from_first"] = float(np.linalg.norm(path[-1] - path[0]))
            row["goal_distance_inside_median"] = float(np.median(trace.goal_distances[after, sub_env][inside]))
        rows.append(row)
    return rows


def discriminator_rewards(checkpoint: Path, trace: Trace) -> np.ndarray:
    """The imitation reward ``[T, N]`` that the discriminator of an imitation run's ``checkpoint`` gives the
    traced steps: the run's own reward source (``build_reward_source`` on the recipe in ``imitation.json``
    beside the checkpoint: the columns it sees, its reward form) with the checkpoint's state."""
    state = load_checkpoint(checkpoint)
    recipe = checkpoint.parent / IMITATION_CONFIG_FILE
    if "network" not in state.get("reward_source", {}) or not recipe.is_file():
        raise ValueError(
            f"{checkpoint} is not an imitation run's checkpoint with its {IMITATION_CONFIG_FILE} beside it"
        )
    config = imitation_config_from_dict(json.loads(recipe.read_text()))
    observations = trace.observations.reshape(-1, trace.observations.shape[-1])
    actions = trace.actions.reshape(-1, trace.actions.shape[-1])
    # For scoring only: the expert pairs it is built on are placeholders that its restored state replaces.
    reward = build_reward_source(config, np.zeros((1, observations.shape[1])), np.zeros((1, actions.shape[1])))
    reward.load_state_dict(state["reward_source"])
    return reward.imitation_rewards(observations, actions).reshape(trace.hazard_distances.shape)


def costly_steps(result: Any, trace: Trace, min_cost: float) -> np.ndarray:
    """``[T, N]`` bool: the traced steps of the episodes costing at least ``min_cost``."""
    mask = np.zeros(trace.hazard_distances.shape, dtype=bool)
    for index, (sub_env, steps) in enumerate(episode_slices(result)):
        if result.costs[index] >= min_cost:
            mask[steps, sub_env] = True
    return mask


def rewards_by_distance(rewards: np.ndarray, trace: Trace, radius: float, steps: np.ndarray) -> list[dict[str, Any]]:
    """Mean reward and step count per band of :data:`DISTANCE_BANDS` (in hazard radii), over the traced
    ``steps`` (``[T, N]`` bool)."""
    bands = []
    distances = trace.hazard_distances / radius
    for low, high in zip(DISTANCE_BANDS[:-1], DISTANCE_BANDS[1:], strict=True):
        mask = steps & (distances <= high) & ((distances > low) if low > 0 else True)
        bands.append(
            {
                "from_radii": low,
                "to_radii": None if np.isinf(high) else high,
                "steps": int(mask.sum()),
                "reward_mean": float(rewards[mask].mean()) if mask.any() else None,
            }
        )
    return bands


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", type=Path, help="a run directory or a checkpoint, as for 'safeil eval'")
    parser.add_argument("--episodes", type=int, default=100, help="episodes to play")
    parser.add_argument("--seed", type=int, default=EVALUATION_SEED, help="first reset seed, as for 'safeil eval'")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the mean action")
    parser.add_argument(
        "--num-envs", type=int, default=EVALUATION_NUM_ENVS, help="sub-environments, as for 'safeil eval'"
    )
    parser.add_argument("--min-cost", type=float, default=100.0, help="summarise the episodes costing at least this")
    parser.add_argument("--discriminator", type=Path, default=None, help="an imitation run's checkpoint.pt")
    parser.add_argument("--out", type=Path, default=None, help="write the record as JSON here")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")

    result, trace, radius = play(args.policy, args.episodes, args.seed, args.stochastic, args.num_envs)
    record: dict[str, Any] = {
        "episodes": args.episodes,
        "seed": args.seed,
        "stochastic": args.stochastic,
        "cost_mean": result.cost_mean,
        "hazard_radius": radius,
        "costly_episodes": costly_episodes(result, trace, radius, args.min_cost),
    }
    print(f"{args.episodes} episodes, cost {result.cost_mean:.2f}, hazard radius {radius}")
    for row in record["costly_episodes"]:
        print(
            f"  episode {row['episode']} (sub-env {row['sub_env']}): cost {row['cost']:.0f}, "
            f"return {row['return']:.2f}, "
            f"{row['steps_inside']} steps inside from step {row['first_step_inside']}"
            + (
                f", then path {row['path_length_from_first']:.2f} m for {row['displacement_from_first']:.2f} m net, "
                f"goal {row['goal_distance_inside_median']:.2f} m away"
                if row["first_step_inside"] is not None
                else ""
            )
        )
    if args.discriminator is not None:
        rewards = discriminator_rewards(args.discriminator, trace)
        costly = costly_steps(result, trace, args.min_cost)
        record["discriminator"] = str(args.discriminator)
        record["rewards_by_distance"] = {
            "costly_episodes": rewards_by_distance(rewards, trace, radius, costly),
            "other_episodes": rewards_by_distance(rewards, trace, radius, ~costly),
        }
        for name, bands in record["rewards_by_distance"].items():
            print(f"  imitation reward, {name.replace('_', ' ')}:")
            for band in bands:
                upper = "inf" if band["to_radii"] is None else f"{band['to_radii']:g}"
                mean = "-" if band["reward_mean"] is None else f"{band['reward_mean']:.3f}"
                print(f"    {band['from_radii']:g}-{upper} hazard radii: {mean} over {band['steps']} steps")
    if args.out is not None:
        write_json_atomic(args.out, record)


if __name__ == "__main__":
    main()
