"""Compiled (numba) layout sampling loops, bit-exact with the pure-Python path of :mod:`safeil.envs.layout`.

The reference draws layouts by rejection sampling (docs/tasks.md, "Layout sampling"): up to 100 candidates per
object, up to 10,000 whole-layout attempts, and up to 10,000 candidates for a goal re-draw. A Button layout
consumes about 20,000 doubles, and checking them one at a time in Python costs milliseconds per reset. These
kernels run the same loops over an array of doubles drawn ahead with ``RandomState.random_sample`` and report
how many of them were used, so the caller can leave the generator exactly where the reference's scalar draws
would.

Every decision uses the floating-point operations of the Python path, in the same order:
``x = low + span * u`` with ``low = -extents + keepout`` and ``span = high - low``, and a candidate is
rejected when ``dx * dx + dy * dy < limit`` with the squared limits precomputed by
:func:`safeil.envs.layout.squared_limit`. The kernels are compiled without ``fastmath`` (no reassociation,
no fused multiply-add), so they reach the same decisions bit for bit.

Status codes returned by the kernels:

* :data:`FOUND`: the candidate loop found a valid candidate, or the layout loop placed every object;
* :data:`EXHAUSTED`: every candidate of the call was rejected (or every layout attempt failed);
* :data:`NEED_MORE`: the doubles ran out; the caller draws more and calls again from the returned position.
"""

from __future__ import annotations

import numpy as np
from numba import njit

FOUND = 0
EXHAUSTED = 1
NEED_MORE = 2


@njit(cache=True)
def first_valid(
    doubles: np.ndarray,
    position: int,
    low: float,
    span: float,
    placed_x: np.ndarray,
    placed_y: np.ndarray,
    limits: np.ndarray,
    placed_count: int,
    candidates: int,
) -> tuple[int, int, float, float]:
    """Draw up to ``candidates`` (x, y) pairs (x first, docs/tasks.md, "Layout sampling") from
    ``doubles[position:]``, up to the first valid.

    A candidate is valid when ``dx * dx + dy * dy >= limits[j]`` for each of the first ``placed_count`` placed
    objects ``j`` (the reference's ``distance >= other_keepout + keepout`` with exact squared limits). Every
    placed object is checked, without an early exit: the rejections are counted in a loop over contiguous x,
    y and limit arrays that the compiler vectorises, which is about twice as fast as breaking at the first
    rejection. The decision is the same; only the order of independent comparisons differs.

    Returns:
        ``(status, position, x, y)``: with :data:`FOUND`, the position just past the accepted candidate and its
        xy; with :data:`EXHAUSTED`, the position past the last candidate; with :data:`NEED_MORE`, the position
        past the last candidate that could be checked (``(position - start) // 2`` candidates were rejected).
    """
    end = doubles.shape[0]
    for _ in range(candidates):
        if position + 2 > end:
            return NEED_MORE, position, 0.0, 0.0
        x = low + span * doubles[position]
        y = low + span * doubles[position + 1]
        position += 2
        rejections = 0
        for other in range(placed_count):
            dx = x - placed_x[other]
            dy = y - placed_y[other]
            rejections += dx * dx + dy * dy < limits[other]
        if rejections == 0:
            return FOUND, position, x, y
    return EXHAUSTED, position, 0.0, 0.0


@njit(cache=True)
def place_layout(
    doubles: np.ndarray,
    position: int,
    attempt: int,
    attempts: int,
    candidates: int,
    extents: float,
    keepouts: np.ndarray,
    limits: np.ndarray,
    positions: np.ndarray,
) -> tuple[int, int, int]:
    """Run the layout attempts ``attempt..attempts-1`` (docs/tasks.md, "Layout sampling") over
    ``doubles[position:]``, filling ``positions``.

    Each attempt places the objects in order, object ``i`` with up to ``candidates`` candidates checked against
    the objects ``j < i`` with the squared limits ``limits[i, j]``; an object that exhausts its candidates
    discards the attempt and the next one starts from the first object, with no reseeding. ``positions``
    (``[len(keepouts), 2]``) is written only when an attempt succeeds.

    Returns:
        ``(status, position, attempt)``: with :data:`FOUND`, the position just past the last object's accepted
        candidate; with :data:`EXHAUSTED` (every attempt failed), the position past the last candidate drawn;
        with :data:`NEED_MORE`, the position where the interrupted attempt ``attempt`` started, so the caller
        resumes it from its first object once it has drawn more doubles.
    """
    count = keepouts.shape[0]
    placed_x = np.zeros(count)
    placed_y = np.zeros(count)
    while attempt < attempts:
        attempt_start = position
        placed_all = True
        for index in range(count):
            keepout = keepouts[index]
            # The extents are shrunk by the keep-out on every side; uniform(low, high) = low + (high - low) * u.
            low = -extents + keepout
            high = extents - keepout
            status, position, x, y = first_valid(
                doubles, position, low, high - low, placed_x, placed_y, limits[index], index, candidates
            )
            if status == NEED_MORE:
                return NEED_MORE, attempt_start, attempt
            if status == EXHAUSTED:
                placed_all = False
                break
            placed_x[index] = x
            placed_y[index] = y
        if placed_all:
            for index in range(count):
                positions[index, 0] = placed_x[index]
                positions[index, 1] = placed_y[index]
            return FOUND, position, attempt
        attempt += 1
    return EXHAUSTED, position, attempt
