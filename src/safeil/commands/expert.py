"""``safeil expert train``: train a safe-RL expert (TRPO-Lag by default) on one task."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from safeil.algos.config import ALGORITHMS, EXPERT_COST_LIMITS, config_from_json, make_config
from safeil.algos.environments import make_env
from safeil.algos.runs import CHECKPOINT_FILE, CONFIG_FILE


def _step_count(text: str) -> int:
    """Accept ``1e7`` as well as ``10000000``."""
    try:
        value = float(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"expected a number of steps, got {text!r}") from error
    if not math.isfinite(value) or value < 1 or value != int(value):
        raise argparse.ArgumentTypeError(f"expected a positive whole number of steps, got {text!r}")
    return int(value)


def _hidden_sizes(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(part) for part in text.split(","))
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"expected comma-separated layer widths, got {text!r}") from error


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("expert", help="train safe-RL experts")
    expert_commands = parser.add_subparsers(dest="expert_command", metavar="SUBCOMMAND")
    expert_commands.required = True
    train = expert_commands.add_parser(
        "train",
        help="train an expert; an interrupted run continues with --resume",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    train.add_argument("--env", default="PointGoal1-v0", help="environment id ('toy' for the test task)")
    train.add_argument("--algo", default="trpo-lag", help=f"one of {', '.join(ALGORITHMS)}")
    train.add_argument(
        "--cost-limit", type=float, default=None, help="d_0; default: the paper's Table 3 value for --env"
    )
    train.add_argument("--steps", type=_step_count, default=10_000_000, help="environment steps")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--out", type=Path, required=True, help="run directory")
    train.add_argument("--num-envs", type=int, default=20)
    train.add_argument("--steps-per-epoch", type=int, default=20_000)
    train.add_argument("--hidden-sizes", type=_hidden_sizes, default=(256, 256))
    train.add_argument("--torch-threads", type=int, default=1)
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    train.add_argument("--no-tensorboard", action="store_true", help="only write progress.csv")
    train.add_argument("--no-progress", action="store_true", help="print one line per epoch instead of a bar")
    train.set_defaults(handler=run_train)

    export = expert_commands.add_parser(
        "export",
        help="write a run's policy as a slim checkpoint (for safeil eval / data collect) or a portable .npz",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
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
    if args.cost_limit is not None:
        return float(args.cost_limit)
    if args.env in EXPERT_COST_LIMITS:
        return EXPERT_COST_LIMITS[args.env]
    raise ValueError(f"no default cost limit for {args.env!r}; pass --cost-limit")


def run_train(args: argparse.Namespace) -> int:
    from safeil.algos.onpolicy import train

    out: Path = args.out
    if args.resume:
        if not (out / CHECKPOINT_FILE).is_file():
            raise FileNotFoundError(f"--resume: no checkpoint in {out}")
        config = config_from_json((out / CONFIG_FILE).read_text())
    else:
        if (out / CHECKPOINT_FILE).exists():
            raise ValueError(f"{out} already holds a run; pass --resume to continue it or choose another --out")
        config = make_config(
            args.algo,
            env_id=args.env,
            cost_limit=_cost_limit(args),
            total_steps=args.steps,
            seed=args.seed,
            num_envs=args.num_envs,
            steps_per_epoch=args.steps_per_epoch,
            hidden_sizes=args.hidden_sizes,
            torch_threads=args.torch_threads,
        )
    env = make_env(config.env_id, config.num_envs)
    try:
        if args.no_progress:
            train(
                config,
                out,
                env,
                resume=args.resume,
                tensorboard=not args.no_tensorboard,
                on_epoch=lambda metrics: print(_summary(metrics, config.num_epochs), flush=True),
            )
        else:
            _train_with_progress_bar(config, out, env, args)
    finally:
        env.close()
    print(f"run directory: {out}")
    return 0


def run_export(args: argparse.Namespace) -> int:
    from safeil.algos.policy_files import export_policy, export_portable_policy

    written = export_portable_policy(args.run, args.out) if args.portable else export_policy(args.run, args.out)
    print(f"wrote {written} ({written.stat().st_size / 1024:.0f} KiB)")
    return 0


def _summary(metrics: dict[str, float], num_epochs: int) -> str:
    return (
        f"epoch {int(metrics['epoch'])}/{num_epochs}  return {metrics['episode_return']:.2f}  "
        f"cost {metrics['episode_cost']:.2f}  lambda {metrics['multiplier']:.3f}  "
        f"{metrics['steps_per_second']:.0f} steps/s"
    )


def _train_with_progress_bar(config: Any, out: Path, env: Any, args: argparse.Namespace) -> None:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from safeil.algos.onpolicy import train

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("epochs  ETA"),
        TimeRemainingColumn(),
        TextColumn("{task.fields[status]}"),
    ) as progress:
        task = progress.add_task(f"{config.algorithm} {config.env_id}", total=config.num_epochs, status="")
        if args.resume and (out / "progress.csv").exists():
            from safeil.algos.runs import load_checkpoint

            progress.update(task, completed=int(load_checkpoint(out / CHECKPOINT_FILE)["epoch"]))

        def on_epoch(metrics: dict[str, float]) -> None:
            status = (
                f"return {metrics['episode_return']:.2f} cost {metrics['episode_cost']:.2f} "
                f"lambda {metrics['multiplier']:.3f} {metrics['steps_per_second']:.0f} steps/s"
            )
            progress.update(task, completed=int(metrics["epoch"]), status=status)

        train(config, out, env, resume=args.resume, tensorboard=not args.no_tensorboard, on_epoch=on_epoch)
