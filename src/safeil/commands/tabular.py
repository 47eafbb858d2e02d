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

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from safeil.commands._arguments import HelpFormatter
from safeil.commands._config_arguments import add_config_arguments, config_from_arguments
from safeil.commands._console import output_console
from safeil.commands._registry import COMMANDS
from safeil.tabular.study import StudyConfig, count_runs, format_table, plot_study, run_study, write_record


def register(subparsers: Any) -> None:
    """Add the ``tabular`` subcommand to the ``safeil`` CLI."""
    parser = subparsers.add_parser(
        "tabular",
        help=COMMANDS["tabular"].summary,
        description=(
            "Run Algorithm 1 on a hazard gridworld with exact policy evaluation; plot the optimality gap "
            "against T and K with fitted slopes and the constraint violation of LGAIL and GAIL."
        ),
        formatter_class=HelpFormatter,
    )
    parser.add_argument(
        "--output-dir", type=Path, default=Path("runs/tabular"), help="folder for figure, table and record"
    )
    parser.add_argument("--figure", type=Path, default=None, help="figure path (default: OUTPUT_DIR/tabular_gap.png)")
    add_config_arguments(parser, StudyConfig)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run the study and write its outputs; returns the exit status."""
    config = config_from_arguments(StudyConfig, args)
    console = output_console()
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
