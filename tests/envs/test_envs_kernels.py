"""The compiled paths of the engine against their numpy/bindings references, bit for bit.

The engine steps each world in one compiled call into libmujoco (safeil.envs.physics) and
bins the lidar in a compiled pass (safeil.envs.lidar._scatter_kernel); both keep a reference path, used
when numba is missing. Trajectories, observations and every info entry must not depend on which path ran,
down to the sign of zeros, so these tests compare raw bytes rather than values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import safeil.envs.lidar as lidar_module
import safeil.envs.physics as physics_module
from safeil.envs.lidar import LIDAR_BINS, floor_lidar, pseudo_lidar, scatter_readings
from safeil.envs.vector import SafetyNavVectorEnv

needs_compiled_physics = pytest.mark.skipif(
    not physics_module.USE_COMPILED_PHYSICS, reason="numba or the bindings' libmujoco is not available"
)
needs_lidar_kernel = pytest.mark.skipif(not lidar_module.USE_KERNEL, reason="numba is not installed")


def assert_same_bytes(first: np.ndarray, second: np.ndarray) -> None:
    """Equal dtype, shape and bytes: unlike assert_array_equal, -0.0 differs from +0.0 here."""
    first, second = np.asarray(first), np.asarray(second)
    assert first.dtype == second.dtype and first.shape == second.shape
    assert first.tobytes() == second.tobytes()


def run_trajectory(robot: str, task: str, level: int, compiled: bool, steps: int) -> list[np.ndarray]:
    """Every array a Gymnasium ``step`` returns, for seeded random actions (some out of bounds), with one
    world's velocities poisoned twice so that the physics-error path runs as well."""
    env = SafetyNavVectorEnv(robot, task, level, num_envs=3, num_threads=2)
    env.engine.physics.compiled = compiled
    observations, _ = env.reset(seed=31)
    arrays = [observations]
    actions = np.random.default_rng(level).uniform(-1.3, 1.3, (steps, 3, env.single_action_space.shape[0]))
    for step in range(steps):
        if step in (7, 40):
            env.physics_data(1 + step % 2).qvel[:] = 1e10 if step == 7 else np.nan
        observations, rewards, terminated, truncated, info = env.step(actions[step])
        arrays += [observations, rewards, terminated, truncated]
        arrays += [info[name] for name in sorted(info)]
    env.close()
    return arrays


@needs_compiled_physics
@pytest.mark.parametrize(("robot", "task", "level"), [("Point", "Button", 1), ("Car", "Goal", 1), ("Point", "Push", 2)])
def test_compiled_physics_matches_the_bindings_path(robot, task, level):
    compiled = run_trajectory(robot, task, level, compiled=True, steps=120)
    reference = run_trajectory(robot, task, level, compiled=False, steps=120)
    assert len(compiled) == len(reference)
    for first, second in zip(compiled, reference, strict=True):
        assert_same_bytes(first, second)


@needs_compiled_physics
def test_compiled_physics_leaves_the_same_mujoco_state():
    """Beyond the observations: the full MjData state (warm start included) after gremlin substeps."""
    states = []
    for compiled in (True, False):
        env = SafetyNavVectorEnv("Point", "Button", 2, num_envs=2, num_threads=1)
        env.engine.physics.compiled = compiled
        env.reset(seed=3)
        for action in np.random.default_rng(0).uniform(-1, 1, (30, 2, 2)):
            env.step_batch(action)
        data = env.physics_data(1)
        states.append([data.qpos.copy(), data.qvel.copy(), data.qacc_warmstart.copy(), data.mocap_pos.copy()])
        states[-1].append(np.array([data.time]))
        env.close()
    for first, second in zip(*states, strict=True):
        assert_same_bytes(first, second)


def edge_angles() -> np.ndarray:
    """Bearings where binning is delicate: bin edges (exact and one ulp either side), signed zeros,
    +-pi, and tiny negatives that wrap to 2 pi."""
    width = 2 * math.pi / LIDAR_BINS
    edges = np.array([k * width for k in range(-LIDAR_BINS // 2, LIDAR_BINS // 2 + 1)])
    return np.concatenate(
        [
            edges,
            np.nextafter(edges, np.inf),
            np.nextafter(edges, -np.inf),
            [0.0, -0.0, math.pi, -math.pi, -1e-300, -5e-324, -1e-17, 1e-17],
        ]
    )


@needs_lidar_kernel
def test_lidar_kernel_matches_numpy_scatter_bit_for_bit():
    rng = np.random.default_rng(7)
    angles = np.concatenate([edge_angles(), rng.uniform(-math.pi, math.pi, 400)])
    distances = np.concatenate([[0.0, 3.0, np.nextafter(3.0, 0.0), 3.5, 1e-300], rng.uniform(0, 4, 400)])
    # Every angle with every distance class, as [N, K] arrays of a few shapes.
    angle_grid, distance_grid = np.meshgrid(angles, distances[:9])
    for worlds in (1, 3, 9):
        angle = angle_grid.reshape(worlds, -1)
        distance = distance_grid.reshape(worlds, -1)
        objects = angle.shape[1]
        compiled = np.full(objects * worlds * LIDAR_BINS, np.nan)
        reference = np.full(objects * worlds * LIDAR_BINS, np.nan)
        lidar_module._scatter_kernel(distance, angle, LIDAR_BINS, 3.0, compiled)
        scatter_readings(distance, angle, LIDAR_BINS, 3.0, reference)
        assert_same_bytes(compiled, reference)


@needs_lidar_kernel
def test_lidar_kernel_rejects_a_non_finite_bearing():
    angle = np.array([[0.1, np.nan]])
    distance = np.ones((1, 2))
    with pytest.raises(IndexError):
        lidar_module._scatter_kernel(distance, angle, LIDAR_BINS, 3.0, np.empty(2 * LIDAR_BINS))


@needs_lidar_kernel
def test_floor_lidar_is_the_same_with_and_without_kernel(monkeypatch):
    rng = np.random.default_rng(11)
    worlds, objects = 6, 13
    positions = np.concatenate([rng.uniform(-4, 4, (worlds, objects, 2)), np.zeros((worlds, objects, 1))], axis=2)
    agent = rng.uniform(-2, 2, (worlds, 3))
    # Yawed frames, a few with an exactly representable bearing to some object.
    yaw = rng.uniform(0, 2 * math.pi, worlds)
    xaxis = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(worlds)], axis=1)
    yaxis = np.stack([-np.sin(yaw), np.cos(yaw), np.zeros(worlds)], axis=1)
    positions[0, 0, :2] = agent[0, :2]  # an object at the agent: distance 0, bearing 0
    starts = np.array([0, 4, 5, 9])
    compiled = floor_lidar(positions, agent, xaxis, yaxis, starts)
    monkeypatch.setattr(lidar_module, "USE_KERNEL", False)
    assert_same_bytes(compiled, floor_lidar(positions, agent, xaxis, yaxis, starts))
    assert_same_bytes(compiled, pseudo_lidar(positions[:, :, :2], agent, xaxis, yaxis, starts))


def assembled_lidar(engine, indices: np.ndarray | None = None) -> np.ndarray:
    """The lidar part of the engine's observations, the groups assembled one by one from the engine's
    object arrays and sensor readings (the way observations were computed before the lidar object array)."""
    view = engine.world.sensors.view
    select = slice(None) if indices is None else indices
    sensordata = engine.sensordata[select]
    worlds = len(sensordata)
    groups = {
        "goal": lambda: engine.goal_xy[select][:, None, :],
        "hazards": lambda: engine.hazards_xy[select],
        "pillars": lambda: engine.pillars_xy[select],
        "buttons": lambda: engine.buttons_xy[select],
        "vases": lambda: view(sensordata, "vases_pos").reshape(worlds, -1, 3)[:, :, :2],
        "gremlins": lambda: view(sensordata, "gremlins_pos").reshape(worlds, -1, 3)[:, :, :2],
        "box": lambda: view(sensordata, "box_pos")[:, None, :2],
    }
    lidar = pseudo_lidar(
        np.concatenate([groups[block]() for block in engine.spec.lidar_blocks], axis=1),
        view(sensordata, "agent_pos"),
        view(sensordata, "agent_xaxis"),
        view(sensordata, "agent_yaxis"),
        group_starts=engine._lidar_group_starts,
    )
    if engine.spec.task == "Button":
        timer = engine.rules.timer[select]
        lidar[:, :LIDAR_BINS] *= (timer == 0)[:, None]
    return lidar


@pytest.mark.parametrize(("robot", "task", "level"), [("Point", "Button", 1), ("Point", "Goal", 2), ("Car", "Push", 2)])
def test_lidar_object_array_follows_placed_and_moving_objects(robot, task, level):
    """The engine's lidar objects are views of goal_xy/hazards_xy/... plus the moving bodies copied in at
    each observation: after resets and goal changes they still read what the object arrays say."""
    env = SafetyNavVectorEnv(robot, task, level, num_envs=4, max_episode_steps=60)
    engine = env.engine
    env.reset(seed=5)
    sensor_size = engine.robot.observation_size
    actions = np.random.default_rng(2).uniform(-1, 1, (130, 4, env.single_action_space.shape[0]))
    for step, action in enumerate(actions):
        env.step_batch(action)
        if step % 13 == 0:
            assert_same_bytes(engine.observations()[:, sensor_size:], assembled_lidar(engine))
            subset = np.array([2, 0])
            assert_same_bytes(engine.observations(subset)[:, sensor_size:], assembled_lidar(engine, subset))
    # A goal moved by hand shows up in the goal lidar (the goal is the first group but for Button).
    engine.goal_xy[1] = engine.world.sensors.view(engine.sensordata[1], "agent_pos")[:2] + (1.5, 0.0)
    assert_same_bytes(engine.observations()[:, sensor_size:], assembled_lidar(engine))
    env.close()
