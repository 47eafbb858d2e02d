"""``safeil tabular``: the exact tabular check of Theorem 1 (convergence) and Remark 1 (safety).

Runs ``safeil.tabular.study`` on the hazard gridworld and writes the figure, the Markdown table and a JSON
record (the resolved config and every number) to ``--output-dir``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from safeil.tabular.study import StudyConfig, count_runs, format_table, plot_study, run_study, write_record


def register(subparsers: Any) -> None:
    """Add the ``tabular`` subcommand to the ``safeil`` CLI."""
    parser = subparsers.add_parser(
        "tabular",
        help="verify Theorem 1 and Remark 1 numerically with exact tabular LGAIL",
        description=(
            "Run Algorithm 1 on a hazard gridworld with exact policy evaluation; plot the optimality gap "
            "against T and K with fitted slopes and the constraint violation of LGAIL and GAIL."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    defaults = StudyConfig()
    parser.add_argument(
        "--output-dir", type=Path, default=Path("runs/tabular"), help="folder for figure, table and record"
    )
    parser.add_argument("--figure", type=Path, default=None, help="figure path (default: OUTPUT_DIR/tabular_gap.png)")
    parser.add_argument(
        "--horizons",
        type=int,
        nargs="+",
        default=list(defaults.horizons),
        help="values of T for the gap-vs-T experiment",
    )
    parser.add_argument(
        "--inner-steps",
        type=int,
        nargs="+",
        default=list(defaults.inner_steps),
        help="values of K for the gap-vs-K experiment",
    )
    parser.add_argument(
        "--inner-steps-for-horizons",
        type=int,
        default=defaults.inner_steps_for_horizons,
        help="K used in the gap-vs-T experiment",
    )
    parser.add_argument(
        "--horizon-for-inner-steps",
        type=int,
        default=defaults.horizon_for_inner_steps,
        help="T used in the gap-vs-K experiment",
    )
    parser.add_argument(
        "--safety-horizon",
        type=int,
        default=defaults.safety_horizon,
        help="T of the LGAIL and GAIL runs whose J_C is plotted",
    )
    parser.add_argument(
        "--samples-per-step",
        type=int,
        default=defaults.samples_per_step,
        help="expert and policy pairs per Adam step in sampled mode",
    )
    parser.add_argument("--num-seeds", type=int, default=defaults.num_seeds, help="seeds averaged in sampled mode")
    parser.add_argument("--cost-limit", type=float, default=defaults.cost_limit, help="prescribed cost limit d0")
    parser.add_argument("--discount", type=float, default=defaults.discount, help="discount gamma")
    parser.add_argument(
        "--alpha-weight", type=float, default=defaults.alpha_weight, help="regulariser curvature in alpha"
    )
    parser.add_argument(
        "--lambda-weight", type=float, default=defaults.lambda_weight, help="regulariser curvature in lambda"
    )
    parser.add_argument("--lambda-max", type=float, default=defaults.lambda_max, help="upper bound of lambda")
    parser.add_argument("--alpha-bound", type=float, default=defaults.alpha_bound, help="box bound of alpha")
    parser.add_argument("--adam-step", type=float, default=defaults.adam_step, help="Adam b in b_k = b/sqrt(K)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run the study and write its outputs; returns the exit status."""
    config = replace(
        StudyConfig(),
        horizons=tuple(args.horizons),
        inner_steps=tuple(args.inner_steps),
        inner_steps_for_horizons=args.inner_steps_for_horizons,
        horizon_for_inner_steps=args.horizon_for_inner_steps,
        safety_horizon=args.safety_horizon,
        samples_per_step=args.samples_per_step,
        num_seeds=args.num_seeds,
        cost_limit=args.cost_limit,
        discount=args.discount,
        alpha_weight=args.alpha_weight,
        lambda_weight=args.lambda_weight,
        lambda_max=args.lambda_max,
        alpha_bound=args.alpha_bound,
        adam_step=args.adam_step,
    )
    console = Console()
    console.print("study config: " + ", ".join(f"{item.name}={getattr(config, item.name)}" for item in fields(config)))
    start = time.perf_counter()
    with Progress(
        TextColumn("[bold]tabular study"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.description}"),
        console=console,
    ) as progress:
        task = progress.add_task("solving g(theta*)", total=count_runs(config))
        result = run_study(
            config, on_run_done=lambda description: progress.update(task, advance=1, description=description)
        )
    result = replace(result, wall_seconds=time.perf_counter() - start)
    output_dir: Path = args.output_dir
    figure_path: Path = args.figure or output_dir / "tabular_gap.png"
    plot_study(result, figure_path)
    table = format_table(result) + f"\n\nwall time: {result.wall_seconds:.1f} s\n"
    output_dir.mkdir(parents=True, exist_ok=True)
    (output_dir / "tabular_table.md").write_text(table)
    write_record(result, output_dir / "tabular_record.json")
    console.print(table)
    console.print(f"wrote {figure_path}, {output_dir / 'tabular_table.md'}, {output_dir / 'tabular_record.json'}")
    return 0
