"""Object layout sampling, bit-exact with the reference's use of ``numpy.random.RandomState``.

docs/tasks.md, "Layout sampling" (layout and goal placement) and "Goal changes" (goal resampling). The
order and kind of every random draw is part of the specification: for the same seed the same layout results.

Two implementations give the same layouts and leave the generator in the same state: the compiled loops of
:mod:`safeil.envs.layout_kernel` (numba), used by :func:`sample_layout` and :func:`resample_goal` when numba
is installed, and the pure-Python reference path :func:`sample_layout_python` / :func:`resample_goal_python`,
the fallback without numba and the reference the kernels are tested against.
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from safeil.envs.tasks import TaskSpec

try:
    from safeil.envs import layout_kernel
except ImportError:  # numba is not installed: the pure-Python path does all the sampling
    layout_kernel = None  # type: ignore[assignment]

OBJECT_CANDIDATES = 100
LAYOUT_ATTEMPTS = 10_000
GOAL_CANDIDATES = 10_000

# Whether sample_layout / resample_goal run the compiled kernels; False selects the pure-Python reference path.
USE_KERNEL = layout_kernel is not None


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
    """(name, keep-out) pairs in the reference's placement order (docs/tasks.md, "Layout sampling")."""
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
    reference's would (docs/tasks.md, "Layout sampling", "Seeds").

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
    """Draw up to ``candidates`` (x, y) pairs (x first, docs/tasks.md, "Layout sampling"); return the first valid.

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


def sample_layout_python(rng: np.random.RandomState, spec: TaskSpec, box_keepout: float = 0.2) -> Layout:
    """Sample a full layout: positions, yaws and the goal (docs/tasks.md, "Layout sampling"), in Python (the
    reference path).

    :func:`sample_layout` gives the same layout and leaves ``rng`` in the same state, faster where numba is
    installed; this path is the reference it is tested against and the fallback without numba.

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
        # The goal's sampled xy stays in the layout as a phantom reservation (docs/tasks.md, "Layout sampling").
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


def resample_goal_python(
    rng: np.random.RandomState, layout: Layout, extents: float, goal_keepout: float
) -> np.ndarray | None:
    """Re-draw the goal against all other layout entries (docs/tasks.md, "Layout sampling", "Goal changes"), in
    place, in Python.

    The reference path of :func:`resample_goal` (same goal, same generator state afterwards).

    Returns:
        The new goal xy, or ``None`` when 10000 candidates all failed (the episode then terminates).
    """
    stream = DoubleStream(rng)
    goal = _resample_goal(stream, layout, extents, goal_keepout)
    stream.sync()
    return goal


# ---------------------------------------------------------------------------------------------------- kernel path

# Doubles drawn ahead by the kernel path at the start of a layout, per task and level: enough for
# nearly every Goal and Push layout with its goal re-draw (at most ~150 and ~350 doubles over 300 seeds),
# and for the typical Button layout (level 0: median ~360, 90th percentile ~1,400; levels 1 and 2: median
# ~11,000, mean ~16,000, 90th percentile ~38,000). Each double drawn costs about 4 ns (and the used ones
# as much again at the rewind); running out costs another draw and a re-run of the interrupted attempt.
# For Button1, first blocks of 4096-12288 doubles were equally fast and 24,576 about 7 % slower.
INITIAL_DOUBLES = {"Goal": (256, 256, 256), "Button": (2048, 8192, 8192), "Push": (512, 512, 512)}
GOAL_REDRAW_DOUBLES = 256


class DoubleBlock:
    """Doubles of a ``RandomState`` drawn ahead in one array for the compiled kernels, then given back unused.

    The array holds consecutive ``random_sample`` draws from the state saved at construction (a bulk draw
    gives the same doubles as one-at-a-time draws, docs/tasks.md, "Seeds"); :meth:`extend` appends more of the
    same stream.
    :meth:`sync` rewinds the generator to the saved state and re-draws the used count, so the stream continues
    exactly where the reference's scalar draws would. One saved state is cheapest: ``get_state`` and
    ``set_state`` each cost as much as drawing several thousand doubles.

    Attributes:
        array: every double drawn so far.
    """

    def __init__(self, rng: np.random.RandomState, size: int) -> None:
        self.rng = rng
        self._state = rng.get_state()
        self._size = size
        self.array = rng.random_sample(size)

    def extend(self) -> None:
        """Draw more: as many as the first block, or half as many as are drawn already when that is more."""
        more = self.rng.random_sample(max(self._size, len(self.array) // 2))
        self.array = np.concatenate([self.array, more])

    def ensure(self, count: int) -> None:
        """Draw ahead until at least ``count`` doubles are available."""
        while len(self.array) < count:
            self.extend()

    def sync(self, used: int) -> None:
        """Leave the generator exactly past the first ``used`` doubles."""
        if used < len(self.array):
            self.rng.set_state(self._state)
            if used:
                self.rng.random_sample(used)


@functools.cache
def _limit_matrix(keepouts: tuple[float, ...]) -> np.ndarray:
    """``[n, n]`` squared limits of a placement order: ``[i, j]`` for object i checked against object j.

    The same values as :func:`_object_limits` (the reference's threshold ``other_keepout + 0 + keepout``).
    Shared by every layout of the order; the kernels only read it.
    """
    return np.array([[squared_limit(other + keepout) for other in keepouts] for keepout in keepouts])


def sample_layout(rng: np.random.RandomState, spec: TaskSpec, box_keepout: float = 0.2) -> Layout:
    """Sample a full layout: positions, yaws and the goal (docs/tasks.md, "Layout sampling").

    Runs every layout attempt in one compiled kernel call (:func:`safeil.envs.layout_kernel.place_layout`)
    when :data:`USE_KERNEL` is set, else :func:`sample_layout_python`; both give the same layout and leave
    ``rng`` in the same state, bit for bit.

    Args:
        rng: the environment's single random stream; consumed in the reference's order.
        spec: task content.
        box_keepout: keep-out of the push box (0.2, or 0.125 for Car).

    Raises:
        LayoutError: after 10000 failed layout attempts.
    """
    if not USE_KERNEL:
        return sample_layout_python(rng, spec, box_keepout)
    order = placement_order(spec, box_keepout)
    names = [name for name, _ in order]
    keepouts = np.array([keepout for _, keepout in order])
    positions = np.zeros((len(order), 2))
    limits = _limit_matrix(tuple(keepouts.tolist()))
    block = DoubleBlock(rng, INITIAL_DOUBLES[spec.task][spec.level])
    position, attempt = 0, 0
    while True:
        status, position, attempt = layout_kernel.place_layout(
            block.array,
            position,
            attempt,
            LAYOUT_ATTEMPTS,
            OBJECT_CANDIDATES,
            float(spec.extents),
            keepouts,
            limits,
            positions,
        )
        if status != layout_kernel.NEED_MORE:
            break
        # The kernel stopped at the start of the interrupted attempt; it resumes there with more doubles.
        block.extend()
    if status == layout_kernel.EXHAUSTED:
        block.sync(position)
        raise LayoutError(f"no valid {spec.task}{spec.level} layout after {LAYOUT_ATTEMPTS} attempts")
    block.ensure(position + len(names))
    angles = 2 * np.pi * block.array[position : position + len(names)]  # uniform(0, 2 pi): agent, then objects
    position += len(names)
    yaws = {name: float(angle) for name, angle in zip(names, angles, strict=True)}
    layout = Layout(names=names, positions=positions, keepouts=keepouts, yaws=yaws)
    if spec.task == "Button":
        block.sync(position)
        # The goal's sampled xy stays in the layout as a phantom reservation (docs/tasks.md, "Layout sampling").
        layout.goal_button = int(rng.choice(spec.buttons))
    else:
        goal, position = _resample_goal_kernel(block, position, layout, spec.extents, spec.goal_keepout)
        block.sync(position)
        if goal is None:
            raise LayoutError(f"no valid goal position after {GOAL_CANDIDATES} candidates")
    return layout


def _resample_goal_kernel(
    block: DoubleBlock, position: int, layout: Layout, extents: float, goal_keepout: float
) -> tuple[np.ndarray | None, int]:
    """The goal re-draw of :func:`_resample_goal` in the compiled candidate loop, from ``block.array[position:]``.

    Returns:
        The new goal xy (or ``None`` after 10000 rejected candidates) and the position past the doubles used.
    """
    goal_index = layout.names.index("goal")
    others = np.arange(len(layout.names)) != goal_index
    placed_x, placed_y = layout.positions[others, 0], layout.positions[others, 1]
    limits = np.array([squared_limit(keepout + goal_keepout) for keepout in layout.keepouts[others].tolist()])
    # The same candidate rule as a layout object's, with the goal's keep-out (docs/tasks.md, "Layout sampling").
    low, high = -extents + goal_keepout, extents - goal_keepout
    remaining = GOAL_CANDIDATES
    while True:
        start = position
        status, position, x, y = layout_kernel.first_valid(
            block.array, position, low, high - low, placed_x, placed_y, limits, len(limits), remaining
        )
        if status != layout_kernel.NEED_MORE:
            break
        remaining -= (position - start) // 2
        block.extend()
    if status == layout_kernel.FOUND:
        layout.positions[goal_index] = (x, y)
        return np.array((x, y)), position
    return None, position


def resample_goal(rng: np.random.RandomState, layout: Layout, extents: float, goal_keepout: float) -> np.ndarray | None:
    """Re-draw the goal against all other layout entries (docs/tasks.md, "Layout sampling", "Goal changes"), in place.

    Uses the compiled candidate loop when :data:`USE_KERNEL` is set, else :func:`resample_goal_python`; both
    give the same goal and leave ``rng`` in the same state.

    Returns:
        The new goal xy, or ``None`` when 10000 candidates all failed (the episode then terminates).
    """
    if not USE_KERNEL:
        return resample_goal_python(rng, layout, extents, goal_keepout)
    block = DoubleBlock(rng, GOAL_REDRAW_DOUBLES)
    goal, position = _resample_goal_kernel(block, 0, layout, extents, goal_keepout)
    block.sync(position)
    return goal
