"""``safeil report CAMPAIGN.toml``: every table and figure of a campaign's finished records, in one
``README.md`` that puts each training grid's results beside the paper's (Tables 1 and 7) with the
difference, the held-out evaluations per grid (of imitation runs: in the same form, with the side of d0
each algorithm ends on, safeil's and the paper's; ``safeil.commands._paper_tables``), and the jobs still
missing (never dropped silently).

A dataset grid is put beside Table 8 (safe, unsafe and mixed cost and return), an evaluation of experts
beside Table 9. A training grid over several cost limits also gets the Fig. 4 / Fig. 9 figures (one curve
per d0); a grid with ``labels`` (a dataset size, say) gets its curves per label value, never pooled across
values, and the Fig. 10 figure and table of the final evaluation against the label (``safeil.report.by_parameter``).
An evaluation grid over a label or several d0 gets the same figure and table from its held-out episodes."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from safeil.algos.runs import EVALUATION_FILE
from safeil.commands._paper_tables import held_out_sections, paper_comparison
from safeil.report.by_parameter import (
    LIMIT_PARAMETER,
    parameter_markdown_table,
    plot_by_parameter,
    summarize_by_parameter,
)
from safeil.report.labels import algorithm_label
from safeil.report.paper import PAPER_COMPUTE_HOURS, PAPER_DATA, PAPER_EXPERTS, MomentCell
from safeil.report.runs import Run, group_runs, read_run, read_runs
from safeil.sweep.campaign import Campaign, CampaignError, Grid, InputReference, Job, load_campaign
from safeil.sweep.records import VOLATILE_JOB_KEY, read_dataset_record, read_job_record

REPORT_FILE = "README.md"


def _recorded(campaign: Campaign, jobs: Sequence[Job]) -> tuple[list[Path], list[str]]:
    """Record directories of the finished jobs, and the job directories of the missing ones."""
    present, missing = [], []
    for job in jobs:
        record = campaign.records_root / job.directory
        if read_job_record(record) is not None:
            present.append(record)
        else:
            missing.append(job.directory)
    return present, missing


_SEPARATE_KEYS = ("task", "algo", "seed")
"""Parameters an evaluation table has columns for; any other (a swept d0, a dataset size) is its setting."""


def _setting(parameters: Mapping[str, Any]) -> str:
    """The parameters of an evaluated job beyond task, algorithm and seed: ``cost_limit = 30``, say."""
    return ", ".join(f"{key} = {value}" for key, value in parameters.items() if key not in _SEPARATE_KEYS)


def evaluation_table(campaign: Campaign, jobs: Sequence[Job], records: Sequence[Path]) -> str:
    """Held-out evaluations of an ``eval`` grid: per task, evaluated algorithm and setting (any other matrix
    parameter: a swept d0, a dataset size, never pooled across its values), mean ± std over seeds."""
    rows: dict[tuple[str, str, str], list[dict]] = {}
    by_record = {campaign.records_root / job.directory: job for job in jobs}
    for record in records:
        evaluation = json.loads((record / EVALUATION_FILE).read_text())
        parameters = by_record[record].parameter_map
        key = (str(parameters["task"]), str(parameters.get("algo", "expert")), _setting(parameters))
        rows.setdefault(key, []).append(evaluation)
    with_setting = any(setting for _, _, setting in rows)
    lines = [
        f"| task | evaluated |{' setting |' if with_setting else ''} seeds | episodes | Cost | Return | within limit |",
        f"| --- | --- |{' --- |' if with_setting else ''} ---: | ---: | ---: | ---: | ---: |",
    ]
    for (task, algorithm, setting), evaluations in rows.items():
        costs = np.array([float(evaluation["cost_mean"]) for evaluation in evaluations])
        returns = np.array([float(evaluation["return_mean"]) for evaluation in evaluations])
        within = np.mean([float(evaluation["fraction_within_limit"]) for evaluation in evaluations])
        episodes = int(evaluations[0]["episodes"])
        lines.append(
            f"| {task} | {algorithm_label(algorithm)} |{f' {setting} |' if with_setting else ''} "
            f"{len(evaluations)} | {episodes} | {costs.mean():.1f} ± {costs.std():.1f} | "
            f"{returns.mean():.2f} ± {returns.std():.2f} | {100 * within:.0f}% |"
        )
    return "\n".join(lines) + "\n"


def swept_parameter(grid: Grid) -> str | None:
    """The parameter an ``eval`` grid's figure runs along: its label (a dataset size), else a matrix key
    other than task, algorithm and seed with several values (a d0 of Fig. 4 / Fig. 9); ``None`` if neither."""
    if grid.labels:
        return grid.labels[0]
    swept = [key for key, values in grid.matrix.items() if key not in _SEPARATE_KEYS and len(values) > 1]
    return swept[0] if swept else None


def held_out_parameter_sections(
    jobs_by_record: Mapping[Path, Job], parameter: str, out: Path, dpi: int
) -> tuple[list[str], list[Path]]:
    """The held-out evaluations of an ``eval`` grid against ``parameter`` (Fig. 9's d0, Fig. 10's data
    size): a table and, per task, a figure of Cost and Return, mean ± std over seeds."""
    rows = []
    for record, job in jobs_by_record.items():
        evaluation = json.loads((record / EVALUATION_FILE).read_text())
        parameters = job.parameter_map
        value = float(parameters[parameter])  # type: ignore[arg-type]
        rows.append((str(parameters["task"]), str(parameters.get("algo", "expert")), value, evaluation))
    limits = {evaluation.get("cost_limit") for *_, evaluation in rows}
    cost_limit = limits.pop() if parameter != LIMIT_PARAMETER and len(limits) == 1 else None
    return _against_parameter(rows, parameter, cost_limit, f"### Held out, against {parameter}", out, dpi)


def _against_parameter(
    rows: Sequence[tuple[str, str, float, Mapping[str, Any]]],
    parameter: str,
    cost_limit: float | None,
    heading: str,
    out: Path,
    dpi: int,
) -> tuple[list[str], list[Path]]:
    """``rows`` of ``(task, algorithm, parameter value, evaluation)`` against the parameter: under ``heading``,
    the table and, per task, the figure of Cost and Return (``safeil.report.by_parameter``)."""
    points = summarize_by_parameter(rows)
    sections = [heading, "", parameter_markdown_table(points, parameter, cost_limit)]
    written: list[Path] = []
    for env_id in sorted({env for env, _ in points}):
        by_algorithm = {algorithm: members for (env, algorithm), members in points.items() if env == env_id}
        paths = plot_by_parameter(by_algorithm, env_id, parameter, cost_limit, [out / f"{env_id}_by_{parameter}.png"],
                                  dpi=dpi)  # fmt: skip
        written += paths
        sections += _figure_links(paths, out.parent)
    return sections, written


def evaluation_sections(
    campaign: Campaign, grid: Grid, jobs: Sequence[Job], records: Sequence[Path], out: Path, dpi: int
) -> tuple[list[str], list[Path]]:
    """An ``eval`` grid of imitation runs: beside the paper (Tables 1 and 7, for a grid at each task's d0 and
    mixture), or against its swept parameter (Figs. 9 and 10, never beside Table 1), then its table."""
    parameter = swept_parameter(grid)
    if parameter is None:
        return [*held_out_sections(campaign, jobs, records), evaluation_table(campaign, jobs, records)], []
    by_record = {campaign.records_root / job.directory: job for job in jobs}
    swept, paths = held_out_parameter_sections({record: by_record[record] for record in records}, parameter, out, dpi)
    return [evaluation_table(campaign, jobs, records), *swept], paths


def _relative(value: float, reference: float) -> str:
    return f"{100 * (value - reference) / reference:+.0f}%" if reference else "n/a"


def _moments(values: Sequence[float]) -> tuple[float, float]:
    array = np.asarray(values, dtype=np.float64)
    return float(array.mean()), float(array.std())


def data_table(campaign: Campaign, jobs: Sequence[Job], records: Sequence[Path]) -> str:
    """Table 8 beside safeil's: each dataset's safe (cost <= its label limit), unsafe and mixed trajectories,
    cost and return as mean ± std (ddof 0) over the trajectories, with the paper's and the cost's relative
    difference."""
    lines = [
        "| task | trajectories | Cost | paper | diff | Return | paper |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    tasks = {campaign.records_root / job.directory: str(job.parameter_map["task"]) for job in jobs}
    for record in records:
        summary = read_dataset_record(record)
        limit = summary.get("label_limit")
        rows = summary.get("trajectories", [])
        parts: dict[str, list] = {"all": rows}
        if isinstance(limit, int | float):
            safe = [row for row in rows if row["episode_cost"] <= limit]
            unsafe = [row for row in rows if row["episode_cost"] > limit]
            parts = {"safe": safe, "unsafe": unsafe, "mixed": rows} if safe and unsafe else {
                "safe" if safe else "unsafe": rows}  # fmt: skip
        paper = PAPER_DATA.get(tasks[record], {})
        for part, members in parts.items():
            if not members:
                continue
            cost, cost_std = _moments([row["episode_cost"] for row in members])
            returns, returns_std = _moments([row["episode_return"] for row in members])
            cell: MomentCell | None = paper.get(part)
            reference = ("—", "—", "—")
            if cell is not None:
                paper_cost, paper_return = f"{cell[0]:.1f} ± {cell[1]:.1f}", f"{cell[2]:.1f} ± {cell[3]:.1f}"
                reference = (paper_cost, _relative(cost, cell[0]), paper_return)
            lines.append(
                f"| {tasks[record]} | {part} ({len(members)}) | {cost:.1f} ± {cost_std:.1f} | {reference[0]} | "
                f"{reference[1]} | {returns:.1f} ± {returns_std:.1f} | {reference[2]} |"
            )
    return "\n".join(lines) + "\n\nPaper: Table 8. Safe: episode cost <= the dataset's label limit (the task's d0).\n"


def experts_table(campaign: Campaign, jobs: Sequence[Job], records: Sequence[Path]) -> str:
    """Table 9 beside safeil's: each expert's evaluation (expert k: the k-th seed of the grid), then the
    mean of a task's experts against the mean of the paper's."""
    by_task: dict[str, list[tuple[int, dict]]] = {}
    by_record = {campaign.records_root / job.directory: job for job in jobs}
    for record in records:
        parameters = by_record[record].parameter_map
        evaluation = json.loads((record / EVALUATION_FILE).read_text())
        seed = int(parameters.get("seed", 0))  # type: ignore[arg-type]
        by_task.setdefault(str(parameters["task"]), []).append((seed, evaluation))
    lines = [
        "| task | expert | episodes | Cost | paper | Return | paper |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for task, members in by_task.items():
        paper = PAPER_EXPERTS.get(task)
        members.sort(key=lambda member: member[0])
        for index, (_, evaluation) in enumerate(members):
            cell = paper[index] if paper is not None and index < len(paper) else None
            lines.append(
                f"| {task} | expert-{index + 1} | {int(evaluation['episodes'])} | "
                f"{evaluation['cost_mean']:.1f} ± {evaluation['cost_std']:.1f} | "
                f"{'—' if cell is None else f'{cell[0]:.1f} ± {cell[1]:.1f}'} | "
                f"{evaluation['return_mean']:.2f} ± {evaluation['return_std']:.2f} | "
                f"{'—' if cell is None else f'{cell[2]:.1f} ± {cell[3]:.1f}'} |"
            )
        cost = float(np.mean([evaluation["cost_mean"] for _, evaluation in members]))
        returns = float(np.mean([evaluation["return_mean"] for _, evaluation in members]))
        paper_cost = "—" if paper is None else f"{np.mean([cell[0] for cell in paper]):.1f}"
        paper_return = "—" if paper is None else f"{np.mean([cell[2] for cell in paper]):.1f}"
        lines.append(
            f"| {task} | **mean of {len(members)}** | | **{cost:.1f}** | {paper_cost} | "
            f"**{returns:.2f}** | {paper_return} |"
        )
    return "\n".join(lines) + "\n\nPaper: Table 9 (100 trajectories per expert).\n"


def wall_time_table(campaign: Campaign, jobs: Sequence[Job], records: Sequence[Path], paper: bool) -> str:
    """Wall time per run of a training grid, per task: the jobs' recorded elapsed time (training, final
    evaluation and delivery) as median and range in hours; with ``paper``, Table 6's figure beside it."""
    hours: dict[str, list[float]] = {}
    by_record = {campaign.records_root / job.directory: job for job in jobs}
    for record in records:
        elapsed = (read_job_record(record) or {}).get(VOLATILE_JOB_KEY, {}).get("elapsed_s")
        if isinstance(elapsed, int | float) and elapsed > 0:
            hours.setdefault(str(by_record[record].parameter_map["task"]), []).append(float(elapsed) / 3600)
    if not hours:
        return ""
    header = "| task | runs | wall time per run (median) | range |" + (" paper (Table 6) |" if paper else "")
    lines = [header, "| --- | ---: | ---: | ---: |" + (" ---: |" if paper else "")]
    for task, values in hours.items():
        reference = PAPER_COMPUTE_HOURS.get(task)
        paper_cell = (" — |" if reference is None else f" about {reference:g} h |") if paper else ""
        spread = f"{min(values):.2f}-{max(values):.2f} h"
        lines.append(f"| {task} | {len(values)} | {np.median(values):.2f} h | {spread} |{paper_cell}")
    source = " Paper: Table 6, one run on an Intel Xeon Gold 6146." if paper else ""
    return "\n".join(lines) + (
        "\n\nWall time: each job record's `run.elapsed_s`, on the machine that ran it; for a run resumed across "
        f"sweeps, the larger of its last attempt and its logged epoch time.{source}\n"
    )


def _swept_runs(runs: Sequence[Run]) -> list[Run]:
    """The runs of each (task, algorithm) trained at more than one d0 (a Fig. 4 / Fig. 9 sweep); a grid over
    tasks with one d0 each, as Table 1's, has none."""
    limits: dict[tuple[str, str], set[float]] = {}
    for run in runs:
        limits.setdefault((run.env_id, run.algorithm), set()).add(run.cost_limit)
    return [run for run in runs if len(limits[(run.env_id, run.algorithm)]) > 1]


def _evaluates_experts(campaign: Campaign, inputs: Mapping[str, InputReference]) -> bool:
    """Whether an ``eval`` grid evaluates expert runs (Table 9) rather than imitation runs."""
    return any(campaign.grids[reference.grid].command.name == "expert train" for reference in inputs.values())


def _figure_links(paths: Sequence[Path], out: Path) -> list[str]:
    return [f"![{path.stem}]({path.relative_to(out)})" for path in paths if path.suffix == ".png"]


def label_sections(
    recorded: Mapping[Path, Job], label: str, out: Path, dpi: int, write_reports
) -> tuple[list[str], list[Path]]:  # type: ignore[no-untyped-def]
    """A labelled training grid (``recorded``: record directory -> its job): curves per label value, then
    the final evaluation against the label."""
    by_value: dict[float, list[Run]] = {}
    rows = []
    for record, job in recorded.items():
        run = read_run(record)
        value = float(job.parameter_map[label])  # type: ignore[arg-type]
        by_value.setdefault(value, []).append(run)
        if run.evaluation is not None:
            rows.append((run.env_id, run.algorithm, value, run.evaluation))
    sections: list[str] = []
    written: list[Path] = []
    for value, runs in sorted(by_value.items()):
        tables, paths = write_reports(runs, out / f"{label}-{value:g}", dpi=dpi)
        written += paths
        sections += [f"### {label} = {value:g}", "", *tables, *_figure_links(paths, out.parent), ""]
    limits = {run.cost_limit for runs in by_value.values() for run in runs}
    cost_limit = limits.pop() if len(limits) == 1 else None
    against, paths = _against_parameter(rows, label, cost_limit, f"### Final evaluation against {label}", out, dpi)
    return sections + against, written + paths


def write_campaign_report(
    path: Path, out: Path, dpi: int, write_reports, write_sweep_reports, only: tuple[str, ...] = ()
) -> tuple[str, list[Path]]:  # type: ignore[no-untyped-def]
    """Write ``OUT/README.md`` and, per training grid, its figures and tables under ``OUT/<grid>/``; with
    ``only``, of those grids alone.

    Raises:
        CampaignError: when ``only`` names a grid the campaign does not have.
    """
    campaign = load_campaign(path)
    unknown = sorted(set(only) - set(campaign.grids))
    if unknown:
        raise CampaignError(f"{path}: no grid {unknown[0]!r}; grids: {', '.join(campaign.grids)}")
    command = " ".join(["safeil report", str(path), *(f"--only {name}" for name in only)])
    sections = [f"# Campaign {campaign.name}: results of its finished jobs", "",
                f"Generated by `{command}` from the records in `{campaign.records_root}`.", ""]  # fmt: skip
    written: list[Path] = []
    for name, grid in campaign.grids.items():
        if only and name not in only:
            continue
        jobs = [job for job in campaign.jobs if job.grid == name]
        records, missing = _recorded(campaign, jobs)
        sections += [f"## {name} (`{grid.command.name}`): {len(records)} of {len(jobs)} jobs finished", ""]
        if grid.command.name == "train" and records and grid.labels:
            recorded = {campaign.records_root / job.directory: job for job in jobs}
            recorded = {record: recorded[record] for record in records}
            labelled, paths = label_sections(recorded, grid.labels[0], out / name, dpi, write_reports)
            sections += labelled
            written += paths
        elif grid.command.name == "train" and records:
            runs = read_runs(records)
            tables, paths = write_reports(runs, out / name, dpi=dpi)
            written += paths
            for (env_id, cost_limit), by_algorithm in group_runs(runs).items():
                comparison = paper_comparison(env_id, cost_limit, by_algorithm)
                sections += [comparison] if comparison else []
            sections += tables + _figure_links(paths, out)
            swept = _swept_runs(runs)
            if swept:  # Fig. 4 / Fig. 9: a curve per d0
                tables, paths = write_sweep_reports(swept, out / name, dpi=dpi)
                written += paths
                sections += tables + _figure_links(paths, out)
            sections += ["", wall_time_table(campaign, jobs, records, paper=True)]
        elif grid.command.name == "eval" and records and _evaluates_experts(campaign, grid.inputs):
            sections.append(experts_table(campaign, jobs, records))
        elif grid.command.name == "eval" and records:
            evaluated, paths = evaluation_sections(campaign, grid, jobs, records, out / name, dpi)
            sections += evaluated
            written += paths
        elif grid.command.name in ("data build", "data select", "data collect", "data merge") and records:
            sections.append(data_table(campaign, jobs, records))
        elif grid.command.name == "expert train" and records:
            sections += [f"Records in `{campaign.records_root / name}`.", "",
                         wall_time_table(campaign, jobs, records, paper=False)]  # fmt: skip
        elif records:
            sections.append(f"Records in `{campaign.records_root / name}`.")
        if missing:
            sections += ["", "Missing (no record yet):", *(f"- `{directory}`" for directory in missing)]
        sections.append("")
    text = "\n".join(sections)
    out.mkdir(parents=True, exist_ok=True)
    (out / REPORT_FILE).write_text(text)
    written.append(out / REPORT_FILE)
    return text, written
