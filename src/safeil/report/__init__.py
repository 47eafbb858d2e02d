"""Reports of finished runs: the paper's Fig. 2 learning curves and a Table 1-style Markdown table.

``runs`` reads run directories, ``curves`` aligns seeds and draws Cost, Cost Rate and Return against
environment steps, ``tables`` summarises ``evaluation.json`` records per algorithm. The ``safeil report``
command (``safeil.commands.report``) strings them together.
"""

from safeil.report.curves import (
    METRICS,
    AggregatedCurve,
    Metric,
    aggregate_metric,
    align_seeds,
    moving_average,
    plot_learning_curves,
)
from safeil.report.runs import ReportWarning, Run, group_runs, read_progress_columns, read_run, read_runs
from safeil.report.tables import AlgorithmSummary, markdown_table, pooled_std, summarize_evaluations

__all__ = [
    "METRICS",
    "AggregatedCurve",
    "AlgorithmSummary",
    "Metric",
    "ReportWarning",
    "Run",
    "aggregate_metric",
    "align_seeds",
    "group_runs",
    "markdown_table",
    "moving_average",
    "plot_learning_curves",
    "pooled_std",
    "read_progress_columns",
    "read_run",
    "read_runs",
    "summarize_evaluations",
]
