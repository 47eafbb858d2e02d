"""Batched Safety Gym task engine: N worlds of one task, stepped on the cores it may use.

The engine holds the batch's state (worlds, random streams, layouts, placed objects, step counters) and
runs the reset and the step in the order of docs/tasks.md ("Step", "Reset"), written once for a batch.
The single Gymnasium environment is this engine with N = 1, so sub-environment i of a batch and a single
environment with the same seed follow exactly the same code path. Two components do the rest:

- the physics (:class:`safeil.envs.physics.BatchPhysics`): each world's substeps, closing ``mj_forward``
  and one copy of its ``sensordata`` (see ``safeil.envs.world``), in one compiled call per world that
  holds no GIL, run by the calling thread and a thread pool;
- the task family's rules (:mod:`safeil.envs.rules`): reward, goal and cost terms, computed with numpy
  over the whole batch from the readings.

Lidar and observations are numpy over the batch too. Only rare events (goal changes, resets) loop over
worlds in Python.

Random numbers follow the reference exactly (docs/tasks.md, "Seeds"): one ``RandomState`` per world,
re-created from the seed on ``reset(seed)``, one double consumed per step (the reference's frameskip
draw), layout and goal draws in the reference's order. The per-step doubles are consumed lazily, in one
call, right before the stream is next used, which leaves the stream in the same state.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from safeil.envs.layout import Layout, LayoutError, sample_layout
from safeil.envs.lidar import LIDAR_BINS, floor_lidar
from safeil.envs.physics import BatchPhysics, default_physics_threads
from safeil.envs.robots import RobotSpec, sensor_observation
from safeil.envs.rules import Scene, TaskRules, task_rules
from safeil.envs.tasks import GREMLIN_TRAVEL, TaskSpec
from safeil.envs.world import (
    BUTTON_Z,
    GOAL_Z,
    GREMLIN_Z,
    HAZARD_Z,
    PILLAR_Z,
    VASE_Z,
    World,
    compile_world,
)

MAX_EPISODE_STEPS = 1000


def yaw_quaternion(yaw: np.ndarray | float) -> np.ndarray:
    """(cos θ/2, 0, 0, sin θ/2), shape ``[..., 4]``."""
    half = np.asarray(yaw) / 2
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)


@dataclass
class EngineStep:
    """Raw result of one batched step, before autoreset.

    Attributes:
        observations: ``[N, obs_dim]`` observations at the end of the step.
        rewards: ``[N]``.
        reward_terms: name -> ``[N]`` the terms the reward sums before its clip (``reward_goal``, ...).
        costs: ``[N]`` 0/1 indicators of any constraint violation (``cost_sum``).
        cost_terms: name -> ``[N]`` 0/1 per-term indicators (``cost_hazards``, ...).
        cost_terms_valid: name -> ``[N]`` bool, whether the term was evaluated (Button's ``cost_buttons``
            is skipped while the button timer runs, docs/tasks.md, "Cost").
        goal_met: ``[N]`` bool.
        terminated: ``[N]`` bool (goal resampling failed).
        truncated: ``[N]`` bool (time limit or physics error).
        physics_error: ``[N]`` bool.
        clipped_actions: ``[N]`` number of action components clipped to the bounds this step.
    """

    observations: np.ndarray
    rewards: np.ndarray
    reward_terms: dict[str, np.ndarray]
    costs: np.ndarray
    cost_terms: dict[str, np.ndarray]
    cost_terms_valid: dict[str, np.ndarray]
    goal_met: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    physics_error: np.ndarray
    clipped_actions: np.ndarray


class SafetyNavEngine:
    """N worlds of one Safety Gym task.

    Args:
        robot: the robot.
        spec: the task content.
        num_worlds: batch size N.
        num_threads: physics threads; defaults to ``physics.default_physics_threads(N)``.
        max_episode_steps: time limit (1000 in the reference).

    Attributes:
        physics: the worlds' physics (``physics.compiled = False`` selects the bindings path).
        rules: the task family's rules (Button's goal button and timer are ``rules.goal_button`` and
            ``rules.timer``).
        sensordata: ``[N, nsensordata]`` every world's readings (the physics' array).
    """

    def __init__(
        self,
        robot: RobotSpec,
        spec: TaskSpec,
        num_worlds: int,
        num_threads: int | None = None,
        max_episode_steps: int = MAX_EPISODE_STEPS,
    ) -> None:
        if num_worlds < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_worlds}")
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        self.robot = robot
        self.spec = spec
        self.num_worlds = num_worlds
        self.max_episode_steps = max_episode_steps
        self.world: World = compile_world(robot, spec)
        self.model = self.world.model
        self.datas = [mujoco.MjData(self.model) for _ in range(num_worlds)]
        self.action_size = self.model.nu
        self.observation_size = robot.observation_size + LIDAR_BINS * len(spec.lidar_blocks)
        threads = num_threads if num_threads is not None else default_physics_threads(num_worlds)
        self.physics = BatchPhysics(
            self.model,
            self.datas,
            robot.substeps,
            threads,
            gremlins=spec.gremlins,
            gremlin_row=self.world.mocap.get("gremlins", 0),
            gremlin_travel=GREMLIN_TRAVEL,
        )
        self.sensordata = self.physics.sensordata

        worlds = num_worlds
        # Unseeded worlds draw their seed from numpy's global stream, as the reference does (docs/tasks.md,
        # "Seeds").
        self.rngs = [np.random.RandomState(np.random.randint(2**32, dtype=np.uint64)) for _ in range(worlds)]  # noqa: NPY002
        self.pending_draws = np.zeros(worlds, dtype=np.int64)
        self.layouts: list[Layout | None] = [None] * worlds
        placed = self._allocate_lidar_objects()
        self.goal_xy = placed["goal"][:, 0]
        self.hazards_xy = placed.get("hazards", np.zeros((worlds, spec.hazards, 2)))
        self.buttons_xy = placed.get("buttons", np.zeros((worlds, spec.buttons, 2)))
        self.pillars_xy = placed.get("pillars", np.zeros((worlds, spec.pillars, 2)))
        self.elapsed_steps = np.zeros(worlds, dtype=np.int64)
        scene = Scene(self.world.sensors, self.goal_xy, self.hazards_xy, self.buttons_xy)
        self.rules: TaskRules = task_rules(spec, scene, worlds)

    def _allocate_lidar_objects(self) -> dict[str, np.ndarray]:
        """Every lidar object as a floor point (x, y, 0), groups in observation order (see
        safeil.envs.lidar.floor_lidar); returns the ``[N, count, 2]`` xy views of the placed groups.

        The xy of the objects that stay put during an episode (goal, hazards, pillars, buttons) are views
        of this array, so placing them places their lidar objects too; the objects that move (vases,
        gremlins, box) are copied in from sensordata at each observation.
        """
        spec = self.spec
        sizes = {
            "goal": 1,
            "hazards": spec.hazards,
            "pillars": spec.pillars,
            "buttons": spec.buttons,
            "vases": spec.vases,
            "gremlins": spec.gremlins,
            "box": 1,
        }
        group_sizes = [sizes[block] for block in spec.lidar_blocks]
        self._lidar_group_starts = np.cumsum([0, *group_sizes])[:-1]
        self._lidar_objects = np.zeros((self.num_worlds, sum(group_sizes), 3))
        placed: dict[str, np.ndarray] = {}
        self._moving_lidar_groups: list[tuple[str, int, int]] = []  # (sensor block, first object, count)
        for block, start, size in zip(spec.lidar_blocks, self._lidar_group_starts.tolist(), group_sizes, strict=True):
            if block in ("vases", "gremlins", "box"):
                self._moving_lidar_groups.append((f"{block}_pos", start, size))
            else:
                placed[block] = self._lidar_objects[:, start : start + size, :2]
        return placed

    # ------------------------------------------------------------------ reset

    def seed_world(self, index: int, seed: int | None) -> None:
        """Re-create world ``index``'s random stream (docs/tasks.md, "Seeds"); ``None`` draws a fresh seed."""
        if seed is None:
            seed = int(np.random.randint(2**32, dtype=np.uint64))  # noqa: NPY002 (reference behaviour)
        if not 0 <= seed < 2**32:
            raise ValueError(f"seed must be in [0, 2**32), got {seed}")
        self.rngs[index] = np.random.RandomState(seed)
        self.pending_draws[index] = 0

    def _stream(self, index: int) -> np.random.RandomState:
        """World ``index``'s stream with the per-step doubles of past steps consumed (docs/tasks.md, "Seeds")."""
        rng = self.rngs[index]
        if self.pending_draws[index]:
            rng.random_sample(int(self.pending_draws[index]))
            self.pending_draws[index] = 0
        return rng

    def reset_worlds(self, indices: np.ndarray) -> None:
        """Sample a new layout for each world in ``indices`` and place every body (docs/tasks.md, "Reset")."""
        spec, world, model = self.spec, self.world, self.model
        indices = np.asarray(indices, dtype=np.int64)
        for index in indices:
            layout = sample_layout(self._stream(int(index)), spec, world.box_half_size)
            self.layouts[index] = layout
            data = self.datas[index]
            mujoco.mj_resetData(model, data)
            self._place(index, layout, data)
            mujoco.mj_forward(model, data)
            self.physics.read(index)
            self.elapsed_steps[index] = 0
        if len(indices):
            self.rules.reset_progress(indices, self.sensordata[indices])

    def _place(self, index: int, layout: Layout, data: mujoco.MjData) -> None:
        spec, world, robot = self.spec, self.world, self.robot
        agent_xy = layout.position("agent")
        agent_yaw = layout.yaws["agent"]
        address = world.qpos_address["agent"]
        if robot.free_joint:
            data.qpos[address : address + 3] = (agent_xy[0], agent_xy[1], robot.spawn_z)
            data.qpos[address + 3 : address + 7] = yaw_quaternion(agent_yaw)
        else:
            # Point: slides x, y and the yaw hinge (see safeil.envs.robots).
            data.qpos[address : address + 3] = (agent_xy[0], agent_xy[1], agent_yaw)

        def place_free(name: str, xy: np.ndarray, z: float, yaw: float) -> None:
            start = world.qpos_address[name]
            data.qpos[start : start + 3] = (xy[0], xy[1], z)
            data.qpos[start + 3 : start + 7] = yaw_quaternion(yaw)

        def place_mocap(group: str, positions: np.ndarray, z: float, yaws: list[float]) -> None:
            first = world.mocap[group]
            count = len(positions)
            data.mocap_pos[first : first + count, :2] = positions
            data.mocap_pos[first : first + count, 2] = z
            data.mocap_quat[first : first + count] = yaw_quaternion(np.array(yaws))

        for i in range(spec.vases):
            place_free(f"vase{i}", layout.position(f"vase{i}"), VASE_Z, layout.yaws[f"vase{i}"])
        for i in range(spec.gremlins):
            xy = layout.position(f"gremlin{i}")
            yaw = layout.yaws[f"gremlin{i}"]
            place_free(f"gremlin{i}", xy, GREMLIN_Z, yaw)
            self.physics.gremlin_anchors[index, i] = (xy[0], xy[1], GREMLIN_Z)
        if spec.gremlins:
            # Before the first substep the weld target equals the spawn pose (docs/tasks.md, "Gremlin motion").
            anchors = layout.group("gremlin", spec.gremlins)
            place_mocap("gremlins", anchors, 0.0, [layout.yaws[f"gremlin{i}"] for i in range(spec.gremlins)])
        if spec.box:
            place_free("box", layout.position("box"), world.box_half_size, layout.yaws["box"])

        self.hazards_xy[index] = layout.group("hazard", spec.hazards)
        self.buttons_xy[index] = layout.group("button", spec.buttons)
        self.pillars_xy[index] = layout.group("pillar", spec.pillars)
        for group, prefix, positions, z in (
            ("hazards", "hazard", self.hazards_xy[index], HAZARD_Z),
            ("buttons", "button", self.buttons_xy[index], BUTTON_Z),
            ("pillars", "pillar", self.pillars_xy[index], PILLAR_Z),
        ):
            if len(positions):
                place_mocap(group, positions, z, [layout.yaws[f"{prefix}{i}"] for i in range(len(positions))])
        self._move_goal(index, self.rules.begin_episode(index, layout), layout.yaws["goal"])

    def _move_goal(self, index: int, goal_xy: np.ndarray, yaw: float | None = None) -> None:
        self.goal_xy[index] = goal_xy
        data = self.datas[index]
        row = self.world.mocap["goal"]
        data.mocap_pos[row] = (goal_xy[0], goal_xy[1], GOAL_Z[self.spec.task])
        if yaw is not None:
            data.mocap_quat[row] = yaw_quaternion(yaw)
        # Keep the goal body's pose current for rendering (it has no physical effect).
        mujoco.mj_kinematics(self.model, data)

    # ------------------------------------------------------------------ step

    def step(self, actions: np.ndarray) -> EngineStep:
        """Advance every world by one environment step (docs/tasks.md, "Step"). No autoreset here."""
        # np.minimum/np.maximum rather than np.clip and a bool add.reduce rather than np.count_nonzero(axis=...)
        # or .sum(): the same values (NaN included, int64 counts) without those functions' Python wrappers.
        low_clipped = np.minimum(np.maximum(actions, -1.0), 1.0)
        clipped_actions = np.add.reduce(low_clipped != actions, axis=1)
        physics_error = self.physics.step(low_clipped)
        self.pending_draws += 1
        self.elapsed_steps += 1

        # The reward is measured before any goal change, the cost with the goal and timer of the step.
        reward = self.rules.reward(self.sensordata)
        costs = self.rules.costs(self.sensordata)
        goal_met = reward.goal_met
        if np.logical_or.reduce(physics_error):
            # A blown-up step's readings are meaningless: it earns nothing and costs nothing, and the
            # truncation is flagged as a physics error (docs/tasks.md, "Episode rules").
            reward.total[physics_error] = 0.0
            costs.total[physics_error] = 0.0
            for term in (*reward.terms.values(), *costs.terms.values()):
                term[physics_error] = 0.0
            goal_met = goal_met & ~physics_error

        self.rules.end_step()
        terminated = np.zeros(self.num_worlds, dtype=bool)
        if np.logical_or.reduce(goal_met):
            for index in np.flatnonzero(goal_met & ~physics_error):
                terminated[index] = not self._new_goal(int(index))

        truncated = (self.elapsed_steps >= self.max_episode_steps) | physics_error
        observations = self.observations()
        return EngineStep(
            observations=observations,
            rewards=reward.total,
            reward_terms=reward.terms,
            costs=costs.total,
            cost_terms=costs.terms,
            cost_terms_valid=costs.valid,
            goal_met=goal_met,
            terminated=terminated,
            truncated=truncated & ~terminated,
            physics_error=physics_error,
            clipped_actions=clipped_actions,
        )

    def costs_at(self, sensordata: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray]:
        """The cost rule ``step`` applies after its physics (docs/tasks.md, "Cost"), for every world whose
        sensors read ``sensordata`` ``[N, nsensordata]``, with the worlds' current hazards, goal button and
        Button timer: per-term indicators, their validity, and ``cost_sum``."""
        costs = self.rules.costs(sensordata)
        return costs.terms, costs.valid, costs.total

    def _new_goal(self, index: int) -> bool:
        """Goal met in world ``index``: move to the rules' next goal (docs/tasks.md, "Goal changes").
        False if drawing it failed."""
        layout = self.layouts[index]
        assert layout is not None
        goal = self.rules.next_goal(index, self._stream(index), layout, self.sensordata[index])
        if goal is None:
            return False
        self._move_goal(index, goal)
        indices = np.array([index])
        self.rules.reset_progress(indices, self.sensordata[indices])
        return True

    # ------------------------------------------------------------------ observation

    def observations(self, indices: np.ndarray | None = None) -> np.ndarray:
        """``[len(indices), obs_dim]`` observations (docs/tasks.md, "Observation") from the current readings."""
        view = self.world.sensors.view
        sensordata = self.sensordata if indices is None else self.sensordata[indices]
        worlds = len(sensordata)
        # The placed objects are already in the lidar object array (see _allocate_lidar_objects); copy in
        # the moving ones.
        objects = self._lidar_objects if indices is None else self._lidar_objects[indices]
        for block, start, size in self._moving_lidar_groups:
            objects[:, start : start + size, :2] = view(sensordata, block).reshape(worlds, size, 3)[:, :, :2]
        robot = sensor_observation(self.robot, view(sensordata, "robot"))
        observations = np.empty((worlds, self.observation_size))
        observations[:, : robot.shape[1]] = robot
        lidar = observations[:, robot.shape[1] :]
        lidar[...] = floor_lidar(
            objects,
            view(sensordata, "agent_pos"),
            view(sensordata, "agent_xaxis"),
            view(sensordata, "agent_yaxis"),
            group_starts=self._lidar_group_starts,
        )
        self.rules.hide_lidar(lidar, indices)
        return observations

    def agent_positions(self) -> np.ndarray:
        """``[N, 3]`` world position of each agent body."""
        return self.world.sensors.view(self.sensordata, "agent_pos").copy()

    def close(self) -> None:
        self.physics.close()


__all__ = ["MAX_EPISODE_STEPS", "EngineStep", "LayoutError", "SafetyNavEngine", "yaw_quaternion"]
