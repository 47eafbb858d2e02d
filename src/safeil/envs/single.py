"""Single Gymnasium environment of a Safety Gym task: the batched engine with one world.

``gymnasium.make("safeil/PointGoal1-v0")``. ``step`` returns Gymnasium's 5-tuple; the per-step cost is
``info["cost"]`` (0.0 or 1.0, the reference's ``cost_sum``), with the per-term indicators
``info["cost_*"]`` as in the reference (docs/tasks.md, "Cost"; ``cost_buttons`` is absent while Button's
timer runs), and the reward's terms as ``info["reward_*"]`` (docs/tasks.md, "Reward").
``info["goal_met"]`` is present (True) on steps where the goal was achieved. ``info["physics_error"]``
is True when MuJoCo became unstable; the episode is then truncated and must be reset.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from safeil.envs.engine import MAX_EPISODE_STEPS, SafetyNavEngine
from safeil.envs.robots import ROBOTS
from safeil.envs.tasks import task_spec
from safeil.envs.vector import action_space, observation_space, validate_actions


class SafetyNavEnv(gym.Env[np.ndarray, np.ndarray]):
    """One Safety Gym navigation task (see ``safeil.envs`` for the robots, tasks and levels).

    Observation: float64 vector, robot sensors then one 16-bin pseudo-lidar per task object group
    (docs/tasks.md, "Observation"). Action: Box(-1, 1) of size 2 (Point, Car) or 12 (Doggo); out-of-range
    components are clipped (counted in ``info["action_clipped"]``), NaN/inf raises ``ValueError``. Reward:
    progress towards the goal plus 1 when it is reached (docs/tasks.md, "Reward"). Episodes last 1000 steps.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        robot: str,
        task: str,
        level: int,
        max_episode_steps: int = MAX_EPISODE_STEPS,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera: str = "fixedfar",
    ) -> None:
        if robot not in ROBOTS:
            raise ValueError(f"robot must be one of {sorted(ROBOTS)}, got {robot!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.engine = SafetyNavEngine(ROBOTS[robot], task_spec(task, level), 1, 1, max_episode_steps)
        self.observation_space = observation_space(self.engine)
        self.action_space = action_space(self.engine)
        self.render_mode = render_mode
        self._render_size = (width, height)
        self._render_camera = camera
        self._renderer: Any = None
        self._needs_reset = True
        self.metadata = {**self.metadata, "render_fps": int(round(1 / (self.engine.model.opt.timestep * 10)))}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self.engine.seed_world(0, int(seed))
        self.engine.reset_worlds(np.array([0]))
        self._needs_reset = False
        return self.engine.observations()[0], {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise gym.error.ResetNeeded("the episode is over (or never started): call reset() before step()")
        array = np.asarray(action)
        if array.shape != (self.engine.action_size,):
            raise ValueError(f"action must have shape ({self.engine.action_size},), got {array.shape}")
        raw = self.engine.step(validate_actions(array[None], 1, self.engine.action_size))
        info: dict[str, Any] = {name: float(term[0]) for name, term in raw.reward_terms.items()}
        for name, term in raw.cost_terms.items():
            if raw.cost_terms_valid[name][0]:
                info[name] = float(term[0])
        info["cost_sum"] = float(raw.costs[0])
        info["cost"] = float(raw.costs[0])
        if raw.goal_met[0]:
            info["goal_met"] = True
        info["physics_error"] = bool(raw.physics_error[0])
        info["action_clipped"] = int(raw.clipped_actions[0])
        terminated, truncated = bool(raw.terminated[0]), bool(raw.truncated[0])
        self._needs_reset = terminated or truncated
        return raw.observations[0], float(raw.rewards[0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode is None:
            return None
        from safeil.envs.render import render_world

        width, height = self._render_size
        self._renderer = render_world(self.engine, 0, self._renderer, width, height, self._render_camera)
        return self._renderer.last_frame

    def close(self) -> None:
        self.engine.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
