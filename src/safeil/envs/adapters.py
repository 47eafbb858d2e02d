"""Adapters: any external cost-reporting environment as a :class:`~safeil.envs.SafeVectorEnv`.

Two kinds of single environments are accepted, detected per call from what ``step`` returns:

- Safety-Gymnasium style: ``step`` returns the 6-tuple ``(obs, reward, cost, terminated, truncated, info)``;
- Gymnasium style: ``step`` returns the 5-tuple and reports the cost as ``info[cost_key]`` (default
  ``"cost"``).

``ExternalVectorEnv`` steps ``num_envs`` such environments one after the other, with the same
same-step autoreset and seeding rules as safeil's own vector env (sub-env i is reset with seed + i;
see ``safeil.envs.protocol``), so every learner in safeil runs on them unchanged. Observations must be
``Box`` spaces (flattened to float64), actions continuous ``Box``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from safeil.envs.protocol import VectorStep
from safeil.envs.vector import sub_seeds, validate_actions


class ExternalVectorEnv:
    """``num_envs`` external single environments behind the :class:`SafeVectorEnv` protocol.

    Args:
        env_fns: one constructor per sub-environment.
        cost_key: info key holding the per-step cost for 5-tuple environments.
    """

    def __init__(self, env_fns: Sequence[Callable[[], Any]], cost_key: str = "cost") -> None:
        if len(env_fns) == 0:
            raise ValueError("env_fns must hold at least one environment constructor")
        self.envs = [make() for make in env_fns]
        self.num_envs = len(self.envs)
        self.cost_key = cost_key
        first = self.envs[0]
        observation_space = first.observation_space
        action_space = first.action_space
        if not isinstance(observation_space, gym.spaces.Box):
            raise ValueError(f"observation space must be a gymnasium Box, got {observation_space}")
        if not isinstance(action_space, gym.spaces.Box):
            raise ValueError(f"action space must be a continuous gymnasium Box, got {action_space}")
        self.single_observation_space = gym.spaces.Box(
            low=np.asarray(observation_space.low, dtype=np.float64).ravel(),
            high=np.asarray(observation_space.high, dtype=np.float64).ravel(),
            dtype=np.float64,
        )
        self.single_action_space = gym.spaces.Box(
            low=np.asarray(action_space.low, dtype=np.float64).ravel(),
            high=np.asarray(action_space.high, dtype=np.float64).ravel(),
            dtype=np.float64,
        )
        for index, env in enumerate(self.envs[1:], start=1):
            if env.observation_space.shape != observation_space.shape or env.action_space.shape != action_space.shape:
                raise ValueError(f"sub-environment {index} has different spaces than sub-environment 0")
        self._action_shape = action_space.shape

    def _flatten(self, observation: Any) -> np.ndarray:
        return np.asarray(observation, dtype=np.float64).ravel()

    def reset_batch(self, seed: int | Sequence[int | None] | None = None) -> np.ndarray:
        observations = []
        for env, value in zip(self.envs, sub_seeds(seed, self.num_envs), strict=True):
            observation, _ = env.reset(seed=value)
            observations.append(self._flatten(observation))
        return np.stack(observations)

    def _step_one(self, index: int, action: np.ndarray) -> tuple[np.ndarray, float, float, bool, bool]:
        result = self.envs[index].step(action.reshape(self._action_shape))
        if len(result) == 6:
            observation, reward, cost, terminated, truncated, _info = result
        elif len(result) == 5:
            observation, reward, terminated, truncated, info = result
            if self.cost_key not in info:
                raise KeyError(
                    f"sub-environment {index} returned a 5-tuple whose info has no {self.cost_key!r} key "
                    f"(keys: {sorted(info)}); pass cost_key=... or use an environment that reports a cost"
                )
            cost = info[self.cost_key]
        else:
            raise ValueError(f"sub-environment {index}: step returned {len(result)} values, expected 5 or 6")
        return self._flatten(observation), float(reward), float(cost), bool(terminated), bool(truncated)

    def step_batch(self, actions: np.ndarray) -> VectorStep:
        checked = validate_actions(actions, self.num_envs, self.single_action_space.shape[0])
        observations = np.empty((self.num_envs, self.single_observation_space.shape[0]))
        final_observations = np.empty_like(observations)
        rewards = np.empty(self.num_envs)
        costs = np.empty(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        for index in range(self.num_envs):
            observation, rewards[index], costs[index], terminated[index], truncated[index] = self._step_one(
                index, checked[index]
            )
            final_observations[index] = observation
            if terminated[index] or truncated[index]:
                observation, _ = self.envs[index].reset()
                observation = self._flatten(observation)
            observations[index] = observation
        return VectorStep(
            observations=observations,
            rewards=rewards,
            costs=costs,
            terminated=terminated,
            truncated=truncated,
            final_observations=final_observations,
        )

    def close(self) -> None:
        for env in self.envs:
            env.close()


def make_external_vector(env_id: str, num_envs: int, cost_key: str = "cost", **kwargs: Any) -> ExternalVectorEnv:
    """Vectorise an external environment by id.

    ``"module:EnvId"`` imports ``module`` first; ``"safety_gymnasium:SafetyPointGoal1-v0"`` uses
    ``safety_gymnasium.make`` (6-tuple steps); any other id goes through ``gymnasium.make``.
    """
    module_name, _, name = env_id.rpartition(":")
    if module_name == "safety_gymnasium":
        module = importlib.import_module("safety_gymnasium")
        return ExternalVectorEnv([lambda: module.make(name, **kwargs)] * num_envs, cost_key)
    if module_name:
        importlib.import_module(module_name)
    return ExternalVectorEnv([lambda: gym.make(name, **kwargs)] * num_envs, cost_key)
