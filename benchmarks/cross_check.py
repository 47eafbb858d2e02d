"""Does a policy behave the same on safeil's task and on the reference Safety-Gymnasium task?

Runs the same policy (the scripted goal-seeker of ``safeil demo``, or a portable ``.npz`` policy
exported by ``safeil.algos.policy_files``) for the same episode seeds on both implementations and prints the
return and cost of each, with their means and the per-seed differences. The reference runs in a
subprocess under ``--reference-python`` (see benchmarks/reference_data/README.md)::

    python benchmarks/cross_check.py --reference-python REFENV/bin/python --episodes 20 \
        --json benchmarks/results/cross_check/scripted.json > benchmarks/results/cross_check/scripted.txt

The records that back docs/performance.md and docs/results.md are in ``benchmarks/results/cross_check/``
(``<Task>_expert-<k>``: a shipped expert, exported with ``safeil expert export --portable``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np

import safeil  # noqa: F401  (registers the environments)
from reference_pool import WORKER
from safeil.commands.demo import scripted_goal_policy


def portable_policy(path: Path):  # type: ignore[no-untyped-def]
    from safeil.algos.policy_files import load_portable_policy

    return load_portable_policy(path)


def safeil_episodes(env_id: str, policy, episodes: int, seed: int) -> tuple[list[float], list[float]]:  # type: ignore[no-untyped-def]
    env = gym.make(f"safeil/{env_id}")
    returns, costs = [], []
    for episode in range(episodes):
        observation, _ = env.reset(seed=seed + episode)
        episode_return = episode_cost = 0.0
        done = False
        while not done:
            observation, reward, terminated, truncated, info = env.step(np.clip(policy(observation), -1, 1))
            episode_return += float(reward)
            episode_cost += float(info["cost"])
            done = terminated or truncated
        returns.append(episode_return)
        costs.append(episode_cost)
    env.close()
    return returns, costs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="PointGoal1-v0", help="safeil task id")
    parser.add_argument("--policy", default="scripted-goal", help="'scripted-goal' or a portable policy .npz")
    parser.add_argument("--episodes", type=int, default=20, help="episodes on each implementation")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--reference-python", required=True, help="Python 3.10 with safety-gymnasium 1.0.0")
    parser.add_argument("--json", type=Path, help="write the per-episode figures here")
    args = parser.parse_args()

    policy = scripted_goal_policy if args.policy == "scripted-goal" else portable_policy(Path(args.policy))
    ours = safeil_episodes(args.env, policy, args.episodes, args.seed)
    command = [args.reference_python, str(WORKER), "evaluate", "--env", f"Safety{args.env}", "--policy", args.policy]
    command += ["--episodes", str(args.episodes), "--seed", str(args.seed)]
    reference = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
    theirs = (reference["returns"], reference["costs"])
    print(f"{'seed':>5}{'return safeil':>15}{'return ref':>12}{'cost safeil':>13}{'cost ref':>10}")
    for episode in range(args.episodes):
        print(
            f"{args.seed + episode:>5}{ours[0][episode]:>15.2f}{theirs[0][episode]:>12.2f}"
            f"{ours[1][episode]:>13.0f}{theirs[1][episode]:>10.0f}"
        )
    for name, (returns, costs) in (("safeil", ours), ("reference", theirs)):
        print(
            f"{name:>10}: return {np.mean(returns):.2f} ± {np.std(returns):.2f}, "
            f"cost {np.mean(costs):.1f} ± {np.std(costs):.1f}"
        )
    if args.json:
        args.json.write_text(json.dumps({"safeil": ours, "reference": theirs, "policy": args.policy, "env": args.env}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
