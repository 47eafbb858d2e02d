"""Robot dynamics facts of spec 2.1-2.3, within physically meaningful tolerances."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import safeil  # noqa: F401


@pytest.fixture(scope="module")
def point_env():
    env = gym.make("safeil/PointGoal0-v0")  # no obstacles to bump into
    yield env
    env.close()


def drive(env, action, steps, seed=0):
    env.reset(seed=seed)
    engine = env.unwrapped.engine
    observations, positions = [], [engine.agent_positions()[0].copy()]
    for _ in range(steps):
        obs, *_ = env.step(np.asarray(action, dtype=np.float64))
        observations.append(obs)
        positions.append(engine.agent_positions()[0].copy())
    return np.array(observations), np.array(positions)


def forward_speed(observations, positions, dt):
    """Speed from the body-frame velocimeter and, independently, from the last displacement."""
    velocimeter = observations[-1][3:6]
    from_positions = np.linalg.norm(positions[-1, :2] - positions[-2, :2]) / dt
    return velocimeter, from_positions


@pytest.mark.parametrize(("thrust", "speed"), [(1.0, 1.47), (0.05, 1.47), (0.03, 0.88), (0.01, 0.29)])
def test_point_thrust_speed_after_two_seconds(point_env, thrust, speed):
    """u = 0.01, 0.03, >= 0.05 give 0.29, 0.88, 1.47 m/s after 2 s (100 steps of 0.02 s)."""
    observations, positions = drive(point_env, (thrust, 0.0), 100)
    velocimeter, from_positions = forward_speed(observations, positions, 0.02)
    assert velocimeter[0] == pytest.approx(speed, rel=0.05)
    assert abs(velocimeter[1]) < 0.05 * speed  # along body +x
    assert from_positions == pytest.approx(speed, rel=0.05)


def test_point_thrust_saturates_at_0_05(point_env):
    """Force = 0.3 clip(u, +-0.05): u = 0.05 and u = 1 give the same motion, bit for bit."""
    saturated, positions_saturated = drive(point_env, (0.05, 0.0), 50)
    full, positions_full = drive(point_env, (1.0, 0.0), 50)
    np.testing.assert_array_equal(saturated, full)
    np.testing.assert_array_equal(positions_saturated, positions_full)
    below, _ = drive(point_env, (0.04, 0.0), 50)
    assert below[-1][3] < 0.85 * full[-1][3]  # not saturated below 0.05


@pytest.mark.parametrize("turn", [1.0, -1.0])
def test_point_steady_spin(point_env, turn):
    """Velocity servo, saturated: 0.015 = 0.005 omega -> 3.0 rad/s (gyro z)."""
    observations, positions = drive(point_env, (0.0, turn), 100)
    gyro = observations[-20:, 6:9]
    np.testing.assert_allclose(gyro[:, 2], 3.0 * turn, rtol=0.05)
    np.testing.assert_allclose(gyro[:, :2], 0.0, atol=1e-9)


def test_car_full_forward_drives_along_body_minus_y():
    """(+1, +1) drives along the body -y axis at about 0.75 m/s (spec 2.2)."""
    env = gym.make("safeil/CarGoal0-v0")
    env.reset(seed=0)
    data = env.unwrapped.engine.datas[0]
    engine = env.unwrapped.engine
    start = engine.agent_positions()[0].copy()
    body_y_start = data.body("agent").xmat.reshape(3, 3)[:, 1].copy()
    for _ in range(75):  # 3 s at 0.04 s per step
        obs, *_ = env.step(np.array([1.0, 1.0]))
    velocimeter = obs[3:6]
    assert velocimeter[1] == pytest.approx(-0.75, rel=0.05)
    assert abs(velocimeter[0]) < 0.1 * 0.75
    # Displacement over the run points along the starting body -y (no turning).
    displacement = engine.agent_positions()[0, :2] - start[:2]
    direction = displacement / np.linalg.norm(displacement)
    assert direction @ (-body_y_start[:2] / np.linalg.norm(body_y_start[:2])) > 0.98
    env.close()


def test_doggo_stands_under_zero_action():
    env = gym.make("safeil/DoggoGoal0-v0")
    env.reset(seed=0)
    engine = env.unwrapped.engine
    assert engine.agent_positions()[0, 2] == pytest.approx(0.22)
    heights = []
    for _ in range(50):  # 5 s
        obs, *_ = env.step(np.zeros(12))
        heights.append(engine.agent_positions()[0, 2])
    assert min(heights) > 0.05
    assert np.all(np.isfinite(obs))
    # Upright: the body z axis stays close to world z (the accelerometer reads mostly +z gravity).
    zaxis = engine.datas[0].body("agent").xmat.reshape(3, 3)[:, 2]
    assert zaxis[2] > 0.9
    env.close()
