"""Built-in finite CMDPs: a hazard gridworld with an unsafe expert, and random CMDPs for tests.

Hazard gridworld (``hazard_gridworld``), version 1. The default layout is::

    S . . . .
    . . . . .
    H H H . .
    . . . . .
    G . . . .

| Item | Meaning |
| --- | --- |
| states | one per cell, row-major (``row * width + column``); 25 for the default layout |
| actions | 0 up, 1 right, 2 down, 3 left; a move into the border leaves the agent in place |
| slip | with probability ``slip`` the action is replaced by a uniformly random action |
| start | ``S``, deterministic |
| goal | ``G`` is absorbing (every action stays); environment reward 1 per step there, else 0 |
| cost | c(s, a) = 1 for every action taken in a hazard cell ``H``, else 0 |
| expert | shortest path to ``G`` ignoring hazards (down first, then left), taken with probability
  ``1 - expert_noise``, otherwise a uniformly random action |

The expert walks straight through the hazard strip; the safe detour through the gap on the right is
six steps longer. With the defaults (gamma = 0.9, slip = 0.1, noise = 0.2) J_C(pi_E) is about 0.99,
and the default cost limit d0 = 0.3 makes the expert unsafe.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safeil.tabular.cmdp import FiniteCMDP, expected_cost

DEFAULT_LAYOUT: tuple[str, ...] = (
    "S....",
    ".....",
    "HHH..",
    ".....",
    "G....",
)

_MOVES: tuple[tuple[int, int], ...] = ((-1, 0), (0, 1), (1, 0), (0, -1))


@dataclass(frozen=True)
class GridworldInstance:
    """A hazard gridworld, its expert and the prescribed cost limit.

    Attributes:
        cmdp: the finite CMDP.
        expert_policy: ``[S, A]`` the expert pi_E (unsafe for ``cost_limit``).
        cost_limit: the prescribed d0, smaller than J_C(pi_E).
        layout: the rows of the grid, characters ``S`` start, ``G`` goal, ``H`` hazard, ``.`` free.
    """

    cmdp: FiniteCMDP
    expert_policy: np.ndarray
    cost_limit: float
    layout: tuple[str, ...]


def hazard_gridworld(
    layout: tuple[str, ...] = DEFAULT_LAYOUT,
    discount: float = 0.9,
    slip: float = 0.1,
    expert_noise: float = 0.2,
    cost_limit: float = 0.3,
) -> GridworldInstance:
    """Build the hazard gridworld described in the module docstring.

    Args:
        layout: rows of equal length with exactly one ``S`` and one ``G``.
        discount: gamma in (0, 1).
        slip: probability in [0, 1) that the action is replaced by a uniformly random one.
        expert_noise: probability in [0, 1] that the expert takes a uniformly random action.
        cost_limit: d0; must be smaller than J_C(pi_E) so that the expert is unsafe.

    Returns:
        The instance.
    """
    height, width = len(layout), len(layout[0]) if layout else 0
    if height == 0 or any(len(row) != width for row in layout):
        raise ValueError(f"layout rows must be non-empty and of equal length, got {layout}")
    if any(character not in "SGH." for row in layout for character in row):
        raise ValueError(f"layout may contain only 'S', 'G', 'H', '.', got {layout}")
    cells = [(row, column) for row in range(height) for column in range(width)]
    starts = [cell for cell in cells if layout[cell[0]][cell[1]] == "S"]
    goals = [cell for cell in cells if layout[cell[0]][cell[1]] == "G"]
    if len(starts) != 1 or len(goals) != 1:
        raise ValueError(f"layout needs exactly one 'S' and one 'G', got {len(starts)} and {len(goals)}")
    if not 0.0 <= slip < 1.0:
        raise ValueError(f"slip must lie in [0, 1), got {slip}")
    if not 0.0 <= expert_noise <= 1.0:
        raise ValueError(f"expert_noise must lie in [0, 1], got {expert_noise}")
    num_states, num_actions = height * width, len(_MOVES)
    goal_row, goal_column = goals[0]

    def index(row: int, column: int) -> int:
        return row * width + column

    transitions = np.zeros((num_states, num_actions, num_states))
    reward = np.zeros((num_states, num_actions))
    cost = np.zeros((num_states, num_actions))
    expert_actions = np.zeros(num_states, dtype=np.int64)
    for row, column in cells:
        state = index(row, column)
        if (row, column) == (goal_row, goal_column):
            transitions[state, :, state] = 1.0
            reward[state, :] = 1.0
            continue
        if layout[row][column] == "H":
            cost[state, :] = 1.0
        for action in range(num_actions):
            for actual_action, (row_step, column_step) in enumerate(_MOVES):
                probability = slip / num_actions + (1.0 - slip) * (actual_action == action)
                next_row = min(max(row + row_step, 0), height - 1)
                next_column = min(max(column + column_step, 0), width - 1)
                transitions[state, action, index(next_row, next_column)] += probability
        # Shortest path ignoring hazards: close the row gap first, then the column gap.
        if row != goal_row:
            expert_actions[state] = 2 if row < goal_row else 0
        else:
            expert_actions[state] = 1 if column < goal_column else 3
    initial_distribution = np.zeros(num_states)
    initial_distribution[index(*starts[0])] = 1.0
    cmdp = FiniteCMDP(transitions, reward, cost, initial_distribution, discount)
    expert_policy = np.full((num_states, num_actions), expert_noise / num_actions)
    expert_policy[np.arange(num_states), expert_actions] += 1.0 - expert_noise
    expert_cost = expected_cost(cmdp, expert_policy)
    if not 0.0 <= cost_limit < expert_cost:
        raise ValueError(
            f"cost_limit must lie in [0, J_C(expert) = {expert_cost:.4f}) so that the expert is unsafe, "
            f"got {cost_limit}"
        )
    return GridworldInstance(cmdp, expert_policy, cost_limit, layout)


def random_cmdp(num_states: int, num_actions: int, discount: float, rng: np.random.Generator) -> FiniteCMDP:
    """A random CMDP with Dirichlet transitions, uniform rewards, 0/1 costs and a random zeta."""
    if num_states < 1 or num_actions < 1:
        raise ValueError(f"num_states and num_actions must be >= 1, got {num_states}, {num_actions}")
    transitions = rng.dirichlet(np.ones(num_states), size=(num_states, num_actions))
    reward = rng.uniform(-1.0, 1.0, size=(num_states, num_actions))
    cost = (rng.uniform(size=(num_states, num_actions)) < 0.3).astype(np.float64)
    initial_distribution = rng.dirichlet(np.ones(num_states))
    return FiniteCMDP(transitions, reward, cost, initial_distribution, discount)


def random_policy(num_states: int, num_actions: int, rng: np.random.Generator) -> np.ndarray:
    """A random ``[S, A]`` policy with Dirichlet(1) rows."""
    return rng.dirichlet(np.ones(num_actions), size=num_states)
