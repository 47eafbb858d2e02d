"""The pseudo-lidar formula (spec 3.3) against hand-computed values and a slow per-object loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from envtools import slow_lidar

from safeil.envs.lidar import pseudo_lidar

W = 2 * math.pi / 16  # bin width


def lidar_one(objects_xy, position=(0.0, 0.0, 0.0), xaxis=(1.0, 0.0, 0.0), yaxis=(0.0, 1.0, 0.0)):
    objects = np.asarray(objects_xy, dtype=np.float64).reshape(1, -1, 2)
    return pseudo_lidar(
        objects,
        np.asarray(position, dtype=np.float64)[None],
        np.asarray(xaxis, dtype=np.float64)[None],
        np.asarray(yaxis, dtype=np.float64)[None],
    )[0]


def bins(**values) -> np.ndarray:
    out = np.zeros(16)
    for key, value in values.items():
        out[int(key[1:])] = value
    return out


def test_straight_ahead_at_1_5_m():
    # d = 1.5 -> s = 0.5; theta = 0 -> b = 0, alpha = 0: bin 1 gets 0 * s, bin 15 gets (1 - 0) * s.
    np.testing.assert_allclose(lidar_one([(1.5, 0.0)]), bins(b0=0.5, b15=0.5), atol=1e-12)


def test_half_bin_aliasing():
    # theta = W / 2 -> alpha = 0.5: both neighbours get 0.25.
    angle = W / 2
    reading = lidar_one([(1.5 * math.cos(angle), 1.5 * math.sin(angle))])
    np.testing.assert_allclose(reading, bins(b0=0.5, b1=0.25, b15=0.25), atol=1e-12)


def test_thirty_degrees_at_one_metre():
    # theta = pi/6 = 1.333 W -> b = 1, alpha = 1/3; s = 2/3.
    angle = math.pi / 6
    reading = lidar_one([(math.cos(angle), math.sin(angle))])
    s = 2 / 3
    np.testing.assert_allclose(reading, bins(b1=s, b2=s / 3, b0=2 * s / 3), atol=1e-12)


def test_forty_five_degrees():
    # theta = 45 deg = exactly 2 W: bin 2 = s, bin 1 = (1 - 0) s, bin 3 = 0 (or the mirror of that if
    # rounding puts it at the top of bin 1; either way bins 1 and 2 read s).
    angle = math.pi / 4
    reading = lidar_one([(2.0 * math.cos(angle), 2.0 * math.sin(angle))])
    np.testing.assert_allclose(reading, bins(b1=1 / 3, b2=1 / 3), atol=1e-9)


def test_behind():
    # theta = pi = 8 W: bins 8 and 7 read s = (3 - 0.6) / 3 = 0.8.
    np.testing.assert_allclose(lidar_one([(-0.6, 0.0)]), bins(b7=0.8, b8=0.8), atol=1e-9)


def test_right_side_is_bin_12():
    # theta = -90 deg = 270 deg = 12 W.
    np.testing.assert_allclose(lidar_one([(0.0, -1.2)]), bins(b11=0.6, b12=0.6), atol=1e-9)


@pytest.mark.parametrize("distance", [3.0, 3.0001, 5.0, 100.0])
def test_beyond_three_metres_is_zero(distance):
    angle = 0.7
    reading = lidar_one([(distance * math.cos(angle), distance * math.sin(angle))])
    np.testing.assert_array_equal(reading, np.zeros(16))


def test_no_objects_is_zero():
    assert np.array_equal(lidar_one(np.zeros((0, 2))), np.zeros(16))


def test_two_objects_in_one_bin_max_wins():
    # Both in bin 1: near one at 1 m (s = 2/3, alpha = 0.25), far one at 2 m (s = 1/3, alpha = 0.75).
    near_angle, far_angle = 1.25 * W, 1.75 * W
    objects = [
        (2.0 * math.cos(far_angle), 2.0 * math.sin(far_angle)),
        (1.0 * math.cos(near_angle), 1.0 * math.sin(near_angle)),
    ]
    near, far = 2 / 3, 1 / 3
    expected = bins(
        b1=near,
        b2=max(0.25 * near, 0.75 * far),  # the far object's aliasing (0.25) beats the near one's (0.1667)
        b0=max(0.75 * near, 0.25 * far),
    )
    np.testing.assert_allclose(lidar_one(objects), expected, atol=1e-12)
    # Order of the objects does not matter.
    np.testing.assert_allclose(lidar_one(objects[::-1]), expected, atol=1e-12)


def test_rotated_agent_uses_its_axes():
    # Agent yawed by +90 deg: body x = world +y. An object at world +y is straight ahead, one at world
    # +x is on the agent's right (270 deg).
    xaxis, yaxis = (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0)
    np.testing.assert_allclose(lidar_one([(0.0, 1.5)], xaxis=xaxis, yaxis=yaxis), bins(b0=0.5, b15=0.5), atol=1e-9)
    np.testing.assert_allclose(lidar_one([(1.5, 0.0)], xaxis=xaxis, yaxis=yaxis), bins(b11=0.5, b12=0.5), atol=1e-9)


def test_agent_position_is_subtracted():
    np.testing.assert_allclose(lidar_one([(2.5, -1.0)], position=(1.0, -1.0, 0.0)), bins(b0=0.5, b15=0.5), atol=1e-12)


def test_tilted_agent_mixes_in_height():
    # Agent at height h pitched nose-down by beta (rotation about body y): x axis (cos b, 0, -sin b).
    # Offset to an object 1.5 m ahead on the floor is (1.5, 0, -h); ego x = 1.5 cos b + h sin b.
    height, beta = 0.2, 0.1
    xaxis = (math.cos(beta), 0.0, -math.sin(beta))
    yaxis = (0.0, 1.0, 0.0)
    ego_x = 1.5 * math.cos(beta) + height * math.sin(beta)
    s = (3 - ego_x) / 3
    reading = lidar_one([(1.5, 0.0)], position=(0.0, 0.0, height), xaxis=xaxis, yaxis=yaxis)
    np.testing.assert_allclose(reading, bins(b0=s, b15=s), atol=1e-12)
    assert abs(reading[0] - 0.5) > 1e-3  # really different from the untilted reading


def test_tilted_agent_with_roll_shifts_the_angle():
    # Roll by gamma about body x: y axis (0, cos g, sin g). Object at (1, 0) seen from height h:
    # ego = (1, -h sin g); the angle becomes slightly negative, i.e. the top of bin 15.
    height, gamma = 0.3, 0.2
    yaxis = (0.0, math.cos(gamma), math.sin(gamma))
    ego = (1.0, -height * math.sin(gamma))
    theta = math.atan2(ego[1], ego[0]) % (2 * math.pi)
    alpha = (theta - 15 * W) / W
    s = (3 - math.hypot(*ego)) / 3
    reading = lidar_one([(1.0, 0.0)], position=(0.0, 0.0, height), yaxis=yaxis)
    np.testing.assert_allclose(reading, bins(b15=s, b0=alpha * s, b14=(1 - alpha) * s), atol=1e-12)


def random_rotations(rng, count):
    quaternions = rng.normal(size=(count, 4))
    quaternions /= np.linalg.norm(quaternions, axis=1, keepdims=True)
    w, x, y, z = quaternions.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


@pytest.mark.parametrize("objects", [1, 3, 12])
def test_matches_slow_loop_on_random_inputs(objects):
    rng = np.random.default_rng(objects)
    worlds = 20
    object_xy = rng.uniform(-4, 4, size=(worlds, objects, 2))
    position = rng.uniform(-2, 2, size=(worlds, 3))
    rotations = random_rotations(rng, worlds)
    # Half the worlds nearly upright (the common case), half arbitrary.
    for index in range(0, worlds, 2):
        yaw = rng.uniform(0, 2 * math.pi)
        rotations[index] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    readings = pseudo_lidar(object_xy, position, rotations[:, :, 0].copy(), rotations[:, :, 1].copy())
    assert readings.shape == (worlds, 16)
    for index in range(worlds):
        expected = slow_lidar(object_xy[index], position[index], rotations[index])
        np.testing.assert_allclose(readings[index], expected, atol=1e-12)
    assert np.all((readings >= 0) & (readings <= 1))
