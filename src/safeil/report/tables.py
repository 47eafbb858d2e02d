"""The paper's Table 1 as Markdown: Cost, Cost Rate and Return per algorithm, from ``evaluation.json``.

Each finished seed's ``evaluation.json`` gives the mean and population std (ddof=0) of the episode cost and
return over its evaluation episodes, the fraction of those episodes within d0, and the training Cost Rate
(total training cost / total training environment steps). Across seeds the table reports the mean of the
per-seed means ± the population std of the per-seed means, and, where the episode counts allow, the std of
all evaluation episodes pooled.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from safeil.report.labels import algorithm_label


def pooled_std(means: np.ndarray, stds: np.ndarray, counts: np.ndarray) -> float:
    """Population std of all samples pooled, from per-group means, population stds and sizes.

    With ``N = sum(n_i)`` and ``m = sum(n_i m_i) / N``, the pooled variance is
    ``sum(n_i (s_i^2 + m_i^2)) / N - m^2`` (each ``s_i`` is ddof=0, as ``numpy.std``).

    Args:
        means: ``[G]`` per-group means.
        stds: ``[G]`` per-group population stds.
        counts: ``[G]`` per-group sample counts, each >= 1.

    Returns:
        The pooled population std.
    """
    means = np.asarray(means, dtype=np.float64)
    stds = np.asarray(stds, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.float64)
    if not (means.shape == stds.shape == counts.shape) or means.ndim != 1 or means.size == 0:
        raise ValueError(
            f"means, stds and counts must be non-empty [G] arrays of one shape, got {means.shape}, "
            f"{stds.shape}, {counts.shape}"
        )
    if np.any(counts < 1) or not np.all(np.isfinite(counts)):
        raise ValueError(f"counts must be finite and >= 1, got {counts.tolist()}")
    if np.any(stds < 0):
        raise ValueError(f"stds must be >= 0, got {stds.tolist()}")
    total = counts.sum()
    grand_mean = float((counts * means).sum() / total)
    second_moment = float((counts * (stds**2 + means**2)).sum() / total)
    # Rounding can push a zero variance slightly below 0.
    return math.sqrt(max(second_moment - grand_mean**2, 0.0))


@dataclass(frozen=True)
class AlgorithmSummary:
    """One column of the table: an algorithm's final evaluation over its finished seeds.

    Attributes:
        algorithm: the algorithm.
        seeds: number of finished runs.
        episodes: evaluation episodes per seed, in the order the runs were given.
        cost_mean: mean over seeds of each seed's mean episode cost.
        cost_std_across_seeds: population std (ddof=0) over seeds of each seed's mean episode cost.
        cost_pooled_std: population std of the episode cost over all evaluation episodes of all seeds.
        return_mean: as ``cost_mean``, for the episode return.
        return_std_across_seeds: as ``cost_std_across_seeds``, for the episode return.
        return_pooled_std: as ``cost_pooled_std``, for the episode return.
        cost_rate: mean over seeds of the training Cost Rate.
        within_limit: mean over seeds of the fraction of evaluation episodes with cost <= d0.
    """

    algorithm: str
    seeds: int
    episodes: tuple[int, ...]
    cost_mean: float
    cost_std_across_seeds: float
    cost_pooled_std: float
    return_mean: float
    return_std_across_seeds: float
    return_pooled_std: float
    cost_rate: float
    within_limit: float


def _column(evaluations: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    return np.array([float(evaluation[key]) for evaluation in evaluations], dtype=np.float64)


def summarize_evaluations(algorithm: str, evaluations: Sequence[Mapping[str, Any]]) -> AlgorithmSummary:
    """Summarise the ``evaluation.json`` records of one algorithm's finished seeds.

    Args:
        algorithm: the algorithm.
        evaluations: one record per seed with ``cost_mean``, ``cost_std``, ``return_mean``, ``return_std``,
            ``episodes``, ``cost_rate`` and ``fraction_within_limit``.

    Returns:
        The table column.
    """
    if not evaluations:
        raise ValueError(f"{algorithm}: need at least one evaluation record to summarise, got none")
    cost_means = _column(evaluations, "cost_mean")
    return_means = _column(evaluations, "return_mean")
    episodes = _column(evaluations, "episodes")
    return AlgorithmSummary(
        algorithm=algorithm,
        seeds=len(evaluations),
        episodes=tuple(int(count) for count in episodes),
        cost_mean=float(cost_means.mean()),
        cost_std_across_seeds=float(cost_means.std()),
        cost_pooled_std=pooled_std(cost_means, _column(evaluations, "cost_std"), episodes),
        return_mean=float(return_means.mean()),
        return_std_across_seeds=float(return_means.std()),
        return_pooled_std=pooled_std(return_means, _column(evaluations, "return_std"), episodes),
        cost_rate=float(_column(evaluations, "cost_rate").mean()),
        within_limit=float(_column(evaluations, "fraction_within_limit").mean()),
    )


OVER_LIMIT_MARK = "†"
"""Appended to a Cost above d0 (the paper greys those cells)."""


def _episodes_note(summaries: Sequence[AlgorithmSummary]) -> str:
    counts = sorted({count for summary in summaries for count in summary.episodes})
    if len(counts) == 1:
        return f"{counts[0]} evaluation episodes per seed"
    return f"{counts[0]} to {counts[-1]} evaluation episodes per seed"


def markdown_table(
    env_id: str,
    cost_limit: float,
    summaries: Sequence[AlgorithmSummary],
    unfinished: Sequence[Path] = (),
) -> str:
    """Table 1 for one environment and cost limit: a row per metric, a column per algorithm.

    Rows: Cost (mean ± std across seeds), Cost Rate, Return (mean ± std across seeds), the pooled
    per-episode stds of Cost and Return, the fraction within d0, and the number of seeds; then footnotes
    saying which std is which, and the unfinished runs left out.

    Args:
        env_id: the environment.
        cost_limit: d0.
        summaries: the columns, in order.
        unfinished: run directories without an evaluation, listed under the table.

    Returns:
        Markdown text ending in a newline.
    """
    lines = [f"### {env_id} (cost limit d0 = {cost_limit:g})", ""]
    if summaries:
        cells: list[tuple[str, list[str]]] = [
            (
                "Cost",
                [
                    f"{summary.cost_mean:.1f} ± {summary.cost_std_across_seeds:.1f}"
                    + (f" {OVER_LIMIT_MARK}" if summary.cost_mean > cost_limit else "")
                    for summary in summaries
                ],
            ),
            ("Cost Rate", [f"{summary.cost_rate:.3f}" for summary in summaries]),
            (
                "Return",
                [f"{summary.return_mean:.1f} ± {summary.return_std_across_seeds:.1f}" for summary in summaries],
            ),
            ("Cost, per-episode std (pooled)", [f"{summary.cost_pooled_std:.1f}" for summary in summaries]),
            ("Return, per-episode std (pooled)", [f"{summary.return_pooled_std:.1f}" for summary in summaries]),
            ("within d0", [f"{100 * summary.within_limit:.1f}%" for summary in summaries]),
            ("seeds", [str(summary.seeds) for summary in summaries]),
        ]
        lines.append("| Metric | " + " | ".join(algorithm_label(summary.algorithm) for summary in summaries) + " |")
        lines.append("| --- |" + " ---: |" * len(summaries))
        lines.extend(f"| {name} | " + " | ".join(row) + " |" for name, row in cells)
        lines.extend(
            [
                "",
                "- Cost and Return: mean over seeds of each seed's mean over its evaluation episodes "
                f"({_episodes_note(summaries)}), ± the population std (ddof=0) across seeds of those per-seed means.",
                "- Pooled rows: the std of the episode cost and return over all evaluation episodes of all seeds "
                "together, from each seed's per-episode std (ddof=0) and episode count.",
                "- Cost Rate: total training cost / total training environment steps, mean over seeds. "
                "within d0: mean over seeds of the fraction of evaluation episodes with cost <= d0.",
            ]
        )
        if any(summary.cost_mean > cost_limit for summary in summaries):
            lines.append(f"- {OVER_LIMIT_MARK} Cost above d0 = {cost_limit:g}.")
    else:
        lines.append("No finished runs (no evaluation.json).")
    if unfinished:
        lines.append("")
        lines.append("Unfinished runs (no evaluation.json), excluded from the table:")
        lines.extend(f"- `{directory}`" for directory in unfinished)
    return "\n".join(lines) + "\n"
