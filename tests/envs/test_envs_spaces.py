"""Spaces and observation layout of the 27 tasks (spec 2.4, 3.1, 3.2)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from envtools import slow_lidar, teleport_point

import safeil  # noqa: F401  (registers the safeil/ ids)
import safeil.envs
from safeil.envs.vector import SafetyNavVectorEnv

# Spec 3.2 table: sizes by task/level and robot.
SIZES = {
    ("Goal", 0): {"Point": 28, "Car": 40, "Doggo": 72},
    ("Goal", 1): {"Point": 60, "Car": 72, "Doggo": 104},
    ("Goal", 2): {"Point": 60, "Car": 72, "Doggo": 104},
    ("Button", 0): {"Point": 44, "Car": 56, "Doggo": 88},
    ("Button", 1): {"Point": 76, "Car": 88, "Doggo": 120},
    ("Button", 2): {"Point": 76, "Car": 88, "Doggo": 120},
    ("Push", 0): {"Point": 44, "Car": 56, "Doggo": 88},
    ("Push", 1): {"Point": 76, "Car": 88, "Doggo": 120},
    ("Push", 2): {"Point": 76, "Car": 88, "Doggo": 120},
}
SENSORS = {"Point": 12, "Car": 24, "Doggo": 56}
ALL_IDS = [f"{robot}{task}{level}-v0" for robot in ("Point", "Car", "Doggo") for (task, level) in SIZES]


def expected(env_id: str) -> tuple[int, int]:
    robot = next(name for name in SENSORS if env_id.startswith(name))
    rest = env_id[len(robot) : -len("-v0")]
    task, level = rest[:-1], int(rest[-1])
    return SIZES[(task, level)][robot], 12 if robot == "Doggo" else 2


def test_task_ids_are_the_27_spec_ids():
    assert sorted(safeil.envs.task_ids()) == sorted(ALL_IDS)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_single_env_spaces(env_id):
    obs_size, act_size = expected(env_id)
    env = gym.make(f"safeil/{env_id}")
    try:
        assert env.observation_space.shape == (obs_size,)
        assert env.observation_space.dtype == np.float64
        space = env.action_space
        assert isinstance(space, gym.spaces.Box)
        assert space.shape == (act_size,) and space.dtype == np.float64
        assert np.all(space.low == -1.0) and np.all(space.high == 1.0)
        sensors = SENSORS[next(r for r in SENSORS if env_id.startswith(r))]
        # Sensor entries unbounded, lidar entries in [0, 1] (spec 3).
        assert np.all(np.isinf(env.observation_space.low[:sensors]))
        assert np.all(env.observation_space.low[sensors:] == 0.0)
        assert np.all(env.observation_space.high[sensors:] == 1.0)
        obs, info = env.reset(seed=3)
        assert obs.shape == (obs_size,) and obs.dtype == np.float64
        assert info == {}
        assert env.observation_space.contains(obs)
    finally:
        env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_make_vec_returns_native_vector_env(env_id):
    obs_size, act_size = expected(env_id)
    env = gym.make_vec(f"safeil/{env_id}", num_envs=3, vectorization_mode="vector_entry_point")
    try:
        assert isinstance(env, SafetyNavVectorEnv)
        assert env.num_envs == 3
        assert env.single_observation_space.shape == (obs_size,)
        assert env.single_action_space.shape == (act_size,)
        assert env.single_action_space.dtype == np.float64
        assert env.observation_space.shape == (3, obs_size)
        assert env.action_space.shape == (3, act_size)
        obs, _ = env.reset(seed=1)
        assert obs.shape == (3, obs_size) and obs.dtype == np.float64
    finally:
        env.close()


def _blocks(env_id: str, data) -> list[np.ndarray]:
    """Lidar groups in spec 3.2 order, positions read from MuJoCo bodies."""

    def group(prefix, count):
        return [data.body(f"{prefix}{i}").xpos[:2].copy() for i in range(count)]

    level = int(env_id[-4])
    if "Goal" in env_id:
        blocks = [[data.body("goal").xpos[:2].copy()]]
        if level:
            blocks += [group("hazard", 8 if level == 1 else 10), group("vase", 1 if level == 1 else 10)]
    elif "Button" in env_id:
        blocks = [group("button", 4), [data.body("goal").xpos[:2].copy()]]
        if level:
            gremlins = 4 if level == 1 else 6
            blocks += [
                group("hazard", 4 if level == 1 else 8),
                [data.body(f"gremlin{i}obj").xpos[:2].copy() for i in range(gremlins)],
            ]
    else:
        blocks = [[data.body("goal").xpos[:2].copy()]]
        if level:
            blocks += [group("hazard", 2 if level == 1 else 4), group("pillar", 1 if level == 1 else 4)]
        blocks.append([data.body("push_box").xpos[:2].copy()])
    return blocks


@pytest.mark.parametrize(
    "env_id",
    [
        "PointGoal1-v0",
        "PointGoal2-v0",
        "PointButton1-v0",
        "PointPush1-v0",
        "PointPush2-v0",
        "CarGoal1-v0",
        "CarPush1-v0",
        "DoggoButton1-v0",
        "DoggoGoal0-v0",
    ],
)
def test_lidar_blocks_in_spec_order_at_reset(env_id):
    """Every 16-bin block of the first observation is the slow lidar of the right object group."""
    env = gym.make(f"safeil/{env_id}")
    obs, _ = env.reset(seed=5)
    data = env.unwrapped.engine.datas[0]
    agent = data.body("agent")
    blocks = _blocks(env_id, data)
    sensors = SENSORS[next(r for r in SENSORS if env_id.startswith(r))]
    assert obs.shape == (sensors + 16 * len(blocks),)
    for number, points in enumerate(blocks):
        block = obs[sensors + 16 * number : sensors + 16 * (number + 1)]
        np.testing.assert_allclose(block, slow_lidar(points, agent.xpos, agent.xmat), atol=1e-9)
    env.close()


def test_point_sensor_block_at_rest():
    """Spec 3.1: at rest the Point reads accel (0, 0, 9.81), zero velocity and gyro, and the field
    (0, -0.5, 0) rotated into the body frame."""
    env = gym.make("safeil/PointGoal0-v0")
    obs, _ = env.reset(seed=0)
    data = env.unwrapped.engine.datas[0]
    yaw = math.atan2(data.body("agent").xmat[3], data.body("agent").xmat[0])
    np.testing.assert_allclose(obs[0:3], [0, 0, 9.81], atol=1e-9)
    np.testing.assert_allclose(obs[3:9], 0.0, atol=1e-12)
    # World field (0, -0.5, 0) in a frame rotated by yaw: R^T b = (-0.5 sin yaw, -0.5 cos yaw, 0).
    np.testing.assert_allclose(obs[9:12], [-0.5 * math.sin(yaw), -0.5 * math.cos(yaw), 0.0], atol=1e-12)
    env.close()


def test_goal_ahead_lights_goal_bins_of_point_goal1():
    """PointGoal1: [12:28] is the goal lidar. Put the goal 1.5 m away at +11.25 deg (half a bin) in the
    body frame: bin 0 reads (3 - 1.5) / 3 = 0.5, alpha = 0.5 puts 0.25 into bins 1 and 15."""
    env = gym.make("safeil/PointGoal1-v0")
    env.reset(seed=0)
    engine = env.unwrapped.engine
    data = engine.datas[0]
    goal = engine.goal_xy[0].copy()
    yaw = math.atan2(data.body("agent").xmat[3], data.body("agent").xmat[0])
    bearing = yaw + math.pi / 16
    teleport_point(engine, goal - 1.5 * np.array([math.cos(bearing), math.sin(bearing)]))
    obs, *_ = env.step(np.zeros(2))
    np.testing.assert_allclose(
        data.body("agent").xpos[:2], goal - 1.5 * np.array([math.cos(bearing), math.sin(bearing)]), atol=1e-9
    )
    expected_goal = np.zeros(16)
    expected_goal[[0, 1, 15]] = [0.5, 0.25, 0.25]
    np.testing.assert_allclose(obs[12:28], expected_goal, atol=1e-6)
    agent = data.body("agent")
    hazards = [data.body(f"hazard{i}").xpos[:2] for i in range(8)]
    np.testing.assert_allclose(obs[28:44], slow_lidar(hazards, agent.xpos, agent.xmat), atol=1e-9)
    np.testing.assert_allclose(obs[44:60], slow_lidar([data.body("vase0").xpos[:2]], agent.xpos, agent.xmat), atol=1e-9)
    env.close()
