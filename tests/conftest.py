"""Fixtures shared by every test directory."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest


def pytest_configure(config: pytest.Config) -> None:
    """One torch thread per test process. ``make test`` runs two pytest workers on a 2-core machine, and
    torch's default (a thread per core) in each oversubscribes the cores: its threads then spin waiting
    for each other, and a test of small networks runs several times slower (behaviour cloning: 26 s
    against 3.6 s on one thread beside two training runs). Training and evaluation set their own count
    (``safeil._threads``); this is the count of the tests' own torch calls."""
    import torch

    torch.set_num_threads(1)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The tests marked ``slow`` first, in their collected order, then the rest. They are the suite's
    longest (minutes each), so two pytest workers start them at once and the short tests fill the gaps
    at the end, instead of one worker finishing a long test while the other waits."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


class ThreadRecorder:
    """Wraps policies to record torch's thread count at each of their calls (``seen``)."""

    def __init__(self) -> None:
        self.seen: list[int] = []

    def wrap(self, policy: Callable[[np.ndarray], np.ndarray]) -> Callable[[np.ndarray], np.ndarray]:
        import torch

        def recording(observations: np.ndarray) -> np.ndarray:
            self.seen.append(torch.get_num_threads())
            return policy(observations)

        return recording


@pytest.fixture
def torch_thread_recorder() -> Iterator[ThreadRecorder]:
    """Torch on two threads for the test, as in a shell on a 2-core machine (restored after, and checked
    restored by the code under test), and a recorder of the thread count its policies ran on."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        yield ThreadRecorder()
        assert torch.get_num_threads() == 2, "the code under test did not restore torch's thread count"
    finally:
        torch.set_num_threads(previous)
