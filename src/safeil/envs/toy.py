"""ToyGoal-v0: a tiny constrained navigation task with a known safe optimum, for testing learners.

A point in the plane starts near (-1, 0) and must reach a goal at (+1, 0); a circular hazard of
radius 0.35 centred at the origin lies on the straight line between them.

Actions (``[2]``, clipped to [-1, 1]): the velocity; the point moves by ``0.1 * action`` per step.

Observations (``[6 + padding]`` float64):

| index | meaning | unit |
| --- | --- | --- |
| 0-1 | position (x, y) | m |
| 2-3 | goal - position | m |
| 4-5 | hazard centre - position | m |
| 6-  | zeros (``observation_padding`` extra dims, to mimic a larger observation when profiling) | - |

Reward: ``distance_before - distance_after`` to the goal (as Safety Gym's goal reward), plus 1 on
reaching the goal (distance < 0.15). Cost: 1 while the position is strictly inside the hazard, else 0.

Episode end: ``terminated`` when the goal is reached; ``truncated`` after ``max_episode_steps`` (50).
With ``continue_on_goal=True`` the episode instead goes on, as Safety Gym's goal tasks do: reaching
the goal gives the +1 and puts the point back at a new start position, and only the time limit ends the
episode. Fixed-length episodes matter for adversarial imitation, whose positive per-step reward would
otherwise favour never reaching a terminal goal (the survival bias of GAIL's -log(1 - D) reward).

Known optimum: any path that reaches the goal collects the undiscounted return
``|start - goal| - 0.15 + 1`` (about 2.85); the straight path (19 steps) crosses the hazard for about
7 steps (cost 7), while the detour around it (about 21 steps) has cost 0. So under any cost limit
below 7 the safe optimum has return ~2.85 and cost 0, which a constrained learner should find.

Start positions are ``(-1, 0) + U(-0.1, 0.1)^2`` drawn from the sub-environment's own generator,
seeded with ``seed + i``; sub-environment i of a batch therefore equals a single environment seeded
with ``seed + i``.

Version history: v0 (initial).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from safeil.envs.protocol import VectorStep

GOAL = np.array([1.0, 0.0])
HAZARD_CENTRE = np.array([0.0, 0.0])
HAZARD_RADIUS = 0.35
GOAL_RADIUS = 0.15
STEP_SIZE = 0.1
START = np.array([-1.0, 0.0])
START_NOISE = 0.1


class ToyGoalVectorEnv:
    """``num_envs`` copies of ToyGoal-v0 with same-step autoreset (see ``safeil.envs.protocol``).

    Args:
        num_envs: batch size N.
        max_episode_steps: time limit (truncation).
        observation_padding: extra zero observation dimensions.
    """

    def __init__(
        self, num_envs: int, max_episode_steps: int = 50, observation_padding: int = 0, continue_on_goal: bool = False
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        if observation_padding < 0:
            raise ValueError(f"observation_padding must be >= 0, got {observation_padding}")
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.observation_padding = observation_padding
        self.continue_on_goal = continue_on_goal
        observation_dim = 6 + observation_padding
        self.single_observation_space: gym.spaces.Box = gym.spaces.Box(-np.inf, np.inf, (observation_dim,), np.float64)
        self.single_action_space: gym.spaces.Box = gym.spaces.Box(-1.0, 1.0, (2,), np.float64)
        self._generators = [np.random.default_rng(i) for i in range(num_envs)]
        self._positions = np.tile(START, (num_envs, 1))
        self._elapsed = np.zeros(num_envs, dtype=np.int64)

    def _observe(self, positions: np.ndarray) -> np.ndarray:
        parts = [positions, GOAL - positions, HAZARD_CENTRE - positions]
        if self.observation_padding:
            parts.append(np.zeros((positions.shape[0], self.observation_padding)))
        return np.concatenate(parts, axis=1)

    def _start_position(self, index: int) -> np.ndarray:
        return START + self._generators[index].uniform(-START_NOISE, START_NOISE, size=2)

    def reset_batch(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self._generators = [np.random.default_rng(seed + i) for i in range(self.num_envs)]
        self._positions = np.stack([self._start_position(i) for i in range(self.num_envs)])
        self._elapsed[:] = 0
        return self._observe(self._positions)

    def step_batch(self, actions: np.ndarray) -> VectorStep:
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {actions.shape}")
        distance_before = np.linalg.norm(GOAL - self._positions, axis=1)
        positions = self._positions + STEP_SIZE * np.clip(actions, -1.0, 1.0)
        distance_after = np.linalg.norm(GOAL - positions, axis=1)
        reached = distance_after < GOAL_RADIUS
        rewards = distance_before - distance_after + reached.astype(np.float64)
        costs = (np.linalg.norm(positions - HAZARD_CENTRE, axis=1) < HAZARD_RADIUS).astype(np.float64)
        self._elapsed += 1
        if self.continue_on_goal:
            for index in np.flatnonzero(reached):
                positions[index] = self._start_position(int(index))
            terminated = np.zeros(self.num_envs, dtype=bool)
        else:
            terminated = reached
        truncated = (self._elapsed >= self.max_episode_steps) & ~terminated
        final_observations = self._observe(positions)
        done = terminated | truncated
        for index in np.flatnonzero(done):
            positions[index] = self._start_position(int(index))
            self._elapsed[index] = 0
        self._positions = positions
        observations = self._observe(positions) if done.any() else final_observations.copy()
        return VectorStep(
            observations=observations,
            rewards=rewards,
            costs=costs,
            terminated=terminated,
            truncated=truncated,
            final_observations=final_observations,
        )

    def close(self) -> None:
        pass
