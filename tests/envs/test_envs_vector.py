"""Determinism, batch/single equivalence, same-step autoreset and bad input (spec 8; safeil.envs.vector
and safeil.envs.protocol docstrings)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import safeil  # noqa: F401
import safeil.envs
from safeil.envs.single import SafetyNavEnv
from safeil.envs.vector import SafetyNavVectorEnv


def rollout_single(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for action in actions:
        obs, *_ = env.step(action)
        out.append(obs)
    return np.array(out)


def test_same_seed_same_actions_bit_identical_single():
    env = gym.make("safeil/PointButton1-v0")
    actions = np.random.default_rng(0).uniform(-1, 1, (200, 2))
    first = rollout_single(env, 5, actions)
    second = rollout_single(env, 5, actions)
    np.testing.assert_array_equal(first, second)
    other = rollout_single(env, 6, actions)
    assert not np.array_equal(first[0], other[0])
    env.close()


def test_same_seed_same_actions_bit_identical_vector():
    env = SafetyNavVectorEnv("Doggo", "Goal", 1, num_envs=2)
    actions = np.random.default_rng(1).uniform(-1, 1, (200, 2, 12))
    runs = []
    for _ in range(2):
        observations = [env.reset(seed=9)[0]]
        for action in actions:
            observations.append(env.step(action)[0])
        runs.append(np.array(observations))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0][:, 0], runs[0][:, 1])  # sub-envs seeded 9 and 10 differ
    env.close()


def test_unseeded_resets_differ():
    env = gym.make("safeil/PointGoal1-v0")
    first, _ = env.reset()
    second, _ = env.reset()
    assert not np.array_equal(first, second)
    other = gym.make("safeil/PointGoal1-v0")
    assert not np.array_equal(other.reset()[0], first)
    env.close()
    other.close()


@pytest.mark.parametrize(("robot", "task", "level"), [("Point", "Goal", 1), ("Point", "Button", 1)])
def test_sub_env_i_equals_single_env_seeded_s_plus_i(robot, task, level):
    """Over 300 random steps with 50-step episodes (5 autoresets), bit for bit."""
    num_envs, seed, steps, limit = 3, 40, 300, 50
    rng = np.random.default_rng(2)
    actions = rng.uniform(-1, 1, (steps, num_envs, 2))
    vector = SafetyNavVectorEnv(robot, task, level, num_envs=num_envs, max_episode_steps=limit)
    observations, _ = vector.reset(seed=seed)
    batch = {"obs": [observations], "final": [], "reward": [], "cost": [], "truncated": []}
    for action in actions:
        observations, rewards, _, truncated, info = vector.step(action)
        batch["obs"].append(observations.copy())
        batch["final"].append(info["final_obs"].copy())
        batch["reward"].append(rewards.copy())
        batch["cost"].append(info["cost"].copy())
        batch["truncated"].append(truncated.copy())
    vector.close()
    for index in range(num_envs):
        single = SafetyNavEnv(robot, task, level, max_episode_steps=limit)
        obs, _ = single.reset(seed=seed + index)
        np.testing.assert_array_equal(obs, batch["obs"][0][index])
        for step, action in enumerate(actions[:, index]):
            final, reward, _, truncated, info = single.step(action)
            assert reward == batch["reward"][step][index]
            assert info["cost"] == batch["cost"][step][index]
            assert truncated == batch["truncated"][step][index] == ((step + 1) % limit == 0)
            np.testing.assert_array_equal(final, batch["final"][step][index], err_msg=f"env {index} step {step}")
            if truncated:
                obs, _ = single.reset()
            else:
                obs = final
            np.testing.assert_array_equal(obs, batch["obs"][step + 1][index], err_msg=f"env {index} step {step}")
        single.close()


def test_autoreset_same_step_semantics():
    limit = 5
    vector = SafetyNavVectorEnv("Point", "Goal", 1, num_envs=2, max_episode_steps=limit)
    single = SafetyNavEnv("Point", "Goal", 1, max_episode_steps=limit)
    actions = np.random.default_rng(3).uniform(-1, 1, (limit, 2, 2))
    vector.reset_batch(seed=0)
    single.reset(seed=0)
    for step, action in enumerate(actions):
        result = vector.step_batch(action)
        expected_last, reward, _, truncated, info = single.step(action[0])
        assert result.rewards[0] == reward and result.costs[0] == info["cost"]
        if step < limit - 1:
            assert not result.truncated.any()
            np.testing.assert_array_equal(result.final_observations, result.observations)
    # At truncation: obs is the next episode's first obs, final_observations the last one.
    assert result.truncated.all() and not result.terminated.any()
    np.testing.assert_array_equal(result.final_observations[0], expected_last)
    first_of_next, _ = single.reset()
    np.testing.assert_array_equal(result.observations[0], first_of_next)
    assert not np.array_equal(result.observations[0], result.final_observations[0])
    # The new episode runs from its first observation: its step counter restarted.
    for _ in range(limit - 1):
        result = vector.step_batch(np.zeros((2, 2)))
        assert not result.truncated.any()
    vector.close()
    single.close()


def test_gymnasium_step_info_final_obs():
    vector = gym.make_vec(
        "safeil/PointGoal0-v0", num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=3
    )
    vector.reset(seed=1)
    for _ in range(2):
        obs, _, _, truncated, info = vector.step(np.zeros((2, 2)))
        assert not truncated.any() and not info["_final_obs"].any()
        np.testing.assert_array_equal(info["final_obs"], obs)
    last_before = obs.copy()
    obs, _, _, truncated, info = vector.step(np.zeros((2, 2)))
    assert truncated.all() and info["_final_obs"].all()
    assert info["final_obs"].shape == obs.shape and info["final_obs"].dtype == np.float64
    # Zero action from rest: the last obs of the old episode equals the previous one.
    np.testing.assert_allclose(info["final_obs"], last_before, atol=1e-9)
    assert not np.allclose(obs, last_before)
    vector.close()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_names_sub_env(bad):
    vector = safeil.envs.make_vector("PointGoal1-v0", 3)
    vector.reset_batch(seed=0)
    actions = np.zeros((3, 2))
    actions[2, 1] = bad
    with pytest.raises(ValueError, match="sub-environment 2"):
        vector.step_batch(actions)
    single = gym.make("safeil/PointGoal1-v0")
    single.reset(seed=0)
    with pytest.raises(ValueError, match="sub-environment 0"):
        single.step(np.array([0.0, bad]))
    vector.close()
    single.close()


def test_wrong_shape_raises():
    vector = safeil.envs.make_vector("PointGoal1-v0", 3)
    vector.reset_batch(seed=0)
    for shape in [(3,), (2, 2), (3, 3), (3, 2, 1)]:
        with pytest.raises(ValueError, match="shape"):
            vector.step_batch(np.zeros(shape))
    single = gym.make("safeil/DoggoGoal1-v0")
    single.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        single.step(np.zeros(2))
    vector.close()
    single.close()


def test_out_of_range_actions_are_clipped_and_counted():
    raw = SafetyNavEnv("Car", "Goal", 1)
    clipped = SafetyNavEnv("Car", "Goal", 1)
    raw.reset(seed=3)
    clipped.reset(seed=3)
    for action, count in [((5.0, -7.0), 2), ((0.5, 1.5), 1), ((0.2, -1.0), 0), ((-1.0001, 0.0), 1)]:
        action = np.array(action)
        obs_raw, reward_raw, *_, info_raw = raw.step(action)
        obs_clipped, reward_clipped, *_, info_clipped = clipped.step(np.clip(action, -1, 1))
        assert info_raw["action_clipped"] == count
        assert info_clipped["action_clipped"] == 0
        np.testing.assert_array_equal(obs_raw, obs_clipped)
        assert reward_raw == reward_clipped
    vector = SafetyNavVectorEnv("Point", "Goal", 0, num_envs=2)
    vector.reset(seed=0)
    _, _, _, _, info = vector.step(np.array([[2.0, 0.0], [0.0, 0.0]]))
    np.testing.assert_array_equal(info["action_clipped"], [1, 0])
    raw.close()
    clipped.close()
    vector.close()


def test_unknown_ids_list_close_matches():
    with pytest.raises(ValueError, match="PointGoal1-v0"):
        safeil.envs.make_vector("PointGoal3-v0", 2)
    with pytest.raises(ValueError, match="PointGoal1-v0"):
        safeil.envs.make("PointGoa1-v0")
    # gymnasium's own registry error for the namespaced id also points to the right name.
    with pytest.raises(gym.error.Error, match="PointGoal1"):
        gym.make("safeil/PointGoa1-v0")


@pytest.mark.parametrize("poison", [1e10, np.nan])
def test_physics_instability_truncates_only_that_sub_env(poison):
    seed, steps = 12, 6
    actions = np.random.default_rng(4).uniform(-1, 1, (steps, 3, 2))
    clean = SafetyNavVectorEnv("Point", "Goal", 1, num_envs=3)
    clean.reset(seed=seed)
    clean_obs = [clean.step(action)[0].copy() for action in actions]
    clean.close()

    vector = SafetyNavVectorEnv("Point", "Goal", 1, num_envs=3)
    vector.reset(seed=seed)
    for step, action in enumerate(actions):
        if step == 2:
            vector.physics_data(1).qvel[:] = poison
        obs, rewards, terminated, truncated, info = vector.step(action)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(info["final_obs"]))
        assert np.all(np.isfinite(rewards)) and np.all(np.isfinite(info["cost"]))
        for index in (0, 2):
            np.testing.assert_array_equal(obs[index], clean_obs[step][index])
        if step == 2:
            np.testing.assert_array_equal(info["physics_error"], [False, True, False])
            np.testing.assert_array_equal(truncated, [False, True, False])
            assert not terminated.any()
            # The blown-up step earns and costs nothing, whatever its readings were.
            assert rewards[1] == 0.0 and info["cost"][1] == 0.0
            assert all(info[name][1] == 0.0 for name in info if name.startswith("reward_"))
        else:
            assert not info["physics_error"].any() and not truncated.any()
    # Sub-env 1 was reset: it runs on, finite, from a fresh layout.
    assert np.all(np.isfinite(vector.physics_data(1).qpos))
    vector.close()


def test_physics_instability_single_env():
    env = gym.make("safeil/PointGoal1-v0")
    env.reset(seed=0)
    env.unwrapped.engine.datas[0].qvel[:] = 1e10
    obs, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert info["physics_error"] is True and truncated and not terminated
    assert np.all(np.isfinite(obs)) and reward == 0.0 and info["cost"] == 0.0
    env.close()


@pytest.mark.parametrize("task", [("Point", "Goal", 1), ("Car", "Button", 1), ("Doggo", "Push", 2)])
def test_stepping_before_reset_needs_a_reset(task):
    vector = SafetyNavVectorEnv(*task, num_envs=2)
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        vector.step(np.zeros((2, vector.engine.action_size)))
    vector.reset(seed=0)
    vector.step(np.zeros((2, vector.engine.action_size)))
    vector.close()


def test_action_dtypes_follow_gymnasium_box():
    vector = SafetyNavVectorEnv("Point", "Goal", 1, num_envs=2)
    vector.reset(seed=0)
    with pytest.raises(ValueError, match="got complex128"):
        vector.step(np.zeros((2, 2), dtype=np.complex128))
    with pytest.raises(ValueError, match="got <U1"):
        vector.step(np.full((2, 2), "1"))
    vector.step(np.ones((2, 2), dtype=np.int64))  # integers cast safely, as Box.contains allows
    assert vector.single_action_space.contains(np.ones(2, dtype=np.int64).astype(np.float64))
    assert not vector.single_action_space.contains(np.ones(2, dtype=np.complex128))
    vector.close()
