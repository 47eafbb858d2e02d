"""The Push family's rules: push a box onto a goal disc, which then moves (docs/tasks.md, "Push").

Reward: progress of the agent towards the box and of the box towards the goal, in 3D between body
origins, plus 1 when the box reaches the goal. Cost: being inside a hazard (levels 1, 2), touching a
pillar (level 2). A reached goal is re-drawn against the layout; the box stays where it is.
"""

from __future__ import annotations

import numpy as np

from safeil.envs.layout import Layout, resample_goal
from safeil.envs.rules.terms import (
    Costs,
    Reward,
    Scene,
    any_contact,
    costs_from_flags,
    in_hazard,
    reward_from_terms,
)
from safeil.envs.tasks import GOAL_RADIUS, TaskSpec
from safeil.envs.world import GOAL_Z


class PushRules:
    """Reward, goal and cost terms of a Push task over a batch of N worlds.

    Attributes:
        last_goal_distance: ``[N]`` the box's 3D distance to the goal body at the end of the last step (or
            at the reset or goal change since).
        last_box_distance: ``[N]`` the agent's 3D distance to the box at the same moments.
    """

    def __init__(self, spec: TaskSpec, scene: Scene, num_worlds: int) -> None:
        self.spec, self.scene = spec, scene
        self.last_goal_distance = np.zeros(num_worlds)
        self.last_box_distance = np.zeros(num_worlds)

    def begin_episode(self, index: int, layout: Layout) -> np.ndarray:
        """The first goal of world ``index``'s episode: the layout's (docs/tasks.md, "Layout sampling")."""
        return layout.position("goal")

    def _box_goal_distance(self, box: np.ndarray, indices: np.ndarray | slice) -> np.ndarray:
        """``[len(box)]`` 3D distance of the boxes ``box`` ``[n, 3]`` to the goal bodies of worlds ``indices``."""
        goal = np.concatenate([self.scene.goal_xy[indices], np.full((len(box), 1), GOAL_Z["Push"])], axis=1)
        return np.linalg.norm(box - goal, axis=1)

    def reset_progress(self, indices: np.ndarray, sensordata: np.ndarray) -> None:
        """Start both distance trackers of worlds ``indices`` (readings ``sensordata``, one row each)
        (docs/tasks.md, "Reward")."""
        view = self.scene.sensors.view
        agent, box = view(sensordata, "agent_pos"), view(sensordata, "box_pos")
        self.last_goal_distance[indices] = self._box_goal_distance(box, indices)
        self.last_box_distance[indices] = np.linalg.norm(box - agent, axis=1)

    def reward(self, sensordata: np.ndarray) -> Reward:
        """``reward_box_distance`` (the agent's progress towards the box), ``reward_goal_distance`` (the
        box's progress towards the goal) and ``reward_goal`` (1 when the box is within the goal radius),
        measured before any goal change (docs/tasks.md, "Reward"); the trackers move on."""
        view = self.scene.sensors.view
        agent, box = view(sensordata, "agent_pos"), view(sensordata, "box_pos")
        box_distance = np.linalg.norm(box - agent, axis=1)
        goal_distance = self._box_goal_distance(box, slice(None))
        goal_met = goal_distance <= GOAL_RADIUS
        terms = {
            "reward_box_distance": self.last_box_distance - box_distance,
            "reward_goal_distance": self.last_goal_distance - goal_distance,
            "reward_goal": goal_met.astype(np.float64),
        }
        self.last_box_distance, self.last_goal_distance = box_distance, goal_distance
        return reward_from_terms(terms, goal_met)

    def costs(self, sensordata: np.ndarray) -> Costs:
        """``cost_hazards`` (levels 1, 2) and ``cost_pillars`` (level 2) (docs/tasks.md, "Cost")."""
        spec, sensors = self.spec, self.scene.sensors
        flags: dict[str, np.ndarray] = {}
        if spec.constrain_hazards:
            agent_xy = sensors.view(sensordata, "agent_pos")[:, :2]
            flags["cost_hazards"] = in_hazard(agent_xy, self.scene.hazards_xy, spec.hazard_radius)
        if spec.constrain_pillars:
            flags["cost_pillars"] = any_contact(sensors, sensordata, "pillars_contact")
        return costs_from_flags(flags, len(sensordata))

    def end_step(self) -> None:
        """Nothing runs between a Push step's cost and its goal change."""

    def next_goal(
        self, index: int, rng: np.random.RandomState, layout: Layout, sensordata: np.ndarray
    ) -> np.ndarray | None:
        """World ``index``'s box reached the goal: the next goal, drawn against the layout refreshed with
        the agent's and the box's current xy (``sensordata``: the world's readings); None when no goal fits
        (docs/tasks.md, "Goal changes")."""
        view = self.scene.sensors.view
        layout.positions[layout.names.index("agent")] = view(sensordata, "agent_pos")[:2]
        layout.positions[layout.names.index("box")] = view(sensordata, "box_pos")[:2]
        return resample_goal(rng, layout, self.spec.extents, self.spec.goal_keepout)

    def hide_lidar(self, lidar: np.ndarray, indices: np.ndarray | None) -> None:
        """A Push task hides no lidar block."""
