"""``safeil sweep``: run a campaign (a TOML file of named grids of safeil commands) on Ray.

It lists every job of the campaign as done, running, partial or to do, then runs the jobs that are not
done, as many side by side as there are workers: a local Ray with ``--jobs`` one-core workers, started
and stopped by the command, or the cluster at ``--address``. Finished jobs are skipped, partial ones
resumed from their checkpoint; a failed job is retried once, then reported with the end of its log.
With ``--budget``, no job starts whose expected duration (from the measured speed of earlier jobs of its
task) no longer fits, and running jobs checkpoint and stop when it runs out. Ctrl-C or SIGTERM stops the
same way.
See docs/sweep.md for the campaign format.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from safeil.commands._arguments import HelpFormatter
from safeil.commands._arguments import positive_int as _positive_int
from safeil.commands._registry import COMMANDS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sweep",
        help=COMMANDS["sweep"].summary,
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    parser.add_argument("campaign", type=Path, help="campaign TOML file (e.g. benchmarks/campaigns/paper.toml)")
    parser.add_argument(
        "--only", action="append", default=None, metavar="GRID",
        help="run only this grid and the jobs it needs (repeatable)",
    )  # fmt: skip
    parser.add_argument(
        "--where", action="append", default=None, metavar="KEY=VALUE[,VALUE]",
        help="run only the jobs whose parameter KEY takes one of these values, and the jobs they need "
        "(repeatable; e.g. --where seed=2 --where task=PointGoal1-v0,CarGoal1-v0)",
    )  # fmt: skip
    parser.add_argument("--jobs", type=_positive_int, default=None, help="local workers (default: one per core)")
    parser.add_argument("--budget", default=None, help="wall-time budget, e.g. 90s, 150m or 2.5h (default: none)")
    parser.add_argument("--address", default=None, help="a Ray cluster to run on, e.g. ray://HOST:10001 or HOST:6379")
    parser.add_argument("--dry-run", action="store_true", help="list the jobs and their state, run nothing")
    parser.add_argument("--no-progress", action="store_true", help="one line per job event instead of a live display")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from safeil.commands._console import output_console
    from safeil.sweep.campaign import load_campaign, parse_where
    from safeil.sweep.durations import parse_budget
    from safeil.sweep.jobs import Roots
    from safeil.sweep.plan import plan_jobs, print_plan
    from safeil.sweep.runner import SweepOptions, import_ray, print_result, run_sweep

    if args.jobs is not None and args.address is not None:
        raise ValueError("--jobs sets the workers of a local Ray; a cluster given by --address has its own")
    budget = None if args.budget is None else parse_budget(args.budget)
    campaign = load_campaign(args.campaign)
    where = parse_where(args.where or [])
    jobs = campaign.only(tuple(args.only or ()), where) if args.only or where else campaign.jobs
    carry = None if campaign.carry_root is None else campaign.carry_root.resolve()
    roots = Roots(campaign.runs_root.resolve(), campaign.records_root.resolve(), carry)
    console = output_console(highlight=False)
    planned = plan_jobs(jobs, roots, campaign.jobs)
    print_plan(planned, console, every_job=args.dry_run)
    if args.dry_run:
        return 0
    import_ray()
    options = SweepOptions(
        workers=args.jobs, address=args.address, budget_s=budget, live=not args.no_progress and sys.stdout.isatty()
    )
    result = run_sweep(planned, campaign.jobs, roots, options, console)
    print_result(result, console)
    return 1 if result.failed else 0
