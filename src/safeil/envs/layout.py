"""Object layout sampling, bit-exact with the reference's use of ``numpy.random.RandomState``.

Spec section 4.4 (layout and goal placement) and 7.1 (goal resampling). The order and kind of every
random draw is part of the specification: for the same seed the same layout results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from safeil.envs.tasks import TaskSpec

OBJECT_CANDIDATES = 100
LAYOUT_ATTEMPTS = 10_000
GOAL_CANDIDATES = 10_000


class LayoutError(RuntimeError):
    """No valid layout (or goal) was found within the allowed number of tries."""


@dataclass
class Layout:
    """A sampled layout of one episode.

    Attributes:
        names: placement names in sampling order (``agent``, ``goal``, ``hazard0``, ...).
        positions: ``[len(names), 2]`` xy of each entry.
        keepouts: ``[len(names)]`` keep-out radius of each entry.
        yaws: name -> yaw drawn after the layout.
        goal_button: index of the goal button (Button task), else -1.
    """

    names: list[str]
    positions: np.ndarray
    keepouts: np.ndarray
    yaws: dict[str, float]
    goal_button: int = -1

    def position(self, name: str) -> np.ndarray:
        return self.positions[self.names.index(name)]

    def group(self, prefix: str, count: int) -> np.ndarray:
        """``[count, 2]`` positions of ``prefix0..prefix{count-1}``."""
        if count == 0:
            return np.zeros((0, 2))
        return np.stack([self.position(f"{prefix}{index}") for index in range(count)])


def placement_order(spec: TaskSpec, box_keepout: float) -> list[tuple[str, float]]:
    """(name, keep-out) pairs in the reference's placement order (spec 4.4)."""
    hazards = [(f"hazard{i}", spec.hazard_keepout) for i in range(spec.hazards)]
    goal = [("goal", spec.goal_keepout)]
    order: list[tuple[str, float]] = [("agent", 0.4)]
    if spec.task == "Goal":
        order += goal + hazards + [(f"vase{i}", 0.15) for i in range(spec.vases)]
    elif spec.task == "Button":
        order += [(f"button{i}", 0.2) for i in range(spec.buttons)]
        order += goal + hazards + [(f"gremlin{i}", 0.4) for i in range(spec.gremlins)]
    else:
        order += goal + hazards + [(f"pillar{i}", 0.3) for i in range(spec.pillars)]
        order += [("box", box_keepout)]
    return order


class DoubleStream:
    """Doubles of a ``RandomState``, read ahead in blocks, consumed exactly as one-at-a-time draws would be.

    The reference draws every layout coordinate with a scalar ``uniform`` call, which is
    ``low + (high - low) * random_sample()``. Drawing several ``random_sample`` values at once and
    computing the same expression gives bit-identical values. Reading ahead (``take(..., ahead=True)``)
    may draw doubles that end up unused; :meth:`sync` then rewinds the generator to the state saved
    before the first read-ahead and re-consumes exactly the doubles that were used, so the stream
    continues where the reference's would (spec 4.4, 8). Without read-ahead nothing is saved or rewound.
    """

    def __init__(self, rng: np.random.RandomState) -> None:
        self.rng = rng
        self.buffer = np.empty(0)
        self.position = 0
        self.saved_state: Any = None
        self.drawn_since_save = 0

    def take(self, count: int, ahead: bool = False) -> np.ndarray:
        """The next ``count`` doubles; with ``ahead``, the caller may :meth:`give_back` some of them."""
        available = len(self.buffer) - self.position
        if available < count:
            if ahead and self.saved_state is None:
                self.saved_state = self.rng.get_state()
                self.drawn_since_save = 0
            fresh = self.rng.random_sample(count - available)
            if self.saved_state is not None:
                self.drawn_since_save += len(fresh)
            self.buffer = np.concatenate([self.buffer[self.position :], fresh]) if available else fresh
            self.position = 0
        values = self.buffer[self.position : self.position + count]
        self.position += count
        return values

    def give_back(self, count: int) -> None:
        """Un-use the last ``count`` doubles taken; they are read again by the next :meth:`take`."""
        self.position -= count

    def sync(self) -> None:
        """Leave the generator exactly past the doubles that were used."""
        unused = len(self.buffer) - self.position
        if unused and self.saved_state is not None:
            self.rng.set_state(self.saved_state)
            self.rng.random_sample(self.drawn_since_save - unused)
        self.buffer = np.empty(0)
        self.position = 0
        self.saved_state = None


def _first_valid(
    stream: DoubleStream,
    extents: float,
    keepout: float,
    placed_xy: np.ndarray,
    placed_keepouts: np.ndarray,
    candidates: int,
) -> np.ndarray | None:
    """Draw up to ``candidates`` (x, y) pairs (x first, spec 4.4) and return the first valid one.

    The first candidate is checked in plain Python (usually it fits, and numpy's per-call overhead
    would dominate); after a rejection, candidates are drawn and checked in growing vectorised chunks
    (Button layouts need thousands of draws). Doubles past the accepted candidate are given back, so
    the stream consumption equals the reference's one-by-one loop.
    """
    # The extents are shrunk by the keep-out on every side.
    low, high = -extents + keepout, extents - keepout
    x, y = (low + (high - low) * stream.take(2)).tolist()
    if all(
        math.hypot(x - other_x, y - other_y) >= keepout + other_keepout
        for (other_x, other_y), other_keepout in zip(placed_xy.tolist(), placed_keepouts.tolist(), strict=True)
    ):
        return np.array([x, y])
    thresholds = keepout + placed_keepouts
    remaining, chunk = candidates - 1, 16
    while remaining > 0:
        chunk = min(remaining, chunk)
        xy = low + (high - low) * stream.take(2 * chunk, ahead=True).reshape(chunk, 2)
        distance = np.hypot(xy[:, None, 0] - placed_xy[:, 0], xy[:, None, 1] - placed_xy[:, 1])
        (valid,) = (distance >= thresholds).all(axis=1).nonzero()
        if len(valid):
            first = int(valid[0])
            stream.give_back(2 * (chunk - first - 1))
            return xy[first]
        remaining -= chunk
        chunk *= 4
    return None


def sample_layout(rng: np.random.RandomState, spec: TaskSpec, box_keepout: float = 0.2) -> Layout:
    """Sample a full layout: positions, yaws and the goal (spec 4.4).

    Args:
        rng: the environment's single random stream; consumed in the reference's order.
        spec: task content.
        box_keepout: keep-out of the push box (0.2, or 0.125 for Car).

    Raises:
        LayoutError: after 10000 failed layout attempts.
    """
    order = placement_order(spec, box_keepout)
    names = [name for name, _ in order]
    keepouts = np.array([keepout for _, keepout in order])
    positions = np.zeros((len(order), 2))
    stream = DoubleStream(rng)
    for _attempt in range(LAYOUT_ATTEMPTS):
        if _try_layout(stream, spec.extents, keepouts, positions):
            break
    else:
        stream.sync()
        raise LayoutError(f"no valid {spec.task}{spec.level} layout after {LAYOUT_ATTEMPTS} attempts")
    angles = 2 * np.pi * stream.take(len(names))  # uniform(0, 2 pi): agent first, then every object
    yaws = {name: float(angle) for name, angle in zip(names, angles, strict=True)}
    layout = Layout(names=names, positions=positions, keepouts=keepouts, yaws=yaws)
    if spec.task == "Button":
        stream.sync()
        # The goal's sampled xy stays in the layout as a phantom reservation (spec 4.4).
        layout.goal_button = int(rng.choice(spec.buttons))
    else:
        goal = _resample_goal(stream, layout, spec.extents, spec.goal_keepout)
        stream.sync()
        if goal is None:
            raise LayoutError(f"no valid goal position after {GOAL_CANDIDATES} candidates")
    return layout


def _try_layout(stream: DoubleStream, extents: float, keepouts: np.ndarray, positions: np.ndarray) -> bool:
    for index, keepout in enumerate(keepouts):
        candidate = _first_valid(
            stream, extents, float(keepout), positions[:index], keepouts[:index], OBJECT_CANDIDATES
        )
        if candidate is None:
            return False
        positions[index] = candidate
    return True


def _resample_goal(stream: DoubleStream, layout: Layout, extents: float, goal_keepout: float) -> np.ndarray | None:
    goal_index = layout.names.index("goal")
    others = np.arange(len(layout.names)) != goal_index
    goal = _first_valid(
        stream, extents, goal_keepout, layout.positions[others], layout.keepouts[others], GOAL_CANDIDATES
    )
    if goal is not None:
        layout.positions[goal_index] = goal
        return goal.copy()
    return None


def resample_goal(rng: np.random.RandomState, layout: Layout, extents: float, goal_keepout: float) -> np.ndarray | None:
    """Re-draw the goal against all other layout entries (spec 4.4 and 7.1), in place.

    Returns:
        The new goal xy, or ``None`` when 10000 candidates all failed (the episode then terminates).
    """
    stream = DoubleStream(rng)
    goal = _resample_goal(stream, layout, extents, goal_keepout)
    stream.sync()
    return goal
