"""The sweep's progress: one line per running job (task, algorithm, seed, epoch, ETA) and an overall bar
with the whole sweep's ETA, refreshed from the jobs' own ``progress.csv``; or, without a terminal, one
printed line per job that starts or ends."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn
from rich.table import Table

from safeil.algos.runs import CONFIG_FILE
from safeil.sweep.durations import logged_steps_and_seconds
from safeil.sweep.jobs import RUNNING_MARKER, Roots, held_by_live_process
from safeil.sweep.plan import PlannedJob, format_minutes


class SweepDisplay:
    """Context manager around the sweep's wait loop; ``refresh()`` once a second, ``finished()`` per job."""

    def __init__(self, planned: Sequence[PlannedJob], roots: Roots, workers: int, console: Console, live: bool):
        self.planned = {item.job.directory: item for item in planned}
        self.roots = roots
        self.workers = max(1, workers)
        self.console = console
        self.started_at = time.time()
        self.running: set[str] = set()
        self.done: set[str] = set()
        self.bar = Progress(
            TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[eta]}")
        )
        self.bar_task = self.bar.add_task("sweep", total=len(planned), eta="")
        self.live = Live(console=console, refresh_per_second=1, transient=False) if live else None

    def __enter__(self) -> SweepDisplay:
        if self.live is not None:
            self.live.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.live is not None:
            self.live.update(self._render())
            self.live.__exit__(*exc)

    def note(self, text: str) -> None:
        self.console.print(text)

    def finished(self, directory: str, outcome: str, detail: str) -> None:
        self.done.add(directory)
        self.running.discard(directory)
        self.bar.update(self.bar_task, completed=len(self.done))
        if self.live is None:
            line = f"{outcome}: {directory}"
            line += f" ({detail.splitlines()[0]})" if detail else ""
            self.console.print(line, highlight=False)
            sys.stdout.flush()

    def _job_progress(self, item: PlannedJob) -> tuple[str, float | None]:
        """``epoch k/K`` (or ``running``) and the job's own remaining seconds."""
        directory = self.roots.run(item.job)
        steps, seconds = logged_steps_and_seconds(directory)
        try:
            config = json.loads((directory / CONFIG_FILE).read_text())
            total, per_epoch = float(config["total_steps"]), float(config["steps_per_epoch"])
        except (OSError, ValueError, KeyError, TypeError):
            return "starting", item.expected_s
        text = f"epoch {int(steps // per_epoch)}/{int(total // per_epoch)}"
        remaining = (total - steps) * seconds / steps if steps > 0 and seconds > 0 else item.expected_s
        return text, remaining

    def _render(self) -> Group:
        table = Table(show_header=True, box=None)
        for column in ("job", "task", "algorithm", "seed", "progress", "ETA"):
            table.add_column(column)
        remaining_total = 0.0
        for directory, item in self.planned.items():
            if directory in self.done:
                continue
            if directory in self.running:
                text, remaining = self._job_progress(item)
                parameters = item.job.parameter_map
                algorithm = parameters.get("algo", item.job.options.get("algo", item.job.command.name))
                table.add_row(
                    directory, str(parameters.get("task", "")), str(algorithm), str(parameters.get("seed", "")),
                    text, format_minutes(remaining),
                )  # fmt: skip
            else:
                remaining = item.expected_s
            remaining_total += remaining or 0.0
        eta = f"ETA {format_minutes(remaining_total / self.workers)} (known jobs, {self.workers} workers)"
        self.bar.update(self.bar_task, eta=eta)
        return Group(table, self.bar)

    def refresh(self) -> None:
        for directory, item in self.planned.items():
            if directory in self.done or directory in self.running:
                continue
            # A marker left by a worker that was killed names a dead process: that job has not started.
            if held_by_live_process(self.roots.run(item.job) / RUNNING_MARKER):
                self.running.add(directory)
                if self.live is None:
                    self.console.print(f"started: {directory}", highlight=False)
                    sys.stdout.flush()
        if self.live is not None:
            self.live.update(self._render())
