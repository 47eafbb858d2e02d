"""The paper's Fig. 10: final Cost and Return against a grid parameter, such as the number of safe trajectories.

Fig. 10 trains GAIL on datasets of 10 to 1000 safe trajectories per expert and shows that more safe data does
not bring its cost under d0. Here each finished run contributes an evaluation (``evaluation.json``: its own
final one, or a held-out one of a campaign's ``eval`` grid); runs are grouped by task and algorithm, and within
a group by the parameter's value. The parameter may be d0 itself (Figs. 4 and 9), each point then judged by its
own. Each point is the mean over seeds, its bar the standard deviation over seeds (population, ddof = 0).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from safeil.report.curves import PAPER_STYLE, save_figure
from safeil.report.labels import algorithm_colors, algorithm_label, ordered_algorithms


@dataclass(frozen=True)
class ParameterPoint:
    """The final evaluations of one algorithm at one value of the parameter, over seeds."""

    value: float
    seeds: int
    cost_mean: float
    cost_std: float
    return_mean: float
    return_std: float
    within_limit: float


ParameterKey = tuple[str, str]
"""``(env_id, algorithm)``: one line of the figure and one block of the table."""


def summarize_by_parameter(
    evaluations: Sequence[tuple[str, str, float, Mapping[str, float]]],
) -> dict[ParameterKey, list[ParameterPoint]]:
    """Mean and std over seeds of ``(env_id, algorithm, parameter value, evaluation)`` rows, by value."""
    grouped: dict[ParameterKey, dict[float, list[Mapping[str, float]]]] = {}
    for env_id, algorithm, value, evaluation in evaluations:
        grouped.setdefault((env_id, algorithm), {}).setdefault(float(value), []).append(evaluation)
    points: dict[ParameterKey, list[ParameterPoint]] = {}
    for key, by_value in grouped.items():
        points[key] = []
        for value in sorted(by_value):
            members = by_value[value]
            costs = np.array([float(member["cost_mean"]) for member in members])
            returns = np.array([float(member["return_mean"]) for member in members])
            within = np.array([float(member["fraction_within_limit"]) for member in members])
            points[key].append(
                ParameterPoint(
                    value, len(members), costs.mean(), costs.std(), returns.mean(), returns.std(), within.mean()
                )
            )
    return points


LIMIT_PARAMETER = "cost_limit"
"""A grid swept over d0 itself (Figs. 4 and 9): each point is judged against its own value."""


def parameter_markdown_table(
    points: Mapping[ParameterKey, Sequence[ParameterPoint]], parameter: str, cost_limit: float | None
) -> str:
    """One row per task, algorithm and parameter value; † marks a mean Cost above ``cost_limit``, or, when
    the parameter is d0 itself, above the row's own d0."""
    lines = [
        f"| task | algorithm | {parameter} | seeds | Cost | Return | within d0 |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for (env_id, algorithm), members in sorted(points.items()):
        for point in members:
            limit = point.value if parameter == LIMIT_PARAMETER else cost_limit
            mark = " †" if limit is not None and point.cost_mean > limit else ""
            lines.append(
                f"| {env_id} | {algorithm_label(algorithm)} | {point.value:g} | {point.seeds} | "
                f"{point.cost_mean:.1f} ± {point.cost_std:.1f}{mark} | {point.return_mean:.2f} ± "
                f"{point.return_std:.2f} | {100 * point.within_limit:.0f}% |"
            )
    if parameter == LIMIT_PARAMETER:
        lines += ["", "† mean Cost above the row's own d0. Mean ± std over seeds of each seed's evaluation."]
    elif cost_limit is not None:
        lines += ["", f"† mean Cost above d0 = {cost_limit:g}. Mean ± std over seeds of each seed's evaluation."]
    return "\n".join(lines) + "\n"


def plot_by_parameter(
    points: Mapping[str, Sequence[ParameterPoint]],
    env_id: str,
    parameter: str,
    cost_limit: float | None,
    paths: Sequence[Path],
    dpi: int = 150,
) -> list[Path]:
    """Cost and Return against the parameter (log scale when it spans a factor of 10), a line per algorithm;
    the Cost panel draws ``cost_limit`` when given, and the line Cost = d0 when the parameter is d0 itself."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    algorithms = ordered_algorithms(points)
    if not algorithms:
        raise ValueError(f"no points to draw for {env_id}")
    colors = algorithm_colors(algorithms)
    values = [point.value for members in points.values() for point in members]
    with matplotlib.rc_context(PAPER_STYLE):  # type: ignore[arg-type]
        figure = Figure(figsize=(10.0, 4.4), layout="constrained")
        FigureCanvasAgg(figure)
        cost_axis, return_axis = figure.subplots(1, 2)
        for algorithm in algorithms:
            members = points[algorithm]
            x = [point.value for point in members]
            label = f"{algorithm_label(algorithm)} ({max(point.seeds for point in members)} seeds)"
            cost_axis.errorbar(x, [p.cost_mean for p in members], [p.cost_std for p in members],
                               color=colors[algorithm], marker="o", capsize=3, label=label)  # fmt: skip
            return_axis.errorbar(x, [p.return_mean for p in members], [p.return_std for p in members],
                                 color=colors[algorithm], marker="o", capsize=3)  # fmt: skip
        if cost_limit is not None:
            cost_axis.axhline(cost_limit, color="black", linestyle="--", linewidth=1.2, label=f"d0 = {cost_limit:g}")
        if parameter == LIMIT_PARAMETER:  # Figs. 4 and 9: each point's own limit, Cost = d0
            span = [min(values), max(values)]
            cost_axis.plot(span, span, color="black", linestyle="--", linewidth=1.2, label="Cost = d0")
        for axis, title in ((cost_axis, "Cost"), (return_axis, "Return")):
            axis.set_title(title)
            axis.set_xlabel(parameter.replace("_", " "))
            axis.set_ylabel(f"final episode {title.lower()}")
            if min(values) > 0 and max(values) >= 10 * min(values):
                axis.set_xscale("log")
        figure.legend(loc="outside lower center", ncol=min(len(algorithms) + 1, 4), frameon=False)
        figure.suptitle(f"{env_id}: final evaluation against {parameter.replace('_', ' ')} (mean ± std over seeds)")
        return save_figure(figure, paths, dpi)
