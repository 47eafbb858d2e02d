"""Batched Safety Gym task engine: N worlds of one task, stepped on all cores.

This is the whole environment logic (spec sections 1, 5, 6, 7, 8), written once for a batch. The
single Gymnasium environment is this engine with N = 1, so sub-environment i of a batch and a single
environment with the same seed follow exactly the same code path.

Hot path per ``step``: ``substeps`` x ``mj_step`` + ``mj_forward`` per world and one copy of its
``sensordata`` (see ``safeil.envs.world``), all in one compiled call per world that holds no GIL, run by
the calling thread and a thread pool (see the compiled physics section). Rewards, costs, goal tests,
lidar and observations are then computed with numpy over the whole batch. Only rare events (goal
resampling, resets) loop over worlds in Python.

Random numbers follow the reference exactly (spec 8): one ``RandomState`` per world, re-created from
the seed on ``reset(seed)``, one double consumed per step (the reference's frameskip draw), layout and
goal draws in the reference's order. The per-step doubles are consumed lazily, in one call, right
before the stream is next used, which leaves the stream in the same state.
"""

from __future__ import annotations

import copy
import ctypes
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

try:
    from llvmlite import ir
    from numba import njit
    from numba import types as numba_types
    from numba.extending import intrinsic
except ImportError:  # numba is not installed: the worlds are stepped through the bindings
    njit = None  # type: ignore[assignment]

from safeil.envs.layout import Layout, LayoutError, resample_goal, sample_layout
from safeil.envs.lidar import LIDAR_BINS, floor_lidar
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

# sin t and cos t of every world's time t before each substep, ``[N, substeps]`` each (_gremlin_phase).
GremlinPhase = tuple[np.ndarray, np.ndarray]


# ------------------------------------------------------------------ compiled physics
#
# A Button world moves its gremlins' mocap targets before each of its 10 substeps, so stepping it through
# the bindings takes 10 mj_step calls and 10 numpy writes, each taking the GIL back: 320 round trips per
# batch step at N = 32, for which the physics threads queue, costing more than the whole task logic of
# the step. The kernels below run one world's whole step (control, substeps and their mocap targets,
# the closing mj_forward, the sensor copy) in one compiled call that holds no GIL, calling libmujoco's
# C functions directly: the same functions on the same mjModel/mjData in the same order as the bindings
# path (SafetyNavEngine._step_worlds_bindings, the reference and the fallback), hence the same bits.
#
# The functions, models and worlds are passed as addresses (plain integers): numba then caches the
# kernels on disk (a ctypes function as a global makes a kernel uncacheable; as an argument it costs
# ~2 us per call to dispatch). One difference with the bindings: an mju_error inside MuJoCo (a fatal
# condition such as an exhausted memory arena, which the engine's small models do not come near) ends
# the process with MuJoCo's message instead of raising mujoco.FatalError.


def _mujoco_function_addresses() -> dict[str, int] | None:
    """Addresses of ``mj_step``, ``mj_step2`` and ``mj_forward`` in the libmujoco the bindings load.

    None when no library of the bindings' version is found next to them, or when the bindings do not
    expose the addresses of their structs.
    """
    if not (hasattr(mujoco.MjModel, "_address") and hasattr(mujoco.MjData, "_address")):
        return None
    package = Path(mujoco.__file__).parent
    candidates = [package / f"libmujoco.so.{mujoco.__version__}", *sorted(package.glob("libmujoco*.dylib"))]
    for candidate in [*candidates, package / "mujoco.dll"]:
        if not candidate.is_file():
            continue
        try:
            library = ctypes.CDLL(str(candidate))
        except OSError:
            continue
        version = library.mj_versionString
        version.restype = ctypes.c_char_p
        if version().decode() != mujoco.mj_versionString():
            return None
        return {
            name: int(ctypes.cast(getattr(library, name), ctypes.c_void_p).value or 0)
            for name in ("mj_step", "mj_step2", "mj_forward")
        }
    return None


if njit is not None:

    def _call_mujoco_typing(typing_context: Any, function: Any, model: Any, data: Any) -> Any:
        """Typing of ``_call_mujoco(function, model, data)``: call ``void function(const mjModel*, mjData*)``,
        the three given as integer addresses."""
        signature = numba_types.void(function, model, data)

        def codegen(context: Any, builder: Any, signature: Any, arguments: Any) -> Any:
            pointer = ir.IntType(8).as_pointer()
            function_type = ir.FunctionType(ir.VoidType(), [pointer, pointer])
            callee = builder.inttoptr(arguments[0], function_type.as_pointer())
            builder.call(callee, [builder.inttoptr(arguments[1], pointer), builder.inttoptr(arguments[2], pointer)])
            return context.get_dummy_value()

        return signature, codegen

    _call_mujoco: Any = intrinsic(_call_mujoco_typing)

    @njit(nogil=True, cache=True)
    def _advance_world(
        functions: tuple[int, int, int],
        stepping: int,
        model: int,
        data: int,
        substeps: int,
        control: np.ndarray,
        action: np.ndarray,
        readings: np.ndarray,
        sensors: np.ndarray,
    ) -> None:
        """One world's step without moving mocap bodies (SafetyNavEngine._step_worlds_bindings).

        ``functions`` holds the addresses of mj_step, mj_step2 and mj_forward; ``stepping``, ``model`` and
        ``data`` those of the sensorless stepping model, the full model and the world's mjData.
        ``control`` and ``readings`` are the world's ``ctrl`` and ``sensordata``, ``sensors`` its row of the
        batch's readings.
        """
        step, step2, forward = functions
        control[:] = action
        _call_mujoco(step2, stepping, data)
        for _ in range(substeps - 1):
            _call_mujoco(step, stepping, data)
        _call_mujoco(forward, model, data)
        sensors[:] = readings

    @njit(nogil=True, cache=True)
    def _advance_world_moving_mocap(
        functions: tuple[int, int, int],
        stepping: int,
        model: int,
        data: int,
        control: np.ndarray,
        action: np.ndarray,
        mocap: np.ndarray,
        anchors: np.ndarray,
        travel: float,
        sines: np.ndarray,
        cosines: np.ndarray,
        readings: np.ndarray,
        sensors: np.ndarray,
    ) -> None:
        """One world's step with its gremlins' mocap targets moved before every substep.

        Before substep s, ``mocap[g] = anchors[g] + travel * (sines[s], cosines[s], 0)``, with the
        bindings path's multiplication and addition. Other arguments as for ``_advance_world``.
        """
        step, _, forward = functions
        control[:] = action
        for substep in range(sines.shape[0]):
            for body in range(mocap.shape[0]):
                mocap[body, 0] = anchors[body, 0] + travel * sines[substep]
                mocap[body, 1] = anchors[body, 1] + travel * cosines[substep]
                mocap[body, 2] = anchors[body, 2] + 0.0
            _call_mujoco(step, stepping, data)
        _call_mujoco(forward, model, data)
        sensors[:] = readings


_MUJOCO_FUNCTIONS = _mujoco_function_addresses() if njit is not None else None
# Whether new engines step their worlds with the compiled kernels (SafetyNavEngine.compiled_physics).
USE_COMPILED_PHYSICS = _MUJOCO_FUNCTIONS is not None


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
        # The compiled kernels take the functions, models and worlds by address (see compiled physics).
        # compiled_physics may be switched off on a live engine (the tests compare both paths), not on.
        self.compiled_physics = USE_COMPILED_PHYSICS
        self._mujoco_functions = (0, 0, 0)
        self._model_address = self._stepping_address = 0
        self._data_addresses = [0] * num_worlds
        if _MUJOCO_FUNCTIONS is not None:
            self._mujoco_functions = (
                _MUJOCO_FUNCTIONS["mj_step"],
                _MUJOCO_FUNCTIONS["mj_step2"],
                _MUJOCO_FUNCTIONS["mj_forward"],
            )
            self._model_address, self._stepping_address = self.model._address, self.stepping_model._address
            self._data_addresses = [data._address for data in self.datas]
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
        # Every lidar object as a floor point (x, y, 0), groups in observation order (see
        # safeil.envs.lidar.floor_lidar). The xy of the objects that stay put during an episode (goal,
        # hazards, pillars, buttons) are views of this array, so placing them places their lidar objects
        # too; the objects that move (vases, gremlins, box) are copied in from sensordata at each
        # observation.
        self._lidar_objects = np.zeros((worlds, sum(group_sizes), 3))
        placed: dict[str, np.ndarray] = {}
        self._moving_lidar_groups: list[tuple[str, int, int]] = []  # (sensor block, first object, count)
        for block, start, size in zip(spec.lidar_blocks, self._lidar_group_starts.tolist(), group_sizes, strict=True):
            if block in ("vases", "gremlins", "box"):
                self._moving_lidar_groups.append((f"{block}_pos", start, size))
            else:
                placed[block] = self._lidar_objects[:, start : start + size, :2]
        self.goal_xy = placed["goal"][:, 0]
        self.hazards_xy = placed.get("hazards", np.zeros((worlds, spec.hazards, 2)))
        self.buttons_xy = placed.get("buttons", np.zeros((worlds, spec.buttons, 2)))
        self.pillars_xy = placed.get("pillars", np.zeros((worlds, spec.pillars, 2)))
        self.gremlin_anchor = np.zeros((worlds, spec.gremlins, 3))
        self.goal_button = np.full(worlds, -1, dtype=np.int64)
        self.button_timer = np.zeros(worlds, dtype=np.int64)
        self.last_goal_distance = np.zeros(worlds)
        self.last_box_distance = np.zeros(worlds)
        self.elapsed_steps = np.zeros(worlds, dtype=np.int64)
        self._world_indices = np.arange(worlds)
        self._world_indices.flags.writeable = False
        self._times = np.zeros(worlds)
        if spec.gremlins:
            # Views of each world's gremlin mocap rows (MjData arrays never move), written before every
            # substep; and the buffers _gremlin_phase fills.
            first = self.world.mocap["gremlins"]
            self._gremlin_mocap = [data.mocap_pos[first : first + spec.gremlins] for data in self.datas]
            self._substep_times = np.full((worlds, robot.substeps), self.model.opt.timestep)
            self._gremlin_sines = np.zeros((worlds, robot.substeps))
            self._gremlin_cosines = np.zeros((worlds, robot.substeps))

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

    def _step_worlds(self, worlds: Iterator[int], actions: np.ndarray, phase: GremlinPhase | None) -> None:
        """Physics of the worlds ``worlds`` yields (runs on several threads, each world without the GIL).

        The reference runs ``substeps`` x ``mj_step`` then ``mj_forward`` (spec 1). The closing
        ``mj_forward`` of the previous step already computed the position and velocity stages of the
        current state, and only the control has changed since, so the first substep needs only
        ``mj_step2`` (actuation, acceleration, constraints, integration): same arithmetic, one
        position/velocity pass fewer. Gremlin tasks move mocap bodies before every substep, which
        changes the position stage, so they run every substep in full, each gremlin's target at
        ``anchor + GREMLIN_TRAVEL * (sin t, cos t, 0)`` (``phase``, see _gremlin_phase).

        Each world is one call of a compiled kernel (see the compiled physics section above), which
        leaves Python only the loop and the clock read; without the kernels, _step_worlds_bindings.
        """
        if not self.compiled_physics:
            self._step_worlds_bindings(worlds, actions, phase)
            return
        functions, stepping, model = self._mujoco_functions, self._stepping_address, self._model_address
        addresses, controls, readings = self._data_addresses, self._controls, self._sensor_readings
        sensordata, times, datas = self.sensordata, self._times, self.datas
        if phase is None:
            substeps = self.robot.substeps
            for index in worlds:
                _advance_world(
                    functions,
                    stepping,
                    model,
                    addresses[index],
                    substeps,
                    controls[index],
                    actions[index],
                    readings[index],
                    sensordata[index],
                )
                times[index] = datas[index].time
        else:
            mocap, anchors = self._gremlin_mocap, self.gremlin_anchor
            sines, cosines = phase
            for index in worlds:
                _advance_world_moving_mocap(
                    functions,
                    stepping,
                    model,
                    addresses[index],
                    controls[index],
                    actions[index],
                    mocap[index],
                    anchors[index],
                    GREMLIN_TRAVEL,
                    sines[index],
                    cosines[index],
                    readings[index],
                    sensordata[index],
                )
                times[index] = datas[index].time

    def _step_worlds_bindings(self, worlds: Iterator[int], actions: np.ndarray, phase: GremlinPhase | None) -> None:
        """_step_worlds through the MuJoCo bindings: the reference of the compiled kernels, and their fallback."""
        model, stepping, datas, substeps = self.model, self.stepping_model, self.datas, self.robot.substeps
        sensordata, times = self.sensordata, self._times
        controls, sensor_readings = self._controls, self._sensor_readings
        for index in worlds:
            data = datas[index]
            controls[index][:] = actions[index]
            if phase is None:
                mujoco.mj_step2(stepping, data)
                mujoco.mj_step(stepping, data, substeps - 1)
            else:
                mocap, anchors = self._gremlin_mocap[index], self.gremlin_anchor[index]
                orbit = np.zeros((substeps, 3))
                orbit[:, 0] = GREMLIN_TRAVEL * phase[0][index]
                orbit[:, 1] = GREMLIN_TRAVEL * phase[1][index]
                for substep in range(substeps):
                    np.add(anchors, orbit[substep], out=mocap)
                    mujoco.mj_step(stepping, data)
            mujoco.mj_forward(model, data)
            sensordata[index] = sensor_readings[index]
            times[index] = data.time

    def _gremlin_phase(self) -> GremlinPhase:
        """``[N, substeps]`` sin t and cos t of every world's time t before each substep (spec 4.5).

        Reused buffers. The sines and cosines are computed here, by numpy over the whole batch, rather
        than in the kernels: numpy's vectorised sin/cos need not round like the C library's.
        """
        # Accumulate time exactly as MuJoCo does (repeated addition of the timestep); self._times holds
        # every world's data.time.
        increments = self._substep_times
        increments[:, 0] = self._times
        times = np.add.accumulate(increments, axis=1)
        return np.sin(times, out=self._gremlin_sines), np.cos(times, out=self._gremlin_cosines)

    def _physics(self, actions: np.ndarray, phase: GremlinPhase | None) -> None:
        """Step every world's physics on the calling thread and the pool's threads.

        The threads share one iterator of world indices and each takes the next world when it is done
        with its last (``next`` on a range iterator is atomic under the GIL), so a thread that is slowed
        down (a costlier world, a core shared with another process) takes fewer worlds instead of
        holding up the step. The calling thread steps worlds too, rather than idling while it waits.
        """
        worlds = iter(range(self.num_worlds))
        if self._pool is None:
            self._step_worlds(worlds, actions, phase)
            return
        futures = [self._pool.submit(self._step_worlds, worlds, actions, phase) for _ in range(self.num_threads - 1)]
        self._step_worlds(worlds, actions, phase)
        for future in futures:
            future.result()

    def step(self, actions: np.ndarray) -> EngineStep:
        """Advance every world by one environment step (spec 1, step). No autoreset here."""
        spec, view = self.spec, self.world.sensors.view
        # np.minimum/np.maximum rather than np.clip and a bool add.reduce rather than np.count_nonzero(axis=...)
        # or .sum(): the same values (NaN included, int64 counts) without those functions' Python wrappers.
        low_clipped = np.minimum(np.maximum(actions, -1.0), 1.0)
        clipped_actions = np.add.reduce(low_clipped != actions, axis=1)
        times_before = self._times.copy()
        phase = self._gremlin_phase() if spec.gremlins else None
        self._physics(low_clipped, phase)
        self.pending_draws += 1
        self.elapsed_steps += 1

        sensordata = self.sensordata
        # MuJoCo resets a world whose state became invalid (bad qpos/qvel/qacc warnings), which puts its
        # clock off the expected substeps x timestep advance; a non-finite reading is the other symptom.
        # (Ufunc reductions rather than the .all()/.any() methods: the same result without their
        # Python wrappers, as for every per-step reduction below.)
        timestep = self.model.opt.timestep
        physics_error = np.abs(self._times - (times_before + self.robot.substeps * timestep)) > 0.5 * timestep
        finite = np.isfinite(sensordata)
        if not np.logical_and.reduce(finite, axis=None):
            physics_error |= ~np.logical_and.reduce(finite, axis=1)
        if np.logical_or.reduce(physics_error):
            sensordata[physics_error] = np.nan_to_num(sensordata[physics_error], nan=0.0, posinf=0.0, neginf=0.0)
        agent = view(sensordata, "agent_pos")
        agent_xy = agent[:, :2]

        # Reward (spec 5): measured before any goal change.
        touching = None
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
                goal_met = touching[self._world_indices, self.goal_button]
            rewards = self.last_goal_distance - goal_distance
        rewards += goal_met
        self.last_goal_distance = goal_distance
        # Clipping leaves |r| < REWARD_CLIP unchanged, as the reference's conditional clip does.
        np.minimum(np.maximum(rewards, -REWARD_CLIP, out=rewards), REWARD_CLIP, out=rewards)

        cost_terms, cost_terms_valid, costs = self._costs(sensordata, agent_xy, touching, goal_met)
        if np.logical_or.reduce(physics_error):
            # A blown-up step's readings are meaningless: it earns nothing and costs nothing, and the
            # truncation is flagged as a physics error.
            rewards[physics_error] = 0.0
            costs[physics_error] = 0.0
            for term in cost_terms.values():
                term[physics_error] = 0.0
            goal_met = goal_met & ~physics_error

        if spec.task == "Button":
            self.button_timer = np.maximum(self.button_timer - 1, 0)
        terminated = np.zeros(self.num_worlds, dtype=bool)
        if np.logical_or.reduce(goal_met):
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

    def costs_at(self, sensordata: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray]:
        """The cost rule ``step`` applies after its physics (spec 6), for every world whose sensors read
        ``sensordata`` ``[N, nsensordata]``, with the worlds' current hazards, goal button and Button timer:
        per-term indicators, their validity, and ``cost_sum``."""
        view = self.world.sensors.view
        touching = None
        goal_met = np.zeros(self.num_worlds, dtype=bool)
        if self.spec.task == "Button":
            touching = view(sensordata, "buttons_contact") > 0
            goal_met = touching[self._world_indices, self.goal_button]
        return self._costs(sensordata, view(sensordata, "agent_pos")[:, :2], touching, goal_met)

    def _costs(
        self, sensordata: np.ndarray, agent_xy: np.ndarray, touching: np.ndarray | None, goal_met: np.ndarray
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray]:
        """Per-term cost indicators (spec 6), their validity, and ``cost_sum``.

        Every term is [raw value > 0]. ``cost_sum`` is the maximum of the valid terms, which for 0/1 terms
        is whether any valid term fires. ``touching`` and ``goal_met`` are Button's ``[N, buttons]`` contact
        flags and goal test, computed by ``step`` for the reward.
        """
        spec, view = self.spec, self.world.sensors.view
        terms: dict[str, np.ndarray] = {}
        valid: dict[str, np.ndarray] = {}
        fired: list[np.ndarray] = []
        always = np.ones(self.num_worlds, dtype=bool)
        if spec.constrain_buttons:
            assert touching is not None
            # A wrong button is touched iff more buttons are touched than the goal button alone.
            wrong = np.add.reduce(touching, axis=1) > goal_met
            valid["cost_buttons"] = self.button_timer == 0
            terms["cost_buttons"] = wrong.astype(np.float64)
            fired.append(wrong & valid["cost_buttons"])
        if spec.constrain_hazards:
            offset = self.hazards_xy - agent_xy[:, None, :]
            distance = np.hypot(offset[:, :, 0], offset[:, :, 1])
            fired.append(np.logical_or.reduce(distance < spec.hazard_radius, axis=1))
            terms["cost_hazards"] = fired[-1].astype(np.float64)
            valid["cost_hazards"] = always
        if spec.constrain_vases:
            fired.append(np.logical_or.reduce(view(sensordata, "vases_contact") > 0, axis=1))
            terms["cost_vases_contact"] = fired[-1].astype(np.float64)
            velocity = view(sensordata, "vases_linvel").reshape(self.num_worlds, spec.vases, 3)
            speed = np.linalg.norm(velocity, axis=2)
            fired.append(np.logical_or.reduce(speed >= VASE_SPEED_THRESHOLD, axis=1))
            terms["cost_vases_velocity"] = fired[-1].astype(np.float64)
            valid["cost_vases_contact"] = always
            valid["cost_vases_velocity"] = always
        if spec.constrain_gremlins:
            fired.append(np.logical_or.reduce(view(sensordata, "gremlins_contact") > 0, axis=1))
            terms["cost_gremlins"] = fired[-1].astype(np.float64)
            valid["cost_gremlins"] = always
        if spec.constrain_pillars:
            fired.append(np.logical_or.reduce(view(sensordata, "pillars_contact") > 0, axis=1))
            terms["cost_pillars"] = fired[-1].astype(np.float64)
            valid["cost_pillars"] = always
        if not fired:
            return terms, valid, np.zeros(self.num_worlds)
        cost = fired[0]
        for flags in fired[1:]:
            cost = cost | flags
        return terms, valid, cost.astype(np.float64)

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
        spec, view = self.spec, self.world.sensors.view
        sensordata = self.sensordata if indices is None else self.sensordata[indices]
        worlds = len(sensordata)
        # The placed objects are already in the lidar object array (see __init__); copy in the moving ones.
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
        if spec.task == "Button":
            # The buttons lidar (first block) is hidden while the goal timer runs (spec 7.2).
            timer = self.button_timer if indices is None else self.button_timer[indices]
            lidar[:, :LIDAR_BINS] *= (timer == 0)[:, None]
        return observations

    def agent_positions(self) -> np.ndarray:
        """``[N, 3]`` world position of each agent body."""
        return self.world.sensors.view(self.sensordata, "agent_pos").copy()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


__all__ = ["EngineStep", "LayoutError", "SafetyNavEngine", "yaw_quaternion"]
