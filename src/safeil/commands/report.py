"""``safeil report RUN_DIR...``: the paper's Fig. 2 learning curves (PNG) and a Table 1-style Markdown table.

Runs are grouped by environment and cost limit (one figure and one table each) and, within those, by
algorithm (one curve and one table column each, over seeds). Writes ``OUT/<env>_d<limit>_curves.png``
(and ``.pdf`` with ``--pdf``) and ``OUT/<env>_d<limit>_table.md``, and prints the tables and the paths.
"""

from __future__ import annotations

import argparse
import re
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from safeil.commands._arguments import HelpFormatter
from safeil.commands._arguments import finite_float as _finite
from safeil.commands._arguments import non_negative_float as _fraction
from safeil.commands._arguments import positive_int as _positive_int
from safeil.commands._registry import COMMANDS
from safeil.data.shipped import resolve_dataset
from safeil.report.curves import BANDS, Band, aggregate_group, plot_learning_curves
from safeil.report.labels import ordered_algorithms
from safeil.report.runs import ReportWarning, Run, group_runs, read_runs
from safeil.report.sweep import aggregate_sweep, group_by_cost_limit, plot_cost_limit_sweep, sweep_markdown_table
from safeil.report.tables import AlgorithmSummary, markdown_table, summarize_evaluations


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "report",
        help=COMMANDS["report"].summary,
        description=(
            "Draw Cost, Cost Rate and Return against environment steps (mean and band over seeds) per "
            "environment and cost limit, and tabulate the final evaluations (evaluation.json) per algorithm."
        ),
        formatter_class=HelpFormatter,
    )
    parser.add_argument(
        "run_dirs",
        metavar="RUN_DIR",
        type=Path,
        nargs="+",
        help="run directories (each with progress.csv and imitation.json or config.json), or one campaign "
        "file (.toml): every table and figure of its finished records, with the paper's numbers beside them, "
        "in OUT/README.md (default OUT: reports/<campaign>)",
    )
    parser.add_argument("--out", type=Path, default=Path("reports"), help="directory to write figures and tables to")
    parser.add_argument(
        "--smooth", type=_positive_int, default=1, help="trailing moving average over this many epochs (1: none)"
    )
    parser.add_argument(
        "--band",
        choices=BANDS,
        default="std",
        help="shaded band over seeds: mean +- 1 population std, or min to max",
    )
    parser.add_argument(
        "--expert-cost", type=_finite, default=None, help="experts' mean episode cost, a line on the Cost panel"
    )
    parser.add_argument(
        "--expert-return", type=_finite, default=None, help="experts' mean episode return, a line on the Return panel"
    )
    parser.add_argument(
        "--expert-data",
        type=Path,
        default=None,
        help="expert dataset (.h5) whose mean episode cost and return give the expert lines "
        "(--expert-cost/--expert-return override it; used only for figures of its environment); default: "
        "the dataset the imitation runs recorded in imitation.json, when they share one and it is on this machine",
    )
    parser.add_argument(
        "--sweep",
        action="store_true",
        help="the paper's Fig. 4 instead: per environment and algorithm, one curve per cost limit d0, and a "
        "table checking each final Cost against d0 + --tolerance",
    )
    parser.add_argument(
        "--tolerance",
        type=_fraction,
        default=0.1,
        help="with --sweep: relative slack of the Cost <= d0 (1 + tolerance) check",
    )
    parser.add_argument(
        "--only",
        metavar="GRID",
        action="append",
        default=None,
        help="with a campaign file: report only this grid (repeatable)",
    )
    parser.add_argument("--pdf", action="store_true", help="also write each figure as PDF")
    parser.add_argument("--dpi", type=_positive_int, default=150, help="resolution of the PNG figures")
    parser.set_defaults(handler=run_report)


def safe_file_name(text: str) -> str:
    """``text`` with every character other than letters, digits, ``.``, ``_`` and ``-`` replaced by ``_``."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", text)


def file_stem(env_id: str, cost_limit: float) -> str:
    """``<env>_d<limit>``: ``("PointGoal1-v0", 25.0)`` -> ``PointGoal1-v0_d25``; odd characters become ``_``."""
    return safe_file_name(f"{env_id}_d{cost_limit:g}")


def expert_levels_from_data(path: Path) -> tuple[str, float, float]:
    """``(env_id, mean episode cost, mean episode return)`` of an expert dataset."""
    from safeil.data.format import read_dataset

    dataset = read_dataset(path)
    return str(dataset.env_id), float(dataset.episode_costs().mean()), float(dataset.episode_returns().mean())


def recorded_dataset(runs: Sequence[Run]) -> Path | None:
    """The expert dataset that every imitation run among ``runs`` recorded (``data_path`` in its
    ``imitation.json``), if they share one and it exists here; else None, with a warning saying why
    when a recorded dataset was found but cannot be used. Expert (safe-RL) runs record none."""
    recorded = {run.data_path for run in runs if run.data_path is not None}
    if not recorded:
        return None
    if len(recorded) > 1:
        _warn(f"the runs recorded {len(recorded)} expert datasets; no expert lines (give --expert-data)")
        return None
    (recorded_path,) = recorded
    try:
        data_path = str(resolve_dataset(recorded_path, build=False))
    except ValueError as error:
        _warn(f"{error}; no expert lines (give --expert-data)")
        return None
    if not Path(data_path).is_file():
        _warn(f"the runs' expert dataset {data_path} is not on this machine; no expert lines (give --expert-data)")
        return None
    return Path(data_path)


def _warn(message: str) -> None:
    warnings.warn(message, ReportWarning, stacklevel=2)


def write_reports(
    runs: Sequence[Run],
    out: Path,
    smooth_window: int = 1,
    band: Band = "std",
    expert_cost: float | None = None,
    expert_return: float | None = None,
    expert_data: tuple[str, float, float] | None = None,
    pdf: bool = False,
    dpi: int = 150,
) -> tuple[list[str], list[Path]]:
    """Figures and tables for ``runs``, one of each per ``(env_id, cost_limit)``.

    Args:
        runs: the runs read.
        out: output directory.
        smooth_window: epochs of the moving average.
        band: ``"std"`` or ``"minmax"``.
        expert_cost: expert cost line for every figure (overrides ``expert_data``).
        expert_return: expert return line for every figure (overrides ``expert_data``).
        expert_data: ``(env_id, cost, return)`` of an expert dataset, for that environment's figures.
        pdf: also write PDFs.
        dpi: resolution of the PNGs.

    Returns:
        ``(tables, paths)``: the Markdown tables and the files written.
    """
    tables: list[str] = []
    written: list[Path] = []
    for (env_id, cost_limit), runs_by_algorithm in group_runs(runs).items():
        stem = file_stem(env_id, cost_limit)
        cost_line, return_line = expert_cost, expert_return
        if expert_data is not None:
            data_env, data_cost, data_return = expert_data
            if data_env == env_id:
                cost_line = data_cost if cost_line is None else cost_line
                return_line = data_return if return_line is None else return_line
            else:
                _warn(f"the expert dataset is of {data_env}, not {env_id}; no expert lines from it on {stem}")
        curves = aggregate_group(runs_by_algorithm, smooth_window)
        if curves:
            paths = [out / f"{stem}_curves.png"] + ([out / f"{stem}_curves.pdf"] if pdf else [])
            written.extend(
                plot_learning_curves(
                    curves,
                    env_id,
                    cost_limit,
                    paths,
                    band=band,
                    expert_cost=cost_line,
                    expert_return=return_line,
                    smooth_window=smooth_window,
                    dpi=dpi,
                )
            )
        else:
            _warn(f"no learning curves for {env_id} (d0 {cost_limit:g}); no figure written")
        summaries = []
        unfinished: list[Path] = []
        for algorithm in ordered_algorithms(runs_by_algorithm):
            summary = _summarize_finished(algorithm, runs_by_algorithm[algorithm], unfinished)
            if summary is not None:
                summaries.append(summary)
        table = markdown_table(env_id, cost_limit, summaries, unfinished)
        written.append(_write_table(out / f"{stem}_table.md", table))
        tables.append(table)
    return tables, written


def _summarize_finished(algorithm: str, members: Sequence[Run], unfinished: list[Path]) -> AlgorithmSummary | None:
    """The table summary of ``members``' finished runs (None if none); unfinished ones are warned about
    and appended to ``unfinished``."""
    for run in members:
        if not run.finished:
            _warn(f"{run.directory} has no evaluation.json (unfinished); excluded from the table")
            unfinished.append(run.directory)
    evaluations = [run.evaluation for run in members if run.evaluation is not None]
    return summarize_evaluations(algorithm, evaluations) if evaluations else None


def _write_table(path: Path, table: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(table)
    return path


def write_sweep_reports(
    runs: Sequence[Run],
    out: Path,
    smooth_window: int = 1,
    band: Band = "std",
    tolerance: float = 0.1,
    pdf: bool = False,
    dpi: int = 150,
) -> tuple[list[str], list[Path]]:
    """Fig. 4 figures and tables for ``runs``, one of each per ``(env_id, algorithm)``.

    Writes ``OUT/<env>_<algorithm>_sweep_curves.png`` (and ``.pdf``) and ``OUT/<env>_<algorithm>_sweep_table.md``.

    Returns:
        ``(tables, paths)``: the Markdown tables and the files written.
    """
    tables: list[str] = []
    written: list[Path] = []
    for (env_id, algorithm), runs_by_limit in group_by_cost_limit(runs).items():
        stem = safe_file_name(f"{env_id}_{algorithm}_sweep")
        curves = aggregate_sweep(runs_by_limit, smooth_window)
        if curves:
            paths = [out / f"{stem}_curves.png"] + ([out / f"{stem}_curves.pdf"] if pdf else [])
            written.extend(
                plot_cost_limit_sweep(curves, env_id, algorithm, paths, band=band, smooth_window=smooth_window, dpi=dpi)
            )
        summaries = {}
        for limit, members in runs_by_limit.items():
            summary = _summarize_finished(algorithm, members, [])
            if summary is not None:
                summaries[limit] = summary
        table = sweep_markdown_table(env_id, algorithm, summaries, tolerance)
        written.append(_write_table(out / f"{stem}_table.md", table))
        tables.append(table)
    return tables, written


def run_report(args: argparse.Namespace) -> int:
    if args.only and not (len(args.run_dirs) == 1 and args.run_dirs[0].suffix == ".toml"):
        raise ValueError(f"--only {args.only[0]}: picks grids of a campaign; give one campaign file (.toml)")
    if len(args.run_dirs) == 1 and args.run_dirs[0].suffix == ".toml":
        from safeil.commands._campaign_report import write_campaign_report

        out = args.out if args.out != Path("reports") else Path("reports") / args.run_dirs[0].stem
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ReportWarning)  # the report lists missing jobs itself
            text, written = write_campaign_report(
                args.run_dirs[0], out, args.dpi, write_reports, write_sweep_reports, only=tuple(args.only or ())
            )
        print(text)
        for path in written:
            print(f"wrote {path}")
        return 0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ReportWarning)
        try:
            runs = read_runs(args.run_dirs)
            expert_data = None
            data_path = args.expert_data
            if data_path is None and not args.sweep and (args.expert_cost is None or args.expert_return is None):
                data_path = recorded_dataset(runs)
            if data_path is not None:
                expert_data = expert_levels_from_data(data_path)
            if args.sweep:
                tables, written = write_sweep_reports(
                    runs,
                    args.out,
                    smooth_window=args.smooth,
                    band=args.band,
                    tolerance=args.tolerance,
                    pdf=args.pdf,
                    dpi=args.dpi,
                )
            else:
                tables, written = write_reports(
                    runs,
                    args.out,
                    smooth_window=args.smooth,
                    band=args.band,
                    expert_cost=args.expert_cost,
                    expert_return=args.expert_return,
                    expert_data=expert_data,
                    pdf=args.pdf,
                    dpi=args.dpi,
                )
        finally:
            for warning in caught:
                if issubclass(warning.category, ReportWarning):
                    print(f"safeil report: warning: {warning.message}", file=sys.stderr)
                else:
                    print(
                        warnings.formatwarning(warning.message, warning.category, warning.filename, warning.lineno),
                        file=sys.stderr,
                        end="",
                    )
    for table in tables:
        print(table)
    for path in written:
        print(f"wrote {path}")
    return 0
