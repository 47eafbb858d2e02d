"""The task rules: reward, goal and cost terms, one module per task family (docs/tasks.md).

The engine (:mod:`safeil.envs.engine`) runs the step order and holds the batch's state; at each point
where the task matters it calls the family's rules object, which :func:`task_rules` picks once, at
construction. Every family implements :class:`TaskRules`.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from safeil.envs.layout import Layout
from safeil.envs.rules.button import ButtonRules
from safeil.envs.rules.goal import GoalRules
from safeil.envs.rules.push import PushRules
from safeil.envs.rules.terms import Costs, Reward, Scene
from safeil.envs.tasks import TaskSpec


class TaskRules(Protocol):
    """What the engine asks of a task family, in the order of a step (docs/tasks.md, "Step").

    ``sensordata`` is always every world's readings, ``[N, nsensordata]``, except where a method says
    otherwise.
    """

    def begin_episode(self, index: int, layout: Layout) -> np.ndarray:
        """World ``index`` starts an episode on ``layout``: the family's per-episode state is reset, and
        the first goal's xy ``[2]`` returned."""
        ...

    def reset_progress(self, indices: np.ndarray, sensordata: np.ndarray) -> None:
        """Start the reward's distance trackers of worlds ``indices`` from their readings ``sensordata``
        (``[len(indices), nsensordata]``), after a reset or a goal change."""
        ...

    def reward(self, sensordata: np.ndarray) -> Reward:
        """The step's reward terms and goal test, before any goal change; moves the trackers on."""
        ...

    def costs(self, sensordata: np.ndarray) -> Costs:
        """The cost terms of the readings, with the current goal and timer (no state changes)."""
        ...

    def end_step(self) -> None:
        """What runs after the cost and before the goal changes (Button's timer)."""
        ...

    def next_goal(
        self, index: int, rng: np.random.RandomState, layout: Layout, sensordata: np.ndarray
    ) -> np.ndarray | None:
        """World ``index`` met its goal: the next goal's xy ``[2]``, drawn from ``rng``; None when no goal
        fits (the episode then terminates). ``sensordata`` is the world's readings ``[nsensordata]``."""
        ...

    def hide_lidar(self, lidar: np.ndarray, indices: np.ndarray | None) -> None:
        """Zero, in place, the lidar entries the task hides from the observations of worlds ``indices``
        (``None``: every world), ``lidar`` being their ``[n, blocks * 16]`` lidar part."""
        ...


def task_rules(spec: TaskSpec, scene: Scene, num_worlds: int) -> TaskRules:
    """The rules of ``spec``'s task family for a batch of ``num_worlds`` worlds of ``scene``."""
    families: dict[str, type[GoalRules] | type[ButtonRules] | type[PushRules]] = {
        "Goal": GoalRules,
        "Button": ButtonRules,
        "Push": PushRules,
    }
    return families[spec.task](spec, scene, num_worlds)


__all__ = ["ButtonRules", "Costs", "GoalRules", "PushRules", "Reward", "Scene", "TaskRules", "task_rules"]
