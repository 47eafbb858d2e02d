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


class EpochProgress:
    """``on_epoch(metrics)`` (advance) and ``phase(name)`` (name the phase: cloning, training, evaluating)."""

    def __init__(self, on_epoch: Callable[[dict[str, float]], None], phase: Callable[[str], None]) -> None:
        self.on_epoch = on_epoch
        self.phase = phase

    def __call__(self, metrics: dict[str, float]) -> None:
        self.on_epoch(metrics)


@contextmanager
def epoch_progress(
    description: str, total_epochs: int, completed: int = 0, enabled: bool = True
) -> Iterator[EpochProgress]:
    """Yield an :class:`EpochProgress` that advances a progress bar (or prints a line per epoch) and names
    the phase the run is in."""
    if not enabled:

        def print_line(metrics: dict[str, float]) -> None:
            print(f"epoch {int(metrics['epoch'])}/{total_epochs}  {epoch_status(metrics)}", flush=True)

        def print_phase(name: str) -> None:
            print(f"{name}...", flush=True)

        yield EpochProgress(print_line, print_phase)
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

        def name_phase(name: str) -> None:
            progress.update(task, description=f"{description} [{name}]")

        yield EpochProgress(advance, name_phase)
