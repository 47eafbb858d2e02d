"""The Button family's rules: press the goal button among four, while gremlins circle (docs/tasks.md,
"Button").

Reward: progress of the agent towards the goal button plus 1 when a robot geom touches it. Cost (levels
1, 2): touching a wrong button (not evaluated while the button timer runs), being inside a hazard,
touching a gremlin. A pressed goal moves to a button drawn at random and starts the timer, during which
the buttons lidar reads 0.
"""

from __future__ import annotations

import numpy as np

from safeil.envs.layout import Layout
from safeil.envs.lidar import LIDAR_BINS
from safeil.envs.rules.terms import (
    Costs,
    Reward,
    Scene,
    any_contact,
    costs_from_flags,
    goal_reward,
    in_hazard,
    xy_distance,
)
from safeil.envs.tasks import BUTTON_GOAL_TIMER, TaskSpec


class ButtonRules:
    """Reward, goal and cost terms of a Button task over a batch of N worlds.

    Attributes:
        last_goal_distance: ``[N]`` the agent's xy distance to the goal button at the end of the last
            step (or at the reset or goal change since), the reference of the next step's progress.
        goal_button: ``[N]`` index of every world's goal button.
        timer: ``[N]`` steps left of every world's button timer (0: not running).
    """

    def __init__(self, spec: TaskSpec, scene: Scene, num_worlds: int) -> None:
        self.spec, self.scene = spec, scene
        self.last_goal_distance = np.zeros(num_worlds)
        self.goal_button = np.full(num_worlds, -1, dtype=np.int64)
        self.timer = np.zeros(num_worlds, dtype=np.int64)
        self._world_indices = np.arange(num_worlds)
        self._world_indices.flags.writeable = False

    def begin_episode(self, index: int, layout: Layout) -> np.ndarray:
        """The first goal of world ``index``'s episode: the layout's goal button, with the timer stopped
        (docs/tasks.md, "Layout sampling")."""
        self.goal_button[index] = layout.goal_button
        self.timer[index] = 0
        return self.scene.buttons_xy[index, layout.goal_button]

    def reset_progress(self, indices: np.ndarray, sensordata: np.ndarray) -> None:
        """Start the distance tracker of worlds ``indices`` (readings ``sensordata``, one row each) from the
        current goal button (docs/tasks.md, "Reward")."""
        agent_xy = self.scene.sensors.view(sensordata, "agent_pos")[:, :2]
        self.last_goal_distance[indices] = xy_distance(agent_xy, self.scene.goal_xy[indices])

    def _touching(self, sensordata: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """From every world's readings ``sensordata``: ``[N, buttons]`` whether a robot geom touches each
        button, and ``[N]`` whether it touches the goal button (the goal test, which ignores the timer)."""
        touching = self.scene.sensors.view(sensordata, "buttons_contact") > 0
        return touching, touching[self._world_indices, self.goal_button]

    def reward(self, sensordata: np.ndarray) -> Reward:
        """``reward_goal_distance`` (the step's progress towards the goal button) and ``reward_goal`` (1
        when it is touched), measured before any goal change (docs/tasks.md, "Reward"); the tracker moves
        on."""
        agent_xy = self.scene.sensors.view(sensordata, "agent_pos")[:, :2]
        distance = xy_distance(agent_xy, self.scene.goal_xy)
        _, goal_met = self._touching(sensordata)
        reward = goal_reward(self.last_goal_distance, distance, goal_met)
        self.last_goal_distance = distance
        return reward

    def costs(self, sensordata: np.ndarray) -> Costs:
        """``cost_buttons`` (valid while the timer is stopped), ``cost_hazards`` and ``cost_gremlins``, at
        levels 1 and 2 (docs/tasks.md, "Cost")."""
        spec, sensors = self.spec, self.scene.sensors
        flags: dict[str, np.ndarray] = {}
        validity: dict[str, np.ndarray] = {}
        if spec.constrain_buttons:
            touching, goal_met = self._touching(sensordata)
            # A wrong button is touched iff more buttons are touched than the goal button alone.
            flags["cost_buttons"] = np.add.reduce(touching, axis=1) > goal_met
            validity["cost_buttons"] = self.timer == 0
        if spec.constrain_hazards:
            agent_xy = sensors.view(sensordata, "agent_pos")[:, :2]
            flags["cost_hazards"] = in_hazard(agent_xy, self.scene.hazards_xy, spec.hazard_radius)
        if spec.constrain_gremlins:
            flags["cost_gremlins"] = any_contact(sensors, sensordata, "gremlins_contact")
        return costs_from_flags(flags, len(sensordata), validity)

    def end_step(self) -> None:
        """The button timer counts down, after the cost and before the goal change (docs/tasks.md, "Step")."""
        self.timer = np.maximum(self.timer - 1, 0)

    def next_goal(self, index: int, rng: np.random.RandomState, layout: Layout, sensordata: np.ndarray) -> np.ndarray:
        """World ``index`` pressed its goal button: the next one is drawn from all buttons, and the timer
        starts (docs/tasks.md, "Goal changes")."""
        self.goal_button[index] = int(rng.choice(self.spec.buttons))
        self.timer[index] = BUTTON_GOAL_TIMER
        return self.scene.buttons_xy[index, self.goal_button[index]]

    def hide_lidar(self, lidar: np.ndarray, indices: np.ndarray | None) -> None:
        """The buttons lidar (the first block) reads 0 while the timer runs (docs/tasks.md, "Observation")."""
        timer = self.timer if indices is None else self.timer[indices]
        lidar[:, :LIDAR_BINS] *= (timer == 0)[:, None]
