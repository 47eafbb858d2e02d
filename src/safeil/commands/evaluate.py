"""``safeil eval``: evaluate a trained policy (run directory or checkpoint)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from safeil._threads import EPISODE_TORCH_THREADS
from safeil.algos.evaluation_defaults import EVALUATION_EPISODES, EVALUATION_NUM_ENVS, EVALUATION_SEED
from safeil.commands._arguments import HelpFormatter
from safeil.commands._arguments import non_negative_float as _limit
from safeil.commands._arguments import positive_int as _positive_int
from safeil.commands._arguments import seed as _seed
from safeil.commands._registry import COMMANDS


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "eval",
        help=COMMANDS["eval"].summary,
        description=(
            "Run a trained policy (a run directory, a checkpoint or a slim policy file; a run that delivered a "
            "policy under --confidence is evaluated on that policy) for --episodes seeded episodes and print the "
            "episode return and cost (mean and std), the fraction of episodes within the cost limit and the cost "
            "rate. The mean action is used unless --stochastic is given."
        ),
        formatter_class=HelpFormatter,
    )
    parser.add_argument("run", type=Path, help="run directory or checkpoint file")
    parser.add_argument("--episodes", type=_positive_int, default=EVALUATION_EPISODES, help="evaluation episodes")
    parser.add_argument("--env", default=None, help="environment id (default: the checkpoint's)")
    parser.add_argument("--cost-limit", type=_limit, default=None, help="default: the training cost limit")
    parser.add_argument(
        "--num-envs",
        type=_positive_int,
        default=EVALUATION_NUM_ENVS,
        help="episodes run in parallel (capped at --episodes)",
    )
    parser.add_argument("--seed", type=_seed, default=EVALUATION_SEED, help="reset seed of the evaluation episodes")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the mean action")
    parser.add_argument(
        "--torch-threads",
        type=_positive_int,
        default=EPISODE_TORCH_THREADS,
        help="torch threads of the policy: other counts round differently, and the tasks turn that into other "
        "episodes (training, its delivery and the sweep use one)",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument(
        "--episodes-csv",
        type=Path,
        default=None,
        metavar="FILE",
        help="also write one CSV row per episode (sub-environment, return, cost, length, within the limit), to "
        "find the episodes behind a mean",
    )
    parser.set_defaults(handler=run_eval)


def run_eval(args: argparse.Namespace) -> int:
    from safeil.algos.environments import make_env
    from safeil.algos.evaluation import episodes_csv, evaluate_policy, load_policy
    from safeil.algos.runs import atomic_write_bytes

    if args.episodes_csv is not None and args.episodes_csv.is_dir():
        raise ValueError(f"--episodes-csv {args.episodes_csv} is a directory; expected the path of a CSV file")
    policy, metadata = load_policy(args.run, deterministic=not args.stochastic, rng=np.random.default_rng(args.seed))
    env_id = args.env or metadata.env_id
    cost_limit = metadata.cost_limit if args.cost_limit is None else float(args.cost_limit)
    env = make_env(env_id, min(args.num_envs, args.episodes))
    try:
        observation_dim = int(np.prod(env.single_observation_space.shape))
        action_dim = int(np.prod(env.single_action_space.shape))
        if (observation_dim, action_dim) != (metadata.observation_dim, metadata.action_dim):
            raise ValueError(
                f"environment {env_id!r} has observation_dim {observation_dim} and action_dim {action_dim}, "
                f"but the checkpoint ({metadata.env_id}) has observation_dim {metadata.observation_dim} "
                f"and action_dim {metadata.action_dim}"
            )
        result = evaluate_policy(
            env, policy, args.episodes, cost_limit, seed=args.seed, torch_threads=args.torch_threads
        )
    finally:
        env.close()
    summary = result.summary()
    if args.episodes_csv is not None:
        text = episodes_csv(result).encode()
        atomic_write_bytes(args.episodes_csv, lambda handle: handle.write(text))
    if args.json:
        print(json.dumps({"env_id": env_id, "checkpoint": str(metadata.checkpoint), **summary}))
    else:
        mode = "stochastic" if args.stochastic else "deterministic"
        print(f"{env_id}  {metadata.algorithm}  epoch {metadata.epoch}  {args.episodes} episodes ({mode})")
        print(f"return {result.return_mean:.2f} +- {result.return_std:.2f}")
        print(f"cost   {result.cost_mean:.2f} +- {result.cost_std:.2f}")
        print(f"within cost limit {cost_limit:g}: {100 * result.fraction_within_limit:.1f}% of episodes")
    return 0
