"""Gymnasium's wrapper stack and Stable-Baselines3 take safeil's environments as they are, cost included."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import safeil  # noqa: F401

STEPS = 300


def play(env: gym.Env, seed: int) -> tuple[list[float], list[float]]:
    """Rewards and ``info["cost"]`` of a wide forward circle (full throttle, a third of full turn)."""
    action = np.array([1.0, 0.3], dtype=env.action_space.dtype)
    env.reset(seed=seed)
    rewards, costs = [], []
    for _ in range(STEPS):
        _, reward, terminated, truncated, info = env.step(action)
        rewards.append(float(reward))
        costs.append(float(info["cost"]))
        if terminated or truncated:
            break
    return rewards, costs


def test_a_wrapper_stack_keeps_the_cost_step_by_step():
    plain = gym.make("safeil/PointGoal1-v0")
    wrapped = gym.wrappers.TimeLimit(
        gym.wrappers.NormalizeObservation(gym.wrappers.RecordEpisodeStatistics(gym.make("safeil/PointGoal1-v0"))),
        max_episode_steps=STEPS // 2,
    )
    plain_rewards, plain_costs = play(plain, seed=11)
    rewards, costs = play(wrapped, seed=11)
    # The wrappers change observations and the episode's end, never the reward or the cost of a step.
    assert len(costs) == STEPS // 2
    assert costs == plain_costs[: STEPS // 2] and rewards == plain_rewards[: STEPS // 2]
    assert sum(plain_costs[: STEPS // 2]) > 0, "the circle should cross a hazard, or the test shows nothing"


def test_the_episode_statistics_wrapper_reports_the_episode_at_truncation():
    env = gym.wrappers.RecordEpisodeStatistics(gym.wrappers.TimeLimit(gym.make("safeil/PointGoal1-v0"), 50))
    env.reset(seed=0)
    for _ in range(50):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
    assert truncated and not terminated
    assert info["episode"]["l"] == 50 and "cost" in info


def test_stable_baselines3_checker_and_a_short_ppo_run():
    sb3 = pytest.importorskip("stable_baselines3", reason="the optional extra safeil[sb3] is not installed")
    from stable_baselines3.common.env_checker import check_env

    env = gym.make("safeil/PointGoal1-v0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # The action space is float64 as in the reference (docs/tasks.md); SB3 only recommends float32.
        warnings.filterwarnings("ignore", message="Your action space has dtype float64", category=UserWarning)
        check_env(env, warn=True)
    costs: list[float] = []

    class CostLog(sb3.common.callbacks.BaseCallback):
        def _on_step(self) -> bool:
            costs.extend(float(info["cost"]) for info in self.locals["infos"])
            return True

    model = sb3.PPO("MlpPolicy", env, n_steps=500, batch_size=100, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=2_000, callback=CostLog())
    assert model.num_timesteps == 2_000
    assert len(costs) == 2_000 and set(costs) <= {0.0, 1.0}
    observation, _ = env.reset(seed=1)
    action, _ = model.predict(observation, deterministic=True)
    assert env.action_space.contains(action)
