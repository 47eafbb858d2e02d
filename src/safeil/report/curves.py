"""Learning curves of the paper's Fig. 2: Cost, Cost Rate and Return against environment steps.

Seeds of one algorithm are aligned on ``env_steps``, optionally smoothed, and summarised by their mean and
a band over seeds (±1 population std, or min to max). Figures are drawn with matplotlib's Agg canvas
directly (no pyplot, no global backend switch).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from safeil.report.labels import algorithm_colors, algorithm_label, ordered_algorithms
from safeil.report.runs import ReportWarning, Run

STEPS_COLUMN = "env_steps"

Band = Literal["std", "minmax"]
BANDS: tuple[Band, ...] = ("std", "minmax")
BAND_DESCRIPTIONS: dict[str, str] = {
    "std": "shaded: mean ± 1 std over seeds (population std, ddof=0)",
    "minmax": "shaded: min to max over seeds",
}


@dataclass(frozen=True)
class Metric:
    """One panel of the figure: a ``progress.csv`` column, its title and its axis label."""

    column: str
    title: str
    axis_label: str


METRICS = (
    Metric("episode_cost", "Cost", "episode cost"),
    Metric("cost_rate", "Cost Rate", "cost per environment step"),
    Metric("episode_return", "Return", "episode return"),
)
"""The three panels of Fig. 2, left to right."""


@dataclass(frozen=True)
class AggregatedCurve:
    """One algorithm's curve of one metric over seeds.

    Attributes:
        algorithm: the algorithm.
        column: the ``progress.csv`` column.
        seeds: the seeds that make the curve, ascending.
        steps: ``[T]`` environment steps of the common grid.
        values: ``[S, T]`` each seed's (smoothed) values on the grid, rows in the order of ``seeds``.
        mean: ``[T]`` mean over seeds.
        std: ``[T]`` population std over seeds (ddof=0).
        minimum: ``[T]`` minimum over seeds.
        maximum: ``[T]`` maximum over seeds.
    """

    algorithm: str
    column: str
    seeds: tuple[int, ...]
    steps: np.ndarray
    values: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    minimum: np.ndarray
    maximum: np.ndarray

    @property
    def num_seeds(self) -> int:
        return len(self.seeds)

    def band(self, band: Band) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)``, each ``[T]``: mean ± std for ``"std"``, min and max for ``"minmax"``."""
        if band == "std":
            return self.mean - self.std, self.mean + self.std
        if band == "minmax":
            return self.minimum, self.maximum
        raise ValueError(f"band must be one of {', '.join(BANDS)}, got {band!r}")


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average over epochs; the first ``window - 1`` points average what exists so far.

    ``result[i] = mean(values[max(0, i - window + 1) : i + 1])``, so the curve keeps its length and its
    first point, and never looks ahead.

    Args:
        values: ``[T]`` per-epoch values.
        window: number of epochs averaged, >= 1 (1 returns a copy).

    Returns:
        ``[T]`` float64 smoothed values.
    """
    if isinstance(window, bool) or not isinstance(window, int | np.integer) or window < 1:
        raise ValueError(f"window must be a whole number >= 1, got {window!r}")
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1:
        raise ValueError(f"values must be one-dimensional [T], got shape {values.shape}")
    sums = np.concatenate(([0.0], np.cumsum(values)))
    ends = np.arange(1, values.size + 1)
    starts = np.maximum(ends - int(window), 0)
    return (sums[ends] - sums[starts]) / (ends - starts)


def align_seeds(steps: Sequence[np.ndarray], values: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Put seeds on one grid of environment steps.

    The grid is the union of the seeds' ``env_steps`` within the range every seed covers; each seed is
    linearly interpolated onto it. When the seeds share their steps (equal epoch sizes, as in one group)
    the grid is those steps and no value changes; a seed that ran longer is cut to the common range.

    Args:
        steps: per seed, ``[T_s]`` environment steps.
        values: per seed, ``[T_s]`` values at those steps.

    Returns:
        ``(grid [T], aligned [S, T])``.

    Raises:
        ValueError: no seeds, mismatched lengths, or seeds whose step ranges do not overlap.
    """
    if len(steps) == 0 or len(steps) != len(values):
        raise ValueError(
            f"need one values array per steps array and at least one seed, got {len(steps)} and {len(values)}"
        )
    ordered: list[tuple[np.ndarray, np.ndarray]] = []
    for index, (seed_steps, seed_values) in enumerate(zip(steps, values, strict=True)):
        seed_steps = np.asarray(seed_steps, dtype=np.float64)
        seed_values = np.asarray(seed_values, dtype=np.float64)
        if seed_steps.shape != seed_values.shape or seed_steps.ndim != 1 or seed_steps.size == 0:
            raise ValueError(
                f"seed {index}: steps and values must be non-empty [T] arrays of one length, "
                f"got shapes {seed_steps.shape} and {seed_values.shape}"
            )
        order = np.argsort(seed_steps, kind="stable")
        ordered.append((seed_steps[order], seed_values[order]))
    low = max(seed_steps[0] for seed_steps, _ in ordered)
    high = min(seed_steps[-1] for seed_steps, _ in ordered)
    if low > high:
        ranges = ", ".join(f"[{seed_steps[0]:g}, {seed_steps[-1]:g}]" for seed_steps, _ in ordered)
        raise ValueError(f"the seeds' environment-step ranges do not overlap: {ranges}")
    grid = np.unique(np.concatenate([seed_steps for seed_steps, _ in ordered]))
    grid = grid[(grid >= low) & (grid <= high)]
    aligned = np.stack([np.interp(grid, seed_steps, seed_values) for seed_steps, seed_values in ordered])
    return grid, aligned


def aggregate_metric(runs: Sequence[Run], column: str, smooth_window: int = 1) -> AggregatedCurve | None:
    """Mean and band over the seeds of one algorithm for one ``progress.csv`` column.

    Each seed is smoothed over epochs first (:func:`moving_average`), then aligned (:func:`align_seeds`).
    Rows whose ``env_steps`` or value is empty are dropped. Runs lacking the column or rows are left out with
    a :class:`ReportWarning`, and so is a change of grid (different epoch sizes or lengths).

    Args:
        runs: the seeds of one algorithm (one ``(env_id, algorithm, cost_limit)`` group).
        column: e.g. ``episode_cost``.
        smooth_window: epochs of the moving average (1: none).

    Returns:
        The curve, or None when no run has the column.
    """
    if not runs:
        raise ValueError("aggregate_metric needs at least one run")
    algorithms = sorted({run.algorithm for run in runs})
    if len(algorithms) != 1:
        raise ValueError(f"aggregate_metric takes runs of one algorithm, got {algorithms}")
    seeds: list[int] = []
    steps: list[np.ndarray] = []
    values: list[np.ndarray] = []
    for run in runs:
        if column not in run.progress or STEPS_COLUMN not in run.progress:
            missing = column if column not in run.progress else STEPS_COLUMN
            warnings.warn(f"{run.directory}/progress.csv has no column {missing!r}", ReportWarning, stacklevel=2)
            continue
        keep = np.isfinite(run.progress[STEPS_COLUMN]) & np.isfinite(run.progress[column])
        if not keep.any():
            warnings.warn(f"{run.directory}/progress.csv has no rows of {column!r}", ReportWarning, stacklevel=2)
            continue
        seeds.append(run.seed)
        steps.append(run.progress[STEPS_COLUMN][keep])
        values.append(moving_average(run.progress[column][keep], smooth_window))
    if not seeds:
        return None
    grid, aligned = align_seeds(steps, values)
    if any(seed_steps.shape != grid.shape or not np.array_equal(seed_steps, grid) for seed_steps in steps):
        warnings.warn(
            f"{algorithms[0]} {column}: seeds {seeds} differ in environment steps "
            f"(lengths {[seed_steps.size for seed_steps in steps]}); interpolated onto "
            f"{grid.size} common steps up to {grid[-1]:g}",
            ReportWarning,
            stacklevel=2,
        )
    order = np.argsort(seeds, kind="stable")
    aligned = aligned[order]
    return AggregatedCurve(
        algorithm=algorithms[0],
        column=column,
        seeds=tuple(int(seeds[index]) for index in order),
        steps=grid,
        values=aligned,
        mean=aligned.mean(axis=0),
        std=aligned.std(axis=0),
        minimum=aligned.min(axis=0),
        maximum=aligned.max(axis=0),
    )


def aggregate_group(
    runs_by_algorithm: Mapping[str, Sequence[Run]], smooth_window: int = 1
) -> dict[str, dict[str, AggregatedCurve]]:
    """:func:`aggregate_metric` for each metric of :data:`METRICS` and each algorithm.

    Returns:
        ``{column: {algorithm: curve}}``; a column no run has is absent, with a :class:`ReportWarning`.
    """
    curves: dict[str, dict[str, AggregatedCurve]] = {}
    for metric in METRICS:
        by_algorithm: dict[str, AggregatedCurve] = {}
        for algorithm in ordered_algorithms(runs_by_algorithm):
            curve = aggregate_metric(runs_by_algorithm[algorithm], metric.column, smooth_window)
            if curve is not None:
                by_algorithm[algorithm] = curve
        if by_algorithm:
            curves[metric.column] = by_algorithm
        else:
            warnings.warn(
                f"no run has column {metric.column!r}; the {metric.title} panel is skipped", ReportWarning, stacklevel=2
            )
    return curves


PAPER_STYLE: dict[str, Any] = {
    "font.size": 12,
    "axes.titlesize": 14,
    "axes.labelsize": 12,
    "legend.fontsize": 11,
    "xtick.labelsize": 11,
    "ytick.labelsize": 11,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
}
"""matplotlib rc settings of the figures: fonts readable at the width of a column."""


def seeds_label(count: int) -> str:
    """``"1 seed"``, ``"3 seeds"``: the legend's note of how many seeds make a curve."""
    return f"{count} seed{'' if count == 1 else 's'}"


def max_seeds(curves: Mapping[str, Mapping[Any, AggregatedCurve]], key: Any) -> int:
    """The most seeds any panel's curve of ``key`` has (a seed may lack a column)."""
    return max(by_key[key].num_seeds for by_key in curves.values() if key in by_key)


def draw_panels(
    axes: Sequence[Any],
    metrics: Sequence[Metric],
    curves: Mapping[str, Mapping[Any, AggregatedCurve]],
    colors: Mapping[Any, str],
    band: Band,
) -> None:
    """On each metric's axis: every curve's band, then every curve's mean, in the order of ``curves``;
    then the panel's title and labels. ``curves[column]`` maps a key (an algorithm, a cost limit) to
    its curve, ``colors`` the same keys to colours."""
    for axis, metric in zip(axes, metrics, strict=True):
        drawn = curves[metric.column]
        # Every band before any mean line, so no band hides another curve's mean.
        for key, curve in drawn.items():
            lower, upper = curve.band(band)
            axis.fill_between(curve.steps, lower, upper, color=colors[key], alpha=0.2, linewidth=0)
        for key, curve in drawn.items():
            axis.plot(curve.steps, curve.mean, color=colors[key], linewidth=1.8)
        axis.set_title(metric.title)
        axis.set_xlabel("environment steps")
        axis.set_ylabel(metric.axis_label)
        axis.ticklabel_format(axis="x", style="sci", scilimits=(0, 0), useMathText=True)


def save_figure(figure: Any, paths: Sequence[Path], dpi: int) -> list[Path]:
    """Write ``figure`` to each path (the format follows the suffix), creating folders; the paths."""
    written = []
    for path in paths:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=dpi, bbox_inches="tight")  # legends wider than the panels stay whole
        written.append(path)
    return written


def plot_learning_curves(
    curves: Mapping[str, Mapping[str, AggregatedCurve]],
    env_id: str,
    cost_limit: float,
    paths: Sequence[Path],
    band: Band = "std",
    expert_cost: float | None = None,
    expert_return: float | None = None,
    smooth_window: int = 1,
    dpi: int = 150,
) -> list[Path]:
    """Draw Fig. 2's panels side by side (Cost, Cost Rate, Return against environment steps) and save them.

    Args:
        curves: ``{column: {algorithm: curve}}`` as :func:`aggregate_group` returns; panels whose column is
            absent are not drawn.
        env_id: the environment, for the title.
        cost_limit: d0, drawn as a dashed line on the Cost panel.
        paths: files to write; the format follows the suffix (``.png``, ``.pdf``).
        band: what the shaded band shows, ``"std"`` or ``"minmax"`` (named in the legend).
        expert_cost: the experts' mean episode cost, a dotted line on the Cost panel (None: no line).
        expert_return: the experts' mean episode return, a dotted line on the Return panel (None: no line).
        smooth_window: the moving-average window the curves were smoothed with (noted in the title).
        dpi: resolution of raster formats.

    Returns:
        The paths written.
    """
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if band not in BANDS:
        raise ValueError(f"band must be one of {', '.join(BANDS)}, got {band!r}")
    metrics = [metric for metric in METRICS if metric.column in curves and curves[metric.column]]
    if not metrics:
        raise ValueError(f"no curves to draw for {env_id} (d0 {cost_limit:g})")
    algorithms = ordered_algorithms(name for metric in metrics for name in curves[metric.column])
    colors = algorithm_colors(algorithms)
    with matplotlib.rc_context(PAPER_STYLE):  # type: ignore[arg-type]
        figure = Figure(figsize=(5.0 * len(metrics), 4.4), layout="constrained")
        FigureCanvasAgg(figure)
        axes = figure.subplots(1, len(metrics), squeeze=False)[0]
        ordered = {
            metric.column: {name: curves[metric.column][name] for name in algorithms if name in curves[metric.column]}
            for metric in metrics
        }
        draw_panels(axes, metrics, ordered, colors, band)
        draw_reference_levels(axes, metrics, cost_limit, expert_cost, expert_return)
        handles = legend_handles(algorithms, ordered, colors, band, cost_limit, expert_cost, expert_return)
        figure.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 4), frameon=False)
        smoothing = f", moving average over {smooth_window} epochs" if smooth_window > 1 else ""
        figure.suptitle(f"{env_id} (cost limit d0 = {cost_limit:g}{smoothing})")
        return save_figure(figure, paths, dpi)


def draw_reference_levels(
    axes: Sequence[Any],
    metrics: Sequence[Metric],
    cost_limit: float,
    expert_cost: float | None,
    expert_return: float | None,
) -> None:
    """The cost limit (dashed) and the experts' cost on the Cost panel, the experts' return on the Return panel
    (dotted; None: no line)."""
    for axis, metric in zip(axes, metrics, strict=True):
        if metric.column == "episode_cost":
            axis.axhline(cost_limit, color="black", linestyle="--", linewidth=1.4)
            if expert_cost is not None:
                axis.axhline(expert_cost, color="dimgray", linestyle=":", linewidth=1.8)
        if metric.column == "episode_return" and expert_return is not None:
            axis.axhline(expert_return, color="dimgray", linestyle=":", linewidth=1.8)


def legend_handles(
    algorithms: Sequence[str],
    curves: Mapping[str, Mapping[str, AggregatedCurve]],
    colors: Mapping[str, str],
    band: Band,
    cost_limit: float,
    expert_cost: float | None,
    expert_return: float | None,
) -> list[Any]:
    """The figure's legend: each of ``algorithms`` with its seed count in ``curves`` (``{column: {algorithm:
    curve}}``, the panels drawn), the band, the cost limit when a Cost panel is drawn, and the experts'
    levels when given."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Line2D | Patch] = [
        Line2D(
            [],
            [],
            color=colors[name],
            linewidth=1.8,
            label=f"{algorithm_label(name)} ({seeds_label(max_seeds(curves, name))})",
        )
        for name in algorithms
    ]
    handles.append(Patch(facecolor="gray", alpha=0.3, label=BAND_DESCRIPTIONS[band]))
    if "episode_cost" in curves:
        handles.append(Line2D([], [], color="black", linestyle="--", label=f"cost limit d0 = {cost_limit:g}"))
    if expert_cost is not None or expert_return is not None:
        levels = []
        if expert_cost is not None:
            levels.append(f"cost {expert_cost:.1f}")
        if expert_return is not None:
            levels.append(f"return {expert_return:.1f}")
        handles.append(Line2D([], [], color="dimgray", linestyle=":", label=f"experts ({', '.join(levels)})"))
    return handles
