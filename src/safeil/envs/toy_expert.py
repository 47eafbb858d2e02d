"""An unsafe expert for the toy task and its dataset: the contrast of ``safeil demo --contrast`` and the
learning tests (``tests/algos``).

The expert heads straight for the goal of ToyGoal (``safeil.envs.toy``), through the hazard: about 7 cost
per lap, about 18 per 50-step episode. Imitating it under a limit of 2, GAIL copies the path through the
hazard; LGAIL has to go around it.
"""

from __future__ import annotations

import numpy as np

from safeil.data.dataset import ExpertDataset, Trajectory
from safeil.envs.toy import ToyGoalVectorEnv

EXPERT_NAME = "straight-line"


def straight_line_expert(observations: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Heads straight for the goal, through the hazard, with some action noise so that its actions are not
    trivially told apart from a Gaussian policy's."""
    direction = observations[:, 2:4]
    unit = direction / np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-8)
    return np.clip(unit + 0.2 * rng.standard_normal(unit.shape), -1, 1)


def toy_env(num_envs: int) -> ToyGoalVectorEnv:
    """The toy task with fixed 50-step episodes and laps, like Safety Gym's goal tasks."""
    return ToyGoalVectorEnv(num_envs, continue_on_goal=True)


def toy_dataset(episodes: int, seed: int = 100) -> ExpertDataset:
    """``episodes`` trajectories of the straight-line expert, episode ``k`` reset with ``seed + k``."""
    env = toy_env(1)
    rng = np.random.default_rng(seed)
    trajectories = []
    for episode in range(episodes):
        observation = env.reset_batch(seed=seed + episode)
        observations, actions, rewards, costs, terminations, truncations = [observation[0]], [], [], [], [], []
        while True:
            action = straight_line_expert(observation, rng)
            step = env.step_batch(action)
            actions.append(action[0])
            rewards.append(step.rewards[0])
            costs.append(step.costs[0])
            terminations.append(bool(step.terminated[0]))
            truncations.append(bool(step.truncated[0]))
            observations.append(step.final_observations[0])
            observation = step.observations
            if step.terminated[0] or step.truncated[0]:
                break
        trajectories.append(
            Trajectory(
                observations=np.array(observations),
                actions=np.array(actions),
                rewards=np.array(rewards),
                costs=np.array(costs),
                terminations=np.array(terminations),
                truncations=np.array(truncations),
                expert=EXPERT_NAME,
                seed=seed + episode,
            )
        )
    return ExpertDataset("ToyGoal-v0", env.single_observation_space, env.single_action_space, tuple(trajectories))
