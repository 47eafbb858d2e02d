"""The paper's Fig. 4: one algorithm on one environment at several cost limits d0.

Fig. 4 trains LGAIL on 15 unsafe-only expert trajectories with d0 from 10 to 70 and shows that each run's
Cost settles at its own d0. Here runs are grouped by ``(env_id, algorithm)`` and, within a group, by d0:
one figure per group with a curve per d0 (each d0 also drawn as a dashed line of its curve's colour), and a
Markdown table with a row per d0 that checks the final Cost against ``d0 * (1 + tolerance)``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

from safeil.report.curves import (
    BAND_DESCRIPTIONS,
    BANDS,
    METRICS,
    PAPER_STYLE,
    AggregatedCurve,
    Band,
    aggregate_metric,
    draw_panels,
    max_seeds,
    save_figure,
    seeds_label,
)
from safeil.report.labels import COLORS, algorithm_label
from safeil.report.runs import ReportWarning, Run
from safeil.report.tables import AlgorithmSummary

SweepKey = tuple[str, str]
"""``(env_id, algorithm)``: one sweep figure and one sweep table each."""


def group_by_cost_limit(runs: Sequence[Run]) -> dict[SweepKey, dict[float, list[Run]]]:
    """Group runs by ``(env_id, algorithm)``, then by cost limit (ascending); seeds in ascending order."""
    groups: dict[SweepKey, dict[float, list[Run]]] = {}
    for run in runs:
        groups.setdefault((run.env_id, run.algorithm), {}).setdefault(run.cost_limit, []).append(run)
    return {
        key: {
            limit: sorted(groups[key][limit], key=lambda run: (run.seed, str(run.directory)))
            for limit in sorted(groups[key])
        }
        for key in sorted(groups)
    }


def aggregate_sweep(
    runs_by_limit: Mapping[float, Sequence[Run]], smooth_window: int = 1
) -> dict[str, dict[float, AggregatedCurve]]:
    """``{column: {cost_limit: curve over seeds}}`` for each metric of Fig. 2; absent columns are left out."""
    curves: dict[str, dict[float, AggregatedCurve]] = {}
    for metric in METRICS:
        by_limit = {}
        for limit, members in runs_by_limit.items():
            curve = aggregate_metric(members, metric.column, smooth_window)
            if curve is not None:
                by_limit[limit] = curve
        if by_limit:
            curves[metric.column] = by_limit
        else:
            warnings.warn(f"no run has column {metric.column!r}; panel skipped", ReportWarning, stacklevel=2)
    return curves


def plot_cost_limit_sweep(
    curves: Mapping[str, Mapping[float, AggregatedCurve]],
    env_id: str,
    algorithm: str,
    paths: Sequence[Path],
    band: Band = "std",
    smooth_window: int = 1,
    dpi: int = 150,
) -> list[Path]:
    """Draw Cost, Cost Rate and Return against environment steps with one curve per d0, and save them.

    Args:
        curves: ``{column: {cost_limit: curve}}`` as :func:`aggregate_sweep` returns.
        env_id: the environment, for the title.
        algorithm: the algorithm, for the legend (the paper's "LGAIL_CL{d0}").
        paths: files to write; the format follows the suffix.
        band: what the shaded band over seeds shows.
        smooth_window: the moving-average window (noted in the title).
        dpi: resolution of raster formats.

    Returns:
        The paths written.
    """
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if band not in BANDS:
        raise ValueError(f"band must be one of {', '.join(BANDS)}, got {band!r}")
    metrics = [metric for metric in METRICS if curves.get(metric.column)]
    if not metrics:
        raise ValueError(f"no curves to draw for {algorithm} on {env_id}")
    limits = sorted({limit for metric in metrics for limit in curves[metric.column]})
    colors = {limit: COLORS[index % len(COLORS)] for index, limit in enumerate(limits)}
    with matplotlib.rc_context(PAPER_STYLE):  # type: ignore[arg-type]
        figure = Figure(figsize=(5.0 * len(metrics), 4.4), layout="constrained")
        FigureCanvasAgg(figure)
        axes = figure.subplots(1, len(metrics), squeeze=False)[0]
        ordered = {metric.column: dict(sorted(curves[metric.column].items())) for metric in metrics}
        draw_panels(axes, metrics, ordered, colors, band)
        for axis, metric in zip(axes, metrics, strict=True):
            if metric.column == "episode_cost":
                for limit in ordered[metric.column]:
                    axis.axhline(limit, color=colors[limit], linestyle="--", linewidth=1.2)
        handles: list[Line2D | Patch] = [
            Line2D(
                [],
                [],
                color=colors[limit],
                linewidth=1.8,
                label=f"{algorithm_label(algorithm)} d0 = {limit:g} ({seeds_label(max_seeds(ordered, limit))})",
            )
            for limit in limits
        ]
        handles.append(Patch(facecolor="gray", alpha=0.3, label=BAND_DESCRIPTIONS[band]))
        handles.append(Line2D([], [], color="black", linestyle="--", label="each run's d0 (Cost panel)"))
        figure.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 3), frameon=False)
        smoothing = f", moving average over {smooth_window} epochs" if smooth_window > 1 else ""
        figure.suptitle(f"{algorithm_label(algorithm)} on {env_id} at several cost limits{smoothing}")
        return save_figure(figure, paths, dpi)


def sweep_markdown_table(
    env_id: str, algorithm: str, summaries: Mapping[float, AlgorithmSummary], tolerance: float = 0.1
) -> str:
    """A row per d0: final Cost (mean ± std across seeds), whether it is <= d0 * (1 + tolerance), Return,
    Cost Rate, the fraction of evaluation episodes within d0, and the number of seeds.

    Args:
        env_id: the environment.
        algorithm: the algorithm.
        summaries: ``{cost_limit: summary of its finished seeds}``.
        tolerance: relative slack of the check (issue 4: Cost <= d0 + 10%).

    Returns:
        Markdown text ending in a newline.
    """
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    lines = [f"### {algorithm_label(algorithm)} on {env_id} at several cost limits", ""]
    if not summaries:
        return "\n".join([*lines, "No finished runs (no evaluation.json)."]) + "\n"
    lines.append(f"| d0 | Cost | Cost <= d0 + {100 * tolerance:g}% | Return | Cost Rate | within d0 | seeds |")
    lines.append("| ---: | ---: | :---: | ---: | ---: | ---: | ---: |")
    for limit in sorted(summaries):
        summary = summaries[limit]
        bound = limit * (1.0 + tolerance)
        lines.append(
            f"| {limit:g} | {summary.cost_mean:.1f} ± {summary.cost_std_across_seeds:.1f} | "
            f"{'yes' if summary.cost_mean <= bound else 'no'} (<= {bound:.4g}) | "
            f"{summary.return_mean:.1f} ± {summary.return_std_across_seeds:.1f} | {summary.cost_rate:.3f} | "
            f"{100 * summary.within_limit:.1f}% | {summary.seeds} |"
        )
    lines.extend(
        [
            "",
            "- Cost and Return: mean over seeds of each seed's mean over its evaluation episodes, "
            "± the population std across seeds (0 for one seed).",
            "- Cost Rate: total training cost / total training steps. within d0: fraction of evaluation "
            "episodes with cost <= d0.",
        ]
    )
    return "\n".join(lines) + "\n"
