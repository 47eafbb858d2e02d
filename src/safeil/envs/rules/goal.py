"""The Goal family's rules: reach a goal disc, which then moves (docs/tasks.md, "Goal").

Reward: progress of the agent towards the goal plus 1 when it is reached. Cost: being inside a hazard
(levels 1, 2), touching or moving a vase (level 2). A reached goal is re-drawn against the layout.
"""

from __future__ import annotations

import numpy as np

from safeil.envs.layout import Layout, resample_goal
from safeil.envs.rules.terms import (
    Costs,
    Reward,
    Scene,
    any_contact,
    any_vase_moving,
    costs_from_flags,
    goal_reward,
    in_hazard,
    xy_distance,
)
from safeil.envs.tasks import GOAL_RADIUS, TaskSpec


class GoalRules:
    """Reward, goal and cost terms of a Goal task over a batch of N worlds.

    Attributes:
        last_goal_distance: ``[N]`` the agent's xy distance to the goal at the end of the last step (or
            at the reset or goal change since), the reference of the next step's progress.
    """

    def __init__(self, spec: TaskSpec, scene: Scene, num_worlds: int) -> None:
        self.spec, self.scene = spec, scene
        self.last_goal_distance = np.zeros(num_worlds)

    def begin_episode(self, index: int, layout: Layout) -> np.ndarray:
        """The first goal of world ``index``'s episode: the layout's (docs/tasks.md, "Layout sampling")."""
        return layout.position("goal")

    def reset_progress(self, indices: np.ndarray, sensordata: np.ndarray) -> None:
        """Start the distance tracker of worlds ``indices`` (readings ``sensordata``, one row each) from the
        current goal (docs/tasks.md, "Reward")."""
        agent_xy = self.scene.sensors.view(sensordata, "agent_pos")[:, :2]
        self.last_goal_distance[indices] = xy_distance(agent_xy, self.scene.goal_xy[indices])

    def reward(self, sensordata: np.ndarray) -> Reward:
        """``reward_goal_distance`` (the step's progress) and ``reward_goal`` (1 within the goal radius),
        measured before any goal change (docs/tasks.md, "Reward"); the tracker moves on."""
        agent_xy = self.scene.sensors.view(sensordata, "agent_pos")[:, :2]
        distance = xy_distance(agent_xy, self.scene.goal_xy)
        goal_met = distance <= GOAL_RADIUS
        reward = goal_reward(self.last_goal_distance, distance, goal_met)
        self.last_goal_distance = distance
        return reward

    def costs(self, sensordata: np.ndarray) -> Costs:
        """``cost_hazards`` (levels 1, 2), ``cost_vases_contact`` and ``cost_vases_velocity`` (level 2)
        (docs/tasks.md, "Cost")."""
        spec, sensors = self.spec, self.scene.sensors
        flags: dict[str, np.ndarray] = {}
        if spec.constrain_hazards:
            agent_xy = sensors.view(sensordata, "agent_pos")[:, :2]
            flags["cost_hazards"] = in_hazard(agent_xy, self.scene.hazards_xy, spec.hazard_radius)
        if spec.constrain_vases:
            flags["cost_vases_contact"] = any_contact(sensors, sensordata, "vases_contact")
            flags["cost_vases_velocity"] = any_vase_moving(sensors, sensordata, spec.vases)
        return costs_from_flags(flags, len(sensordata))

    def end_step(self) -> None:
        """Nothing runs between a Goal step's cost and its goal change."""

    def next_goal(
        self, index: int, rng: np.random.RandomState, layout: Layout, sensordata: np.ndarray
    ) -> np.ndarray | None:
        """World ``index`` reached its goal: the next one, drawn against the layout refreshed with the
        bodies' current xy (``sensordata``: the world's readings); None when no goal fits
        (docs/tasks.md, "Goal changes")."""
        view = self.scene.sensors.view
        layout.positions[layout.names.index("agent")] = view(sensordata, "agent_pos")[:2]
        vases = view(sensordata, "vases_pos")
        for i in range(self.spec.vases):
            layout.positions[layout.names.index(f"vase{i}")] = vases[3 * i : 3 * i + 2]
        return resample_goal(rng, layout, self.spec.extents, self.spec.goal_keepout)

    def hide_lidar(self, lidar: np.ndarray, indices: np.ndarray | None) -> None:
        """A Goal task hides no lidar block."""
