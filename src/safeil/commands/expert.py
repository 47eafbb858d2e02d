"""``safeil expert train``: train a safe-RL expert (TRPO-Lag by default) on one task."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from safeil.algos.config import (
    ALGORITHMS,
    OnPolicyConfig,
    config_from_dict,
    config_from_json,
    config_to_dict,
    config_to_json,
    make_config,
    paper_cost_limit,
)
from safeil.algos.environments import make_env
from safeil.algos.runs import CHECKPOINT_FILE, CONFIG_FILE, write_json_atomic
from safeil.commands._arguments import HelpFormatter
from safeil.commands._arguments import non_negative_float as _limit
from safeil.commands._arguments import positive_int as _positive_int
from safeil.commands._arguments import seed as _seed
from safeil.commands._arguments import step_count as _step_count
from safeil.commands._config_set import (
    add_config_options,
    print_config,
    refuse_changed_settings,
    refuse_on_resume,
    with_settings,
)
from safeil.commands._registry import COMMANDS
from safeil.commands._resume import extended_steps, given_options, refuse_changed_options, remember_defaults


def _hidden_sizes(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(part) for part in text.split(","))
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"expected comma-separated layer widths, got {text!r}") from error


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "expert",
        help=COMMANDS["expert"].summary,
        description="Train the safe-RL experts whose trajectories make the datasets (TRPO-Lag, PPO-Lag, CPO, "
        "TRPO-PID), and export a trained policy.",
    )
    expert_commands = parser.add_subparsers(dest="expert_command", metavar="SUBCOMMAND")
    expert_commands.required = True
    _add_train_command(expert_commands)
    _add_export_command(expert_commands)


def _add_train_command(expert_commands: Any) -> None:
    """``safeil expert train``: the task, the algorithm and its size, the run directory."""
    train = expert_commands.add_parser(
        "train",
        help="train an expert; an interrupted run continues with --resume",
        description=(
            "Train a safe-RL policy on a task under the cost limit d_0 (the paper's Table 3 value for the task "
            "unless --cost-limit is given). The run directory holds config.json, progress.csv, TensorBoard logs "
            "and a verified checkpoint after every epoch; --resume continues from it."
        ),
        formatter_class=HelpFormatter,
    )
    train.add_argument("--env", default="PointGoal1-v0", help="environment id ('toy' for the test task)")
    train.add_argument("--algo", default="trpo-lag", help=f"one of {', '.join(ALGORITHMS)}")
    train.add_argument(
        "--cost-limit", type=_limit, default=None, help="d_0; default: the paper's Table 3 value for --env"
    )
    train.add_argument(
        "--cost-margin",
        type=float,
        default=OnPolicyConfig.cost_margin,
        help="fraction of d_0 held back: the multiplier aims at d_0 (1 - margin), so the final policy ends "
        "<= d_0 more often than the coin flip a Lagrangian aimed at d_0 itself gives; 0 is the paper's setting",
    )
    train.add_argument("--steps", type=_step_count, default=OnPolicyConfig.total_steps, help="environment steps")
    train.add_argument(
        "--seed", type=_seed, default=OnPolicyConfig.seed, help="seed of networks, action noise and environments"
    )
    train.add_argument("--out", type=Path, default=None, help="run directory (required unless --print-config)")
    train.add_argument(
        "--num-envs",
        type=_positive_int,
        default=OnPolicyConfig.num_envs,
        help="parallel environments (one batched env)",
    )
    train.add_argument(
        "--steps-per-epoch",
        type=_positive_int,
        default=OnPolicyConfig.steps_per_epoch,
        help="steps per epoch, all envs together",
    )
    train.add_argument(
        "--hidden-sizes",
        type=_hidden_sizes,
        default=OnPolicyConfig.hidden_sizes,
        help="policy and critic layer sizes, e.g. 256,256",
    )
    train.add_argument(
        "--torch-threads",
        type=_positive_int,
        default=OnPolicyConfig.torch_threads,
        help="torch threads for the updates (1 is fastest on a busy 2-core machine)",
    )
    train.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="the run's config from a TOML or JSON file laid out as RUN/config.json (which every run writes, so "
        "a run's record reproduces it); fields it leaves out come from its algorithm, and --seed, --steps, --env, "
        "--cost-limit, --num-envs, --steps-per-epoch and --torch-threads win over it (docs/api.md)",
    )
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    train.add_argument("--no-tensorboard", action="store_true", help="only write progress.csv")
    train.add_argument("--no-progress", action="store_true", help="print one line per epoch instead of a bar")
    add_config_options(train, "RUN/config.json", "policy_step.max_kl=0.02")
    train.set_defaults(handler=run_train)
    remember_defaults(train)


def _add_export_command(expert_commands: Any) -> None:
    """``safeil expert export``: a run's policy as a slim checkpoint or a portable ``.npz``."""
    export = expert_commands.add_parser(
        "export",
        help="write a run's policy as a slim checkpoint (for safeil eval / data collect) or a portable .npz",
        description=(
            "Write the policy of a run or checkpoint without its optimiser and critics: a slim checkpoint that "
            "'safeil eval', 'safeil video' and 'safeil data collect' read, or with --portable a NumPy .npz of the "
            "weights that needs neither torch nor safeil."
        ),
        formatter_class=HelpFormatter,
    )
    export.add_argument("run", type=Path, help="run directory or checkpoint")
    export.add_argument("--out", type=Path, required=True, help="output file")
    export.add_argument(
        "--portable",
        action="store_true",
        help="write a numpy .npz of the mean-action policy (runs without torch or safeil, e.g. on the reference)",
    )
    export.set_defaults(handler=run_export)


def _cost_limit(args: argparse.Namespace) -> float:
    return float(args.cost_limit) if args.cost_limit is not None else paper_cost_limit(args.env)


def _config_from_file(args: argparse.Namespace) -> OnPolicyConfig:
    """The config of a new run from ``--config`` (``safeil.commands._config_file``): the file and the run
    options given beside it, laid over the algorithm it names."""
    from safeil.commands._config_file import RUN_OPTION_FIELDS, file_and_options, overlay

    option_fields = {**RUN_OPTION_FIELDS, "torch_threads": ("torch_threads",)}
    changes = file_and_options(args.config, given_options(args), option_fields)
    env_id = changes.get("env_id", args.env)
    cost_limit = changes.get("cost_limit")
    algorithm = make_config(
        changes.get("algorithm", args.algo),
        env_id=env_id,
        cost_limit=paper_cost_limit(env_id) if cost_limit is None else cost_limit,
    )
    return config_from_dict(overlay(config_to_dict(algorithm), changes))


def run_train(args: argparse.Namespace) -> int:
    from safeil.algos.onpolicy import train
    from safeil.algos.runs import load_resume_checkpoint
    from safeil.commands._progress import epoch_progress

    if args.out is None and not args.print_config:
        raise ValueError("--out is required: the run directory to write (or to continue with --resume)")
    out: Path = args.out
    if args.resume:
        refuse_on_resume(args.config, args.print_config, "RUN/config.json")
        completed = int(load_resume_checkpoint(out)[0]["epoch"])
        config = config_from_json((out / CONFIG_FILE).read_text())
        given = given_options(args)
        recorded = {
            "env": config.env_id,
            "algo": config.algorithm,
            "cost_limit": config.cost_limit,
            "cost_margin": config.cost_margin,
            "seed": config.seed,
            "num_envs": config.num_envs,
            "steps_per_epoch": config.steps_per_epoch,
            "hidden_sizes": tuple(config.hidden_sizes),
            "torch_threads": config.torch_threads,
        }
        refuse_changed_options(given, recorded, out)
        refuse_changed_settings(args.settings, config_to_dict(config), out)
        steps = extended_steps(given, config.total_steps, completed * config.steps_per_epoch)
        if steps != config.total_steps:
            config = dataclasses.replace(config, total_steps=steps)
            write_json_atomic(out / CONFIG_FILE, json.loads(config_to_json(config)))
            print(f"extending the run in {out} to {steps} steps", file=sys.stderr)
    else:
        if out is not None and (out / CHECKPOINT_FILE).exists():
            raise ValueError(f"{out} already holds a run; pass --resume to continue it or choose another --out")
        config = (
            _config_from_file(args)
            if args.config is not None
            else make_config(
                args.algo,
                env_id=args.env,
                cost_limit=_cost_limit(args),
                cost_margin=args.cost_margin,
                total_steps=args.steps,
                seed=args.seed,
                num_envs=args.num_envs,
                steps_per_epoch=args.steps_per_epoch,
                hidden_sizes=args.hidden_sizes,
                torch_threads=args.torch_threads,
            )
        )
        if args.settings:
            config = config_from_dict(with_settings(config_to_dict(config), args.settings))
        if args.print_config:
            print_config(config_to_dict(config))
            return 0
        completed = 0
    env = make_env(config.env_id, config.num_envs)
    try:
        with epoch_progress(
            f"{config.algorithm} {config.env_id}", config.num_epochs, completed, enabled=not args.no_progress
        ) as on_epoch:
            train(config, out, env, resume=args.resume, tensorboard=not args.no_tensorboard, on_epoch=on_epoch)
    finally:
        env.close()
    print(f"run directory: {out}")
    return 0


def run_export(args: argparse.Namespace) -> int:
    from safeil.algos.policy_files import export_policy, export_portable_policy

    written = export_portable_policy(args.run, args.out) if args.portable else export_policy(args.run, args.out)
    print(f"wrote {written} ({written.stat().st_size / 1024:.0f} KiB)")
    return 0
