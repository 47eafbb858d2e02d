"""Batched Safety Gym task engine: N worlds of one task, stepped on all cores.

This is the whole environment logic (spec sections 1, 5, 6, 7, 8), written once for a batch. The
single Gymnasium environment is this engine with N = 1, so sub-environment i of a batch and a single
environment with the same seed follow exactly the same code path.

Hot path per ``step``: one ``mj_step(model, data, substeps)`` + ``mj_forward`` per world, run by a
thread pool (MuJoCo releases the GIL while stepping), and one copy of each world's ``sensordata``
(see ``safeil.envs.world``). Rewards, costs, goal tests, lidar and observations are then computed with
numpy over the whole batch. Only rare events (goal resampling, resets) loop over worlds in Python.

Random numbers follow the reference exactly (spec 8): one ``RandomState`` per world, re-created from
the seed on ``reset(seed)``, one double consumed per step (the reference's frameskip draw), layout and
goal draws in the reference's order. The per-step doubles are consumed lazily, in one call, right
before the stream is next used, which leaves the stream in the same state.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np

from safeil.envs.layout import Layout, LayoutError, resample_goal, sample_layout
from safeil.envs.lidar import LIDAR_BINS, pseudo_lidar
from safeil.envs.robots import RobotSpec, sensor_observation
from safeil.envs.tasks import (
    BUTTON_GOAL_TIMER,
    GOAL_RADIUS,
    GREMLIN_TRAVEL,
    REWARD_CLIP,
    VASE_SPEED_THRESHOLD,
    TaskSpec,
)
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


def any_per_world(flags: np.ndarray) -> np.ndarray:
    """``[N, K]`` booleans -> ``[N]`` float 0/1 indicator of any true entry."""
    return np.logical_or.reduce(flags, axis=1).astype(np.float64)


@dataclass
class EngineStep:
    """Raw result of one batched step, before autoreset.

    Attributes:
        observations: ``[N, obs_dim]`` observations at the end of the step.
        rewards: ``[N]``.
        costs: ``[N]`` 0/1 indicators of any constraint violation (``cost_sum``).
        cost_terms: name -> ``[N]`` 0/1 per-term indicators (``cost_hazards``, ...).
        cost_terms_valid: name -> ``[N]`` bool, whether the term was evaluated (Button's ``cost_buttons``
            is skipped while the button timer runs, spec 7.2).
        goal_met: ``[N]`` bool.
        terminated: ``[N]`` bool (goal resampling failed).
        truncated: ``[N]`` bool (time limit or physics error).
        physics_error: ``[N]`` bool.
        clipped_actions: ``[N]`` number of action components clipped to the bounds this step.
    """

    observations: np.ndarray
    rewards: np.ndarray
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
        num_threads: physics threads; defaults to ``min(N, os.cpu_count())``.
        max_episode_steps: time limit (1000 in the reference).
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
        # Sensors are only read after the last substep, so substeps run on a copy of the model with
        # sensor evaluation disabled; the closing mj_forward uses the full model (same MjData layout).
        self.stepping_model = copy.copy(self.model)
        self.stepping_model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self.datas = [mujoco.MjData(self.model) for _ in range(num_worlds)]
        # Views of each world's ctrl and sensordata (MjData arrays never move): creating them anew on
        # every access is a measurable part of the per-world Python work of a step.
        self._controls = [data.ctrl for data in self.datas]
        self._sensor_readings = [data.sensordata for data in self.datas]
        self.action_size = self.model.nu
        self.observation_size = robot.observation_size + LIDAR_BINS * len(spec.lidar_blocks)

        threads = num_threads if num_threads is not None else min(num_worlds, os.cpu_count() or 1)
        if threads < 1:
            raise ValueError(f"num_threads must be >= 1, got {threads}")
        self.num_threads = threads
        # The calling thread steps worlds too (see _physics), so the pool has one thread fewer.
        self._pool = ThreadPoolExecutor(threads - 1) if threads > 1 else None

        worlds = num_worlds
        # Unseeded worlds draw their seed from numpy's global stream, as the reference does (spec 8).
        self.rngs = [np.random.RandomState(np.random.randint(2**32, dtype=np.uint64)) for _ in range(worlds)]  # noqa: NPY002
        self.pending_draws = np.zeros(worlds, dtype=np.int64)
        self.layouts: list[Layout | None] = [None] * worlds
        self.sensordata = np.zeros((worlds, self.model.nsensordata))
        self.goal_xy = np.zeros((worlds, 2))
        self.hazards_xy = np.zeros((worlds, spec.hazards, 2))
        self.buttons_xy = np.zeros((worlds, spec.buttons, 2))
        self.pillars_xy = np.zeros((worlds, spec.pillars, 2))
        self.gremlin_anchor = np.zeros((worlds, spec.gremlins, 3))
        self.goal_button = np.full(worlds, -1, dtype=np.int64)
        self.button_timer = np.zeros(worlds, dtype=np.int64)
        self.last_goal_distance = np.zeros(worlds)
        self.last_box_distance = np.zeros(worlds)
        self.elapsed_steps = np.zeros(worlds, dtype=np.int64)
        sizes = {
            "goal": 1,
            "hazards": spec.hazards,
            "pillars": spec.pillars,
            "buttons": spec.buttons,
            "vases": spec.vases,
            "gremlins": spec.gremlins,
            "box": 1,
        }
        self._lidar_group_starts = np.cumsum([0] + [sizes[block] for block in spec.lidar_blocks])[:-1]
        self._times = np.zeros(worlds)
        if spec.gremlins:
            # Views of each world's gremlin mocap rows (MjData arrays never move), written before every
            # substep; and the buffers _gremlin_targets fills, so the per-substep work is one copy.
            first = self.world.mocap["gremlins"]
            self._gremlin_mocap = [data.mocap_pos[first : first + spec.gremlins] for data in self.datas]
            self._substep_times = np.full((worlds, robot.substeps), self.model.opt.timestep)
            self._gremlin_orbit = np.zeros((worlds, robot.substeps, 3))
            self._gremlin_targets_buffer = np.zeros((worlds, robot.substeps, spec.gremlins, 3))

    # ------------------------------------------------------------------ reset

    def seed_world(self, index: int, seed: int | None) -> None:
        """Re-create world ``index``'s random stream (spec 8); ``None`` draws a fresh seed."""
        if seed is None:
            seed = int(np.random.randint(2**32, dtype=np.uint64))  # noqa: NPY002 (reference behaviour, spec 8)
        if not 0 <= seed < 2**32:
            raise ValueError(f"seed must be in [0, 2**32), got {seed}")
        self.rngs[index] = np.random.RandomState(seed)
        self.pending_draws[index] = 0

    def _stream(self, index: int) -> np.random.RandomState:
        """World ``index``'s stream with the per-step doubles of past steps consumed (spec 1, step 2)."""
        rng = self.rngs[index]
        if self.pending_draws[index]:
            rng.random_sample(int(self.pending_draws[index]))
            self.pending_draws[index] = 0
        return rng

    def reset_worlds(self, indices: np.ndarray) -> None:
        """Sample a new layout for each world in ``indices`` and place every body (spec 1, reset)."""
        spec, world, model = self.spec, self.world, self.model
        for index in np.asarray(indices, dtype=np.int64):
            layout = sample_layout(self._stream(int(index)), spec, world.box_half_size)
            self.layouts[index] = layout
            data = self.datas[index]
            mujoco.mj_resetData(model, data)
            self._place(index, layout, data)
            mujoco.mj_forward(model, data)
            self._times[index] = data.time
            self.sensordata[index] = data.sensordata
            self.button_timer[index] = 0
            self.elapsed_steps[index] = 0
        indices = np.asarray(indices, dtype=np.int64)
        self._reset_distance_trackers(indices)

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
            self.gremlin_anchor[index, i] = (xy[0], xy[1], GREMLIN_Z)
        if spec.gremlins:
            # Before the first substep the weld target equals the spawn pose (NOTES.md, gremlins).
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
        if spec.task == "Button":
            self.goal_button[index] = layout.goal_button
            goal_xy = self.buttons_xy[index, layout.goal_button]
        else:
            goal_xy = layout.position("goal")
        self._move_goal(index, goal_xy, layout.yaws["goal"])

    def _move_goal(self, index: int, goal_xy: np.ndarray, yaw: float | None = None) -> None:
        self.goal_xy[index] = goal_xy
        data = self.datas[index]
        row = self.world.mocap["goal"]
        data.mocap_pos[row] = (goal_xy[0], goal_xy[1], GOAL_Z[self.spec.task])
        if yaw is not None:
            data.mocap_quat[row] = yaw_quaternion(yaw)
        # Keep the goal body's pose current for rendering (it has no physical effect).
        mujoco.mj_kinematics(self.model, data)

    def _reset_distance_trackers(self, indices: np.ndarray) -> None:
        if len(indices) == 0:
            return
        view = self.world.sensors.view
        agent = view(self.sensordata[indices], "agent_pos")
        if self.spec.task == "Push":
            box = view(self.sensordata[indices], "box_pos")
            self.last_goal_distance[indices] = self._box_goal_distance(box, indices)
            self.last_box_distance[indices] = np.linalg.norm(box - agent, axis=1)
        else:
            self.last_goal_distance[indices] = np.hypot(*(agent[:, :2] - self.goal_xy[indices]).T)

    def _box_goal_distance(self, box: np.ndarray, indices: np.ndarray | slice) -> np.ndarray:
        goal = np.concatenate([self.goal_xy[indices], np.full((len(box), 1), GOAL_Z["Push"])], axis=1)
        return np.linalg.norm(box - goal, axis=1)

    # ------------------------------------------------------------------ step

    def _step_worlds(self, worlds: Iterator[int], actions: np.ndarray, gremlin_targets: np.ndarray | None) -> None:
        """Physics of the worlds ``worlds`` yields (runs on several threads; MuJoCo releases the GIL).

        The reference runs ``substeps`` x ``mj_step`` then ``mj_forward`` (spec 1). The closing
        ``mj_forward`` of the previous step already computed the position and velocity stages of the
        current state, and only the control has changed since, so the first substep needs only
        ``mj_step2`` (actuation, acceleration, constraints, integration): same arithmetic, one
        position/velocity pass fewer. Gremlin tasks move mocap bodies before every substep, which
        changes the position stage, so they run every substep in full.
        """
        model, stepping, datas, substeps = self.model, self.stepping_model, self.datas, self.robot.substeps
        sensordata, times = self.sensordata, self._times
        controls, sensor_readings = self._controls, self._sensor_readings
        for index in worlds:
            data = datas[index]
            controls[index][:] = actions[index]
            if gremlin_targets is None:
                mujoco.mj_step2(stepping, data)
                mujoco.mj_step(stepping, data, substeps - 1)
            else:
                mocap, targets = self._gremlin_mocap[index], gremlin_targets[index]
                for substep in range(substeps):
                    mocap[...] = targets[substep]
                    mujoco.mj_step(stepping, data)
            mujoco.mj_forward(model, data)
            sensordata[index] = sensor_readings[index]
            times[index] = data.time

    def _gremlin_targets(self) -> np.ndarray:
        """``[N, substeps, G, 3]`` mocap targets before each substep (spec 4.5); a reused buffer."""
        # Accumulate time exactly as MuJoCo does (repeated addition of the timestep); self._times holds
        # every world's data.time.
        increments = self._substep_times
        increments[:, 0] = self._times
        times = np.cumsum(increments, axis=1)
        orbit = self._gremlin_orbit
        np.multiply(GREMLIN_TRAVEL, np.sin(times), out=orbit[:, :, 0])
        np.multiply(GREMLIN_TRAVEL, np.cos(times), out=orbit[:, :, 1])
        return np.add(self.gremlin_anchor[:, None, :, :], orbit[:, :, None, :], out=self._gremlin_targets_buffer)

    def _physics(self, actions: np.ndarray, gremlin_targets: np.ndarray | None) -> None:
        """Step every world's physics on the calling thread and the pool's threads.

        The threads share one iterator of world indices and each takes the next world when it is done
        with its last (``next`` on a range iterator is atomic under the GIL), so a thread that is slowed
        down (a costlier world, a core shared with another process) takes fewer worlds instead of
        holding up the step. The calling thread steps worlds too, rather than idling while it waits.
        """
        worlds = iter(range(self.num_worlds))
        if self._pool is None:
            self._step_worlds(worlds, actions, gremlin_targets)
            return
        futures = [
            self._pool.submit(self._step_worlds, worlds, actions, gremlin_targets) for _ in range(self.num_threads - 1)
        ]
        self._step_worlds(worlds, actions, gremlin_targets)
        for future in futures:
            future.result()

    def step(self, actions: np.ndarray) -> EngineStep:
        """Advance every world by one environment step (spec 1, step). No autoreset here."""
        spec, view = self.spec, self.world.sensors.view
        # np.minimum/np.maximum rather than np.clip and a bool sum rather than np.count_nonzero(axis=...):
        # the same values (NaN included) without those functions' Python-level overhead.
        low_clipped = np.minimum(np.maximum(actions, -1.0), 1.0)
        clipped_actions = (low_clipped != actions).sum(axis=1)
        times_before = self._times.copy()
        gremlin_targets = self._gremlin_targets() if spec.gremlins else None
        self._physics(low_clipped, gremlin_targets)
        self.pending_draws += 1
        self.elapsed_steps += 1

        sensordata = self.sensordata
        # MuJoCo resets a world whose state became invalid (bad qpos/qvel/qacc warnings), which puts its
        # clock off the expected substeps x timestep advance; a non-finite reading is the other symptom.
        timestep = self.model.opt.timestep
        clock_off = np.abs(self._times - (times_before + self.robot.substeps * timestep)) > 0.5 * timestep
        physics_error = clock_off | ~np.isfinite(sensordata).all(axis=1)
        if physics_error.any():
            sensordata[physics_error] = np.nan_to_num(sensordata[physics_error], nan=0.0, posinf=0.0, neginf=0.0)
        agent = view(sensordata, "agent_pos")
        agent_xy = agent[:, :2]

        # Reward (spec 5): measured before any goal change.
        if spec.task == "Push":
            box = view(sensordata, "box_pos")
            box_distance = np.linalg.norm(box - agent, axis=1)
            goal_distance = self._box_goal_distance(box, slice(None))
            goal_met = goal_distance <= GOAL_RADIUS
            rewards = (self.last_box_distance - box_distance) + (self.last_goal_distance - goal_distance)
            self.last_box_distance = box_distance
        else:
            offset = agent_xy - self.goal_xy
            goal_distance = np.hypot(offset[:, 0], offset[:, 1])
            if spec.task == "Goal":
                goal_met = goal_distance <= GOAL_RADIUS
            else:
                touching = view(sensordata, "buttons_contact") > 0
                goal_met = touching[np.arange(self.num_worlds), self.goal_button]
            rewards = self.last_goal_distance - goal_distance
        rewards += goal_met
        self.last_goal_distance = goal_distance
        # Clipping leaves |r| < REWARD_CLIP unchanged, as the reference's conditional clip does.
        np.minimum(np.maximum(rewards, -REWARD_CLIP, out=rewards), REWARD_CLIP, out=rewards)

        cost_terms, cost_terms_valid = self._costs(sensordata, agent_xy)
        # cost_sum: any term that was evaluated (terms are 0/1, so the maximum of the valid ones).
        costs = np.zeros(self.num_worlds)
        for name, term in cost_terms.items():
            np.maximum(costs, term * cost_terms_valid[name], out=costs)

        if spec.task == "Button":
            self.button_timer = np.maximum(self.button_timer - 1, 0)
        terminated = np.zeros(self.num_worlds, dtype=bool)
        if goal_met.any():
            for index in np.flatnonzero(goal_met & ~physics_error):
                terminated[index] = not self._new_goal(int(index))

        truncated = (self.elapsed_steps >= self.max_episode_steps) | physics_error
        observations = self.observations()
        return EngineStep(
            observations=observations,
            rewards=rewards,
            costs=costs,
            cost_terms=cost_terms,
            cost_terms_valid=cost_terms_valid,
            goal_met=goal_met,
            terminated=terminated,
            truncated=truncated & ~terminated,
            physics_error=physics_error,
            clipped_actions=clipped_actions,
        )

    def _costs(
        self, sensordata: np.ndarray, agent_xy: np.ndarray
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Per-term cost indicators (spec 6). Every term is [raw value > 0]."""
        spec, view = self.spec, self.world.sensors.view
        terms: dict[str, np.ndarray] = {}
        valid: dict[str, np.ndarray] = {}
        always = np.ones(self.num_worlds, dtype=bool)
        if spec.constrain_buttons:
            touching = view(sensordata, "buttons_contact") > 0
            wrong = touching.copy()
            wrong[np.arange(self.num_worlds), self.goal_button] = False
            terms["cost_buttons"] = any_per_world(wrong)
            valid["cost_buttons"] = self.button_timer == 0
        if spec.constrain_hazards:
            offset = self.hazards_xy - agent_xy[:, None, :]
            distance = np.hypot(offset[:, :, 0], offset[:, :, 1])
            terms["cost_hazards"] = any_per_world(distance < spec.hazard_radius)
            valid["cost_hazards"] = always
        if spec.constrain_vases:
            terms["cost_vases_contact"] = any_per_world(view(sensordata, "vases_contact") > 0)
            velocity = view(sensordata, "vases_linvel").reshape(self.num_worlds, spec.vases, 3)
            speed = np.linalg.norm(velocity, axis=2)
            terms["cost_vases_velocity"] = any_per_world(speed >= VASE_SPEED_THRESHOLD)
            valid["cost_vases_contact"] = always
            valid["cost_vases_velocity"] = always
        if spec.constrain_gremlins:
            terms["cost_gremlins"] = any_per_world(view(sensordata, "gremlins_contact") > 0)
            valid["cost_gremlins"] = always
        if spec.constrain_pillars:
            terms["cost_pillars"] = any_per_world(view(sensordata, "pillars_contact") > 0)
            valid["cost_pillars"] = always
        return terms, valid

    def _new_goal(self, index: int) -> bool:
        """Goal achieved in world ``index``: draw the next goal (spec 7). False if drawing failed."""
        spec, view = self.spec, self.world.sensors.view
        rng = self._stream(index)
        if spec.task == "Button":
            self.goal_button[index] = int(rng.choice(spec.buttons))
            self._move_goal(index, self.buttons_xy[index, self.goal_button[index]])
            self.button_timer[index] = BUTTON_GOAL_TIMER
        else:
            layout = self.layouts[index]
            assert layout is not None
            # Every entry but gremlins takes the body's current xy (spec 7.1).
            sensors = self.sensordata[index]
            layout.positions[layout.names.index("agent")] = view(sensors, "agent_pos")[:2]
            for i in range(spec.vases):
                layout.positions[layout.names.index(f"vase{i}")] = view(sensors, "vases_pos")[3 * i : 3 * i + 2]
            if spec.box:
                layout.positions[layout.names.index("box")] = view(sensors, "box_pos")[:2]
            goal = resample_goal(rng, layout, spec.extents, spec.goal_keepout)
            if goal is None:
                return False
            self._move_goal(index, goal)
        self._reset_distance_trackers(np.array([index]))
        return True

    # ------------------------------------------------------------------ observation

    def observations(self, indices: np.ndarray | None = None) -> np.ndarray:
        """``[len(indices), obs_dim]`` observations (spec 3) from the current sensor readings."""
        select = slice(None) if indices is None else indices
        spec, view = self.spec, self.world.sensors.view
        sensordata = self.sensordata[select]
        worlds = len(sensordata)
        groups: list[np.ndarray] = []
        for block in spec.lidar_blocks:
            if block == "goal":
                groups.append(self.goal_xy[select][:, None, :])
            elif block == "hazards":
                groups.append(self.hazards_xy[select])
            elif block == "pillars":
                groups.append(self.pillars_xy[select])
            elif block == "buttons":
                groups.append(self.buttons_xy[select])
            elif block == "vases":
                groups.append(view(sensordata, "vases_pos").reshape(worlds, spec.vases, 3)[:, :, :2])
            elif block == "gremlins":
                groups.append(view(sensordata, "gremlins_pos").reshape(worlds, spec.gremlins, 3)[:, :, :2])
            else:
                groups.append(view(sensordata, "box_pos")[:, None, :2])
        lidar = pseudo_lidar(
            np.concatenate(groups, axis=1),
            view(sensordata, "agent_pos"),
            view(sensordata, "agent_xaxis"),
            view(sensordata, "agent_yaxis"),
            group_starts=self._lidar_group_starts,
        )
        if spec.task == "Button":
            # The buttons lidar (first block) is hidden while the goal timer runs (spec 7.2).
            lidar[:, :LIDAR_BINS] *= (self.button_timer[select] == 0)[:, None]
        return np.concatenate([sensor_observation(self.robot, view(sensordata, "robot")), lidar], axis=1)

    def agent_positions(self) -> np.ndarray:
        """``[N, 3]`` world position of each agent body."""
        return self.world.sensors.view(self.sensordata, "agent_pos").copy()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


__all__ = ["EngineStep", "LayoutError", "SafetyNavEngine", "yaw_quaternion"]
