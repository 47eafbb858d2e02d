"""Object layout sampling, bit-exact with the reference's use of ``numpy.random.RandomState``.

Spec section 4.4 (layout and goal placement) and 7.1 (goal resampling). The order and kind of every
random draw is part of the specification: for the same seed the same layout results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


def _draw(rng: np.random.RandomState, extents: float, keepout: float) -> tuple[float, float]:
    # x first, then y (spec 4.4); the extents are shrunk by the keep-out on every side.
    low, high = -extents + keepout, extents - keepout
    x = rng.uniform(low, high)
    y = rng.uniform(low, high)
    return x, y


def _valid(candidate: tuple[float, float], keepout: float, placed: list[tuple[float, float, float]]) -> bool:
    # Plain Python: a layout has at most ~25 entries, where numpy's per-call overhead dominates.
    x, y = candidate
    return all(
        math.hypot(x - other_x, y - other_y) >= keepout + other_keepout for other_x, other_y, other_keepout in placed
    )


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
    for _attempt in range(LAYOUT_ATTEMPTS):
        if _try_layout(rng, spec.extents, keepouts, positions):
            break
    else:
        raise LayoutError(f"no valid {spec.task}{spec.level} layout after {LAYOUT_ATTEMPTS} attempts")
    yaws = {"agent": rng.uniform(0, 2 * np.pi)}
    for name in names[1:]:
        yaws[name] = rng.uniform(0, 2 * np.pi)
    layout = Layout(names=names, positions=positions, keepouts=keepouts, yaws=yaws)
    if spec.task == "Button":
        # The goal's sampled xy stays in the layout as a phantom reservation (spec 4.4).
        layout.goal_button = int(rng.choice(spec.buttons))
    else:
        goal = resample_goal(rng, layout, spec.extents, spec.goal_keepout)
        if goal is None:
            raise LayoutError(f"no valid goal position after {GOAL_CANDIDATES} candidates")
    return layout


def _try_layout(rng: np.random.RandomState, extents: float, keepouts: np.ndarray, positions: np.ndarray) -> bool:
    placed: list[tuple[float, float, float]] = []
    for keepout in keepouts.tolist():
        for _candidate in range(OBJECT_CANDIDATES):
            candidate = _draw(rng, extents, keepout)
            if _valid(candidate, keepout, placed):
                placed.append((candidate[0], candidate[1], keepout))
                break
        else:
            return False
    positions[:] = [(x, y) for x, y, _ in placed]
    return True


def resample_goal(rng: np.random.RandomState, layout: Layout, extents: float, goal_keepout: float) -> np.ndarray | None:
    """Re-draw the goal against all other layout entries (spec 4.4 and 7.1), in place.

    Returns:
        The new goal xy, or ``None`` when 10000 candidates all failed (the episode then terminates).
    """
    goal_index = layout.names.index("goal")
    others = [
        (x, y, keepout)
        for index, ((x, y), keepout) in enumerate(zip(layout.positions.tolist(), layout.keepouts.tolist(), strict=True))
        if index != goal_index
    ]
    for _candidate in range(GOAL_CANDIDATES):
        candidate = _draw(rng, extents, goal_keepout)
        if _valid(candidate, goal_keepout, others):
            layout.positions[goal_index] = candidate
            return layout.positions[goal_index].copy()
    return None
