"""Object layout sampling, bit-exact with the reference's use of ``numpy.random.RandomState``.

Spec section 4.4 (layout and goal placement) and 7.1 (goal resampling). The order and kind of every
random draw is part of the specification: for the same seed the same layout results.
"""

from __future__ import annotations

import bisect
import functools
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


# Candidates of one object checked one at a time in plain Python before the rest are checked in
# vectorised chunks. One numpy check of ~100 candidates costs about as much as 30-40 scalar ones
# (per-call overhead), and most objects fit within a few candidates; measured on Button1 layouts,
# 16-100 scalar candidates were equally fast and 4-8 slower. Goal re-draws (up to 10,000 candidates)
# still end in vectorised chunks.
PYTHON_CANDIDATES = 32
FIRST_BLOCK = 64
LARGEST_BLOCK = 8192


class DoubleStream:
    """Doubles of a ``RandomState``, read ahead in blocks, consumed exactly as one-at-a-time draws would be.

    The reference draws every layout coordinate with a scalar ``uniform`` call, which is
    ``low + (high - low) * random_sample()``. Drawing many ``random_sample`` values at once and computing
    the same expression gives bit-identical values, and one bulk draw replaces thousands of scalar calls
    (a Button layout consumes about 20,000 doubles). Reading ahead draws doubles that may end up unused;
    :meth:`sync` then rewinds the generator to the state saved before the block holding the first unused
    double and re-draws the used part of that block, so the stream continues exactly where the
    reference's would (spec 4.4, 8).

    Attributes:
        values: every double read so far, as Python floats (scalar arithmetic on them is fastest).
        array: the same doubles as an array, for vectorised checks.
        position: index of the next unused double.
    """

    def __init__(self, rng: np.random.RandomState) -> None:
        self.rng = rng
        self._clear()

    def _clear(self) -> None:
        self.values: list[float] = []
        self.array = np.empty(0)
        self.position = 0
        self._block_starts: list[int] = []
        self._block_states: list[Any] = []
        self._next_block = FIRST_BLOCK

    def ensure(self, count: int) -> None:
        """Read ahead so that ``count`` doubles from :attr:`position` on are available."""
        missing = self.position + count - len(self.values)
        if missing <= 0:
            return
        # Blocks double in size: short Goal layouts draw little, Button layouts few blocks.
        size = max(missing, self._next_block)
        self._next_block = min(2 * self._next_block, LARGEST_BLOCK)
        self._block_starts.append(len(self.values))
        self._block_states.append(self.rng.get_state())
        fresh = self.rng.random_sample(size)
        self.values += fresh.tolist()
        self.array = np.concatenate([self.array, fresh]) if len(self.array) else fresh

    def take(self, count: int) -> np.ndarray:
        """The next ``count`` doubles."""
        self.ensure(count)
        values = self.array[self.position : self.position + count]
        self.position += count
        return values

    def sync(self) -> None:
        """Leave the generator exactly past the doubles that were used."""
        if self.position < len(self.values):
            block = bisect.bisect_right(self._block_starts, self.position) - 1
            self.rng.set_state(self._block_states[block])
            used_in_block = self.position - self._block_starts[block]
            if used_in_block:
                self.rng.random_sample(used_in_block)
        self._clear()


@functools.cache
def squared_limit(threshold: float) -> float:
    """The smallest double ``s`` with ``sqrt(s) >= threshold``.

    The reference rejects a candidate when ``sqrt(dx**2 + dy**2) < threshold``. The square root is
    correctly rounded and monotone, so that test is exactly ``dx**2 + dy**2 < squared_limit(threshold)``:
    the same decisions, bit for bit, without a square root per check.
    """
    limit = threshold * threshold
    while math.sqrt(limit) >= threshold:
        limit = math.nextafter(limit, 0.0)
    while math.sqrt(limit) < threshold:
        limit = math.nextafter(limit, math.inf)
    return limit


def _first_valid(
    stream: DoubleStream,
    extents: float,
    keepout: float,
    placed: list[tuple[float, float, float]],
    placed_xy: np.ndarray,
    limits: np.ndarray,
    candidates: int,
) -> tuple[float, float] | None:
    """Draw up to ``candidates`` (x, y) pairs (x first, spec 4.4) and return the first valid one.

    Validity is the reference's test, ``sqrt(dx**2 + dy**2) >= other_keepout + keepout`` for every
    placed object, written as ``dx**2 + dy**2 >= squared_limit(other_keepout + keepout)`` with the
    same floating-point operations in the scalar and the vectorised path. The first
    :data:`PYTHON_CANDIDATES` candidates are checked in plain Python, the rest in vectorised chunks;
    the stream position ends just past the accepted candidate (or the last one drawn), as in the
    reference's one-by-one loop.

    Args:
        placed: ``(x, y, squared limit)`` of every object already placed.
        placed_xy: ``[len(placed), 2]`` the same positions as an array.
        limits: ``[len(placed)]`` the same squared limits as an array.
    """
    # The extents are shrunk by the keep-out on every side; uniform(low, high) = low + (high - low) * u.
    low, high = -extents + keepout, extents - keepout
    span = high - low
    python_candidates = min(candidates, PYTHON_CANDIDATES)
    stream.ensure(2 * python_candidates)
    values, position = stream.values, stream.position
    for _ in range(python_candidates):
        x = low + span * values[position]
        y = low + span * values[position + 1]
        position += 2
        for other_x, other_y, limit in placed:
            dx = x - other_x
            dy = y - other_y
            if dx * dx + dy * dy < limit:
                break
        else:
            stream.position = position
            return x, y
    stream.position = position
    remaining, chunk = candidates - python_candidates, OBJECT_CANDIDATES
    while remaining > 0:
        chunk = min(remaining, chunk)
        stream.ensure(2 * chunk)
        start = stream.position
        xy = (low + span * stream.array[start : start + 2 * chunk]).reshape(chunk, 2)
        difference = xy[:, None, :] - placed_xy[None, :, :]
        squared = difference * difference
        valid = (squared[:, :, 0] + squared[:, :, 1] >= limits).all(axis=1)
        first = int(valid.argmax())
        if valid[first]:
            stream.position = start + 2 * (first + 1)
            return float(xy[first, 0]), float(xy[first, 1])
        stream.position = start + 2 * chunk
        remaining -= chunk
        # Goal re-draws may need thousands of candidates: grow the chunks rather than read 20,000 doubles.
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
        if _try_layout(stream, spec.extents, keepouts.tolist(), positions):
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


@functools.cache
def _object_limits(keepouts: tuple[float, ...]) -> tuple[dict[float, dict[float, float]], list[np.ndarray]]:
    """Squared limits of a placement order: ``by_keepout[k][other]`` for any two keep-outs of the order,
    and ``per_object[i]``, ``[i]`` the limits of object i against the objects placed before it.

    The threshold is the reference's ``other_keepout + margin (0) + keepout``.
    """
    by_keepout = {k: {other: squared_limit(other + k) for other in keepouts} for k in keepouts}
    per_object = [np.array([by_keepout[k][other] for other in keepouts[:i]]) for i, k in enumerate(keepouts)]
    return by_keepout, per_object


def _try_layout(stream: DoubleStream, extents: float, keepouts: list[float], positions: np.ndarray) -> bool:
    """One layout attempt: place every object in order; False when one exhausts its candidates."""
    by_keepout, per_object = _object_limits(tuple(keepouts))
    # One list of placed (x, y, squared limit) per keep-out that objects of the order have.
    placed: dict[float, list[tuple[float, float, float]]] = {keepout: [] for keepout in by_keepout}
    for index, keepout in enumerate(keepouts):
        candidate = _first_valid(
            stream, extents, keepout, placed[keepout], positions[:index], per_object[index], OBJECT_CANDIDATES
        )
        if candidate is None:
            return False
        positions[index] = candidate
        x, y = candidate
        for other, entries in placed.items():
            entries.append((x, y, by_keepout[other][keepout]))
    return True


def _resample_goal(stream: DoubleStream, layout: Layout, extents: float, goal_keepout: float) -> np.ndarray | None:
    goal_index = layout.names.index("goal")
    others = np.arange(len(layout.names)) != goal_index
    placed_xy, placed_keepouts = layout.positions[others], layout.keepouts[others]
    limits = [squared_limit(keepout + goal_keepout) for keepout in placed_keepouts.tolist()]
    placed = [(x, y, limit) for (x, y), limit in zip(placed_xy.tolist(), limits, strict=True)]
    goal = _first_valid(stream, extents, goal_keepout, placed, placed_xy, np.array(limits), GOAL_CANDIDATES)
    if goal is not None:
        layout.positions[goal_index] = goal
        return np.array(goal)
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
