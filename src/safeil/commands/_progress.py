"""A rich progress bar with ETA over training epochs, shared by the training commands."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn


def epoch_status(metrics: dict[str, float]) -> str:
    """One line of the epoch's headline metrics."""
    return (
        f"return {metrics['episode_return']:.2f} cost {metrics['episode_cost']:.2f} "
        f"lambda {metrics['multiplier']:.3f} {metrics['steps_per_second']:.0f} steps/s"
    )


@contextmanager
def epoch_progress(
    description: str, total_epochs: int, completed: int = 0, enabled: bool = True
) -> Iterator[Callable[[dict[str, float]], None]]:
    """Yield an ``on_epoch(metrics)`` callback that advances a progress bar (or prints a line per epoch)."""
    if not enabled:

        def print_line(metrics: dict[str, float]) -> None:
            print(f"epoch {int(metrics['epoch'])}/{total_epochs}  {epoch_status(metrics)}", flush=True)

        yield print_line
        return
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("epochs  ETA"),
        TimeRemainingColumn(),
        TextColumn("{task.fields[status]}"),
    ) as progress:
        task = progress.add_task(description, total=total_epochs, completed=completed, status="")

        def advance(metrics: dict[str, float]) -> None:
            progress.update(task, completed=int(metrics["epoch"]), status=epoch_status(metrics))

        yield advance
