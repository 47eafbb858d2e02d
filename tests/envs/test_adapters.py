"""External environments through safeil.envs.adapters, with small stub environments."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from safeil.envs import SafeVectorEnv
from safeil.envs.adapters import ExternalVectorEnv


class CountingEnv(gym.Env[np.ndarray, np.ndarray]):
    """A 1-D walk: obs = [position, step]; reward = action; cost 1 when position > 1; 3-step episodes.

    ``six_tuple`` selects the Safety-Gymnasium step signature, else the cost goes to ``info["cost"]``.
    """

    def __init__(self, six_tuple: bool, episode_length: int = 3) -> None:
        self.six_tuple = six_tuple
        self.episode_length = episode_length
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.position = 0.0
        self.steps = 0
        self.seeds: list[int | None] = []

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.seeds.append(seed)
        self.position = 0.0 if seed is None else float(seed)
        self.steps = 0
        return np.array([self.position, 0.0], dtype=np.float32), {}

    def step(self, action: np.ndarray) -> Any:
        self.position += float(action[0])
        self.steps += 1
        observation = np.array([self.position, self.steps], dtype=np.float32)
        cost = float(self.position > 1.0)
        truncated = self.steps >= self.episode_length
        if self.six_tuple:
            return observation, float(action[0]), cost, False, truncated, {}
        return observation, float(action[0]), False, truncated, {"cost": cost}


@pytest.mark.parametrize("six_tuple", [True, False])
def test_adapter_follows_protocol_and_same_step_autoreset(six_tuple: bool) -> None:
    env = ExternalVectorEnv([lambda: CountingEnv(six_tuple)] * 2)
    assert isinstance(env, SafeVectorEnv)
    observations = env.reset_batch(seed=10)
    # Sub-env i is seeded with seed + i.
    np.testing.assert_array_equal(observations, [[10.0, 0.0], [11.0, 0.0]])
    assert observations.dtype == np.float64

    actions = np.array([[0.5], [-0.5]])
    first = env.step_batch(actions)
    np.testing.assert_array_equal(first.rewards, [0.5, -0.5])
    np.testing.assert_array_equal(first.costs, [1.0, 1.0])  # positions 10.5 and 10.5 are > 1
    np.testing.assert_array_equal(first.final_observations, first.observations)
    env.step_batch(actions)
    last = env.step_batch(actions)
    np.testing.assert_array_equal(last.truncated, [True, True])
    np.testing.assert_array_equal(last.terminated, [False, False])
    # The finished episode's last observation is kept; the returned one starts the next episode
    # (unseeded reset: position 0).
    np.testing.assert_allclose(last.final_observations, [[11.5, 3.0], [9.5, 3.0]])
    np.testing.assert_array_equal(last.observations, [[0.0, 0.0], [0.0, 0.0]])


def test_five_tuple_without_cost_key_names_the_problem() -> None:
    env = ExternalVectorEnv([lambda: CountingEnv(six_tuple=False)], cost_key="constraint")
    env.reset_batch(seed=0)
    with pytest.raises(KeyError, match="'constraint'"):
        env.step_batch(np.zeros((1, 1)))


def test_bad_actions_are_rejected() -> None:
    env = ExternalVectorEnv([lambda: CountingEnv(six_tuple=True)] * 2)
    env.reset_batch(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step_batch(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="sub-environment 1"):
        env.step_batch(np.array([[0.0], [np.nan]]))


def test_discrete_action_space_is_rejected() -> None:
    class DiscreteEnv(CountingEnv):
        def __init__(self) -> None:
            super().__init__(six_tuple=True)
            self.action_space = gym.spaces.Discrete(2)  # type: ignore[assignment]

    with pytest.raises(ValueError, match="continuous gymnasium Box"):
        ExternalVectorEnv([DiscreteEnv])
