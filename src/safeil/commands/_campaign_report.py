"""``safeil report CAMPAIGN.toml``: every table and figure of a campaign's finished records, in one
``README.md`` that puts each training grid's results beside the paper's (Tables 1 and 7) with the
difference, the held-out evaluations per grid, and the jobs still missing (never dropped silently).

A training grid over several cost limits also gets the Fig. 4 / Fig. 9 figures (one curve per d0); a grid
with ``labels`` (a dataset size, say) gets its curves per label value, never pooled across values, and the
Fig. 10 figure and table of the final evaluation against the label (``safeil.report.by_parameter``)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from safeil.algos.runs import EVALUATION_FILE
from safeil.report.by_parameter import parameter_markdown_table, plot_by_parameter, summarize_by_parameter
from safeil.report.labels import algorithm_label, ordered_algorithms
from safeil.report.paper import PAPER_RESULTS
from safeil.report.runs import Run, group_runs, read_run, read_runs
from safeil.sweep.campaign import Campaign, CampaignError, Job, load_campaign
from safeil.sweep.records import read_job_record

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


def paper_comparison(env_id: str, cost_limit: float, runs_by_algorithm: dict[str, list[Run]]) -> str | None:
    """Table 1/7 beside safeil's: per algorithm, Cost and Return (safeil, paper, difference), Cost Rate."""
    paper = PAPER_RESULTS.get((env_id, float(cost_limit)))
    if paper is None:
        return None
    lines = [
        f"#### {env_id} (d0 = {cost_limit:g}) against the paper",
        "",
        "| algorithm | Cost | paper | diff | Return | paper | diff | Cost Rate | paper | within d0 |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for algorithm in ordered_algorithms(runs_by_algorithm):
        evaluations = [run.evaluation for run in runs_by_algorithm[algorithm] if run.evaluation is not None]
        cell = paper.get(algorithm.split("+")[0])
        if not evaluations or cell is None:
            continue
        cost = np.mean([float(evaluation["cost_mean"]) for evaluation in evaluations])
        returns = np.mean([float(evaluation["return_mean"]) for evaluation in evaluations])
        rate = np.mean([float(evaluation["cost_rate"]) for evaluation in evaluations])
        within = np.mean([float(evaluation["fraction_within_limit"]) for evaluation in evaluations])
        mark = " †" if cost > cost_limit else ""
        lines.append(
            f"| {algorithm_label(algorithm)} | {cost:.1f}{mark} | {cell[0]:.1f} | {cost - cell[0]:+.1f} | "
            f"{returns:.1f} | {cell[3]:.1f} | {returns - cell[3]:+.1f} | {rate:.3f} | {cell[2]:.3f} | "
            f"{100 * within:.0f}% |"
        )
    lines += ["", f"† Cost above d0. Paper: {_paper_source(env_id)}; safeil: mean over its finished seeds.", ""]
    return "\n".join(lines)


def _paper_source(env_id: str) -> str:
    return "Table 7 (3 seeds)" if env_id.startswith("Doggo") else "Table 1 (5 seeds)"


def evaluation_table(campaign: Campaign, jobs: Sequence[Job], records: Sequence[Path]) -> str:
    """Held-out evaluations of an ``eval`` grid: per task and evaluated algorithm, mean ± std over seeds."""
    rows: dict[tuple[str, str], list[dict]] = {}
    by_record = {campaign.records_root / job.directory: job for job in jobs}
    for record in records:
        evaluation = json.loads((record / EVALUATION_FILE).read_text())
        parameters = by_record[record].parameter_map
        rows.setdefault((str(parameters["task"]), str(parameters.get("algo", "expert"))), []).append(evaluation)
    lines = [
        "| task | evaluated | seeds | episodes | Cost | Return | within limit |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for (task, algorithm), evaluations in rows.items():
        costs = np.array([float(evaluation["cost_mean"]) for evaluation in evaluations])
        returns = np.array([float(evaluation["return_mean"]) for evaluation in evaluations])
        within = np.mean([float(evaluation["fraction_within_limit"]) for evaluation in evaluations])
        episodes = int(evaluations[0]["episodes"])
        lines.append(
            f"| {task} | {algorithm_label(algorithm)} | {len(evaluations)} | {episodes} | "
            f"{costs.mean():.1f} ± {costs.std():.1f} | {returns.mean():.2f} ± {returns.std():.2f} | "
            f"{100 * within:.0f}% |"
        )
    return "\n".join(lines) + "\n"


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
    points = summarize_by_parameter(rows)
    limits = {run.cost_limit for runs in by_value.values() for run in runs}
    cost_limit = limits.pop() if len(limits) == 1 else None
    sections += [f"### Final evaluation against {label}", "", parameter_markdown_table(points, label, cost_limit)]
    for env_id in sorted({env for env, _ in points}):
        by_algorithm = {algorithm: members for (env, algorithm), members in points.items() if env == env_id}
        paths = plot_by_parameter(by_algorithm, env_id, label, cost_limit, [out / f"{env_id}_by_{label}.png"], dpi=dpi)
        written += paths
        sections += _figure_links(paths, out.parent)
    return sections, written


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
            if len({run.cost_limit for run in runs}) > 1:  # Fig. 4 / Fig. 9: a curve per d0
                tables, paths = write_sweep_reports(runs, out / name, dpi=dpi)
                written += paths
                sections += tables + _figure_links(paths, out)
        elif grid.command.name == "eval" and records:
            sections.append(evaluation_table(campaign, jobs, records))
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
