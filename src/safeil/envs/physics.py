"""The compiled-physics layer of the engine: N MjData of one model stepped on the cores it may use.

One :class:`BatchPhysics` step runs, per world, the control write, ``substeps`` x ``mj_step`` (moving the
gremlins' mocap targets before each substep, docs/tasks.md, "Gremlin motion"), the closing ``mj_forward``
and one copy of ``sensordata`` into the batch's readings, and then flags the worlds whose physics failed.
It knows nothing of the task's rules: everything they read is in :attr:`BatchPhysics.sensordata`.

A Button world moves its gremlins' mocap targets before each of its 10 substeps, so stepping it through
the bindings takes 10 mj_step calls and 10 numpy writes, each taking the GIL back: 320 round trips per
batch step at N = 32, for which the physics threads queue, costing more than the whole task logic of
the step. The kernels below run one world's whole step (control, substeps and their mocap targets,
the closing mj_forward, the sensor copy) in one compiled call that holds no GIL, calling libmujoco's
C functions directly: the same functions on the same mjModel/mjData in the same order as the bindings
path (BatchPhysics._step_worlds_bindings, the reference and the fallback), hence the same bits.

The functions, models and worlds are passed as addresses (plain integers): numba then caches the
kernels on disk (a ctypes function as a global makes a kernel uncacheable; as an argument it costs
~2 us per call to dispatch). One difference with the bindings: an mju_error inside MuJoCo (a fatal
condition such as an exhausted memory arena, which the engine's small models do not come near) ends
the process with MuJoCo's message instead of raising mujoco.FatalError.
"""

from __future__ import annotations

import copy
import ctypes
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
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

# sin t and cos t of every world's time t before each substep, ``[N, substeps]`` each (_gremlin_phase).
GremlinPhase = tuple[np.ndarray, np.ndarray]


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
        """One world's step without moving mocap bodies (BatchPhysics._step_worlds_bindings).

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


def default_physics_threads(num_worlds: int) -> int:
    """Physics threads when the caller names none: the cores this process may use, at most ``num_worlds``.

    ``OMP_NUM_THREADS``, the usual way to tell a process how many threads it may run, caps the count
    (its first entry, as OpenMP reads a nested list such as ``"2,1"``; a value that is not a positive
    integer is ignored, as OpenMP ignores it). ``safeil sweep`` sets it to 1 for each job
    (``safeil.sweep.worker``), so that jobs side by side do not share cores.
    """
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    first = os.environ.get("OMP_NUM_THREADS", "").split(",")[0].strip()
    if first.isdigit() and int(first) > 0:
        cores = min(cores, int(first))
    return max(1, min(num_worlds, cores))


_MUJOCO_FUNCTIONS = _mujoco_function_addresses() if njit is not None else None
# Whether new batches step their worlds with the compiled kernels (BatchPhysics.compiled).
USE_COMPILED_PHYSICS = _MUJOCO_FUNCTIONS is not None


class BatchPhysics:
    """The physics of N worlds of one model, stepped on the calling thread and a thread pool.

    Args:
        model: the task's compiled model.
        datas: the N worlds' MjData (the caller places bodies in them at reset, then calls :meth:`read`).
        substeps: ``mj_step`` calls per environment step.
        num_threads: physics threads, the calling thread included.
        gremlins: number of gremlins, whose mocap targets orbit their anchors (0: none).
        gremlin_row: first mocap row of the gremlins (their rows are contiguous).
        gremlin_travel: radius of the gremlins' orbit.

    Attributes:
        sensordata: ``[N, nsensordata]`` every world's readings after its last step or :meth:`read`.
        times: ``[N]`` every world's ``data.time`` at the same moments.
        gremlin_anchors: ``[N, gremlins, 3]`` centre of each gremlin's orbit, written by the caller at reset.
        compiled: whether worlds are stepped by the compiled kernels; may be switched off on a live batch
            (the tests compare both paths), not on.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        datas: list[mujoco.MjData],
        substeps: int,
        num_threads: int,
        gremlins: int = 0,
        gremlin_row: int = 0,
        gremlin_travel: float = 0.0,
    ) -> None:
        if num_threads < 1:
            raise ValueError(f"num_threads must be >= 1, got {num_threads}")
        worlds = len(datas)
        self.model, self.datas, self.substeps = model, datas, substeps
        # Sensors are only read after the last substep, so substeps run on a copy of the model with
        # sensor evaluation disabled; the closing mj_forward uses the full model (same MjData layout).
        self.stepping_model = copy.copy(model)
        self.stepping_model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        # Views of each world's ctrl and sensordata (MjData arrays never move): creating them anew on
        # every access is a measurable part of the per-world Python work of a step.
        self._controls = [data.ctrl for data in datas]
        self._sensor_readings = [data.sensordata for data in datas]
        # The compiled kernels take the functions, models and worlds by address (see the module docstring).
        self.compiled = USE_COMPILED_PHYSICS
        self._mujoco_functions = (0, 0, 0)
        self._model_address = self._stepping_address = 0
        self._data_addresses = [0] * worlds
        if _MUJOCO_FUNCTIONS is not None:
            self._mujoco_functions = (
                _MUJOCO_FUNCTIONS["mj_step"],
                _MUJOCO_FUNCTIONS["mj_step2"],
                _MUJOCO_FUNCTIONS["mj_forward"],
            )
            self._model_address, self._stepping_address = model._address, self.stepping_model._address
            self._data_addresses = [data._address for data in datas]
        self.num_threads = num_threads
        # The calling thread steps worlds too (see _run), so the pool has one thread fewer.
        self._pool = ThreadPoolExecutor(num_threads - 1) if num_threads > 1 else None

        self.sensordata = np.zeros((worlds, model.nsensordata))
        self.times = np.zeros(worlds)
        self.gremlins, self.gremlin_travel = gremlins, gremlin_travel
        self.gremlin_anchors = np.zeros((worlds, gremlins, 3))
        if gremlins:
            # Views of each world's gremlin mocap rows (MjData arrays never move), written before every
            # substep; and the buffers _gremlin_phase fills.
            self._gremlin_mocap = [data.mocap_pos[gremlin_row : gremlin_row + gremlins] for data in datas]
            self._substep_times = np.full((worlds, substeps), model.opt.timestep)
            self._gremlin_sines = np.zeros((worlds, substeps))
            self._gremlin_cosines = np.zeros((worlds, substeps))

    def read(self, index: int) -> None:
        """Copy world ``index``'s clock and sensors into :attr:`times` and :attr:`sensordata` (after a reset)."""
        data = self.datas[index]
        self.times[index] = data.time
        self.sensordata[index] = data.sensordata

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Step every world with ``actions`` ``[N, nu]`` (already clipped); returns ``[N]`` physics errors.

        MuJoCo resets a world whose state became invalid (bad qpos/qvel/qacc warnings), which puts its
        clock off the expected substeps x timestep advance; a non-finite reading is the other symptom. The
        non-finite readings of a failed world are replaced by 0 (docs/tasks.md, "Episode rules").
        """
        times_before = self.times.copy()
        phase = self._gremlin_phase() if self.gremlins else None
        self._run(actions, phase)
        sensordata = self.sensordata
        # (Ufunc reductions rather than the .all()/.any() methods: the same result without their Python
        # wrappers, as for every per-step reduction of the engine.)
        timestep = self.model.opt.timestep
        physics_error = np.abs(self.times - (times_before + self.substeps * timestep)) > 0.5 * timestep
        finite = np.isfinite(sensordata)
        if not np.logical_and.reduce(finite, axis=None):
            physics_error |= ~np.logical_and.reduce(finite, axis=1)
        if np.logical_or.reduce(physics_error):
            sensordata[physics_error] = np.nan_to_num(sensordata[physics_error], nan=0.0, posinf=0.0, neginf=0.0)
        return physics_error

    def _step_worlds(self, worlds: Iterator[int], actions: np.ndarray, phase: GremlinPhase | None) -> None:
        """Physics of the worlds ``worlds`` yields (runs on several threads, each world without the GIL).

        The reference runs ``substeps`` x ``mj_step`` then ``mj_forward`` (docs/tasks.md, "Step"). The
        closing ``mj_forward`` of the previous step already computed the position and velocity stages of
        the current state, and only the control has changed since, so the first substep needs only
        ``mj_step2`` (actuation, acceleration, constraints, integration): same arithmetic, one
        position/velocity pass fewer. Gremlin tasks move mocap bodies before every substep, which
        changes the position stage, so they run every substep in full, each gremlin's target at
        ``anchor + travel * (sin t, cos t, 0)`` (``phase``, see _gremlin_phase).

        Each world is one call of a compiled kernel (see the module docstring), which leaves Python only
        the loop and the clock read; without the kernels, _step_worlds_bindings.
        """
        if not self.compiled:
            self._step_worlds_bindings(worlds, actions, phase)
            return
        functions, stepping, model = self._mujoco_functions, self._stepping_address, self._model_address
        addresses, controls, readings = self._data_addresses, self._controls, self._sensor_readings
        sensordata, times, datas = self.sensordata, self.times, self.datas
        if phase is None:
            substeps = self.substeps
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
            mocap, anchors, travel = self._gremlin_mocap, self.gremlin_anchors, self.gremlin_travel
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
                    travel,
                    sines[index],
                    cosines[index],
                    readings[index],
                    sensordata[index],
                )
                times[index] = datas[index].time

    def _step_worlds_bindings(self, worlds: Iterator[int], actions: np.ndarray, phase: GremlinPhase | None) -> None:
        """_step_worlds through the MuJoCo bindings: the reference of the compiled kernels, and their fallback."""
        model, stepping, datas, substeps = self.model, self.stepping_model, self.datas, self.substeps
        sensordata, times = self.sensordata, self.times
        controls, sensor_readings = self._controls, self._sensor_readings
        for index in worlds:
            data = datas[index]
            controls[index][:] = actions[index]
            if phase is None:
                mujoco.mj_step2(stepping, data)
                mujoco.mj_step(stepping, data, substeps - 1)
            else:
                mocap, anchors = self._gremlin_mocap[index], self.gremlin_anchors[index]
                orbit = np.zeros((substeps, 3))
                orbit[:, 0] = self.gremlin_travel * phase[0][index]
                orbit[:, 1] = self.gremlin_travel * phase[1][index]
                for substep in range(substeps):
                    np.add(anchors, orbit[substep], out=mocap)
                    mujoco.mj_step(stepping, data)
            mujoco.mj_forward(model, data)
            sensordata[index] = sensor_readings[index]
            times[index] = data.time

    def _gremlin_phase(self) -> GremlinPhase:
        """``[N, substeps]`` sin t and cos t of every world's time t before each substep (docs/tasks.md,
        "Gremlin motion").

        Reused buffers. The sines and cosines are computed here, by numpy over the whole batch, rather
        than in the kernels: numpy's vectorised sin/cos need not round like the C library's.
        """
        # Accumulate time exactly as MuJoCo does (repeated addition of the timestep); self.times holds
        # every world's data.time.
        increments = self._substep_times
        increments[:, 0] = self.times
        times = np.add.accumulate(increments, axis=1)
        return np.sin(times, out=self._gremlin_sines), np.cos(times, out=self._gremlin_cosines)

    def _run(self, actions: np.ndarray, phase: GremlinPhase | None) -> None:
        """Step every world's physics on the calling thread and the pool's threads.

        The threads share one iterator of world indices and each takes the next world when it is done
        with its last (``next`` on a range iterator is atomic under the GIL), so a thread that is slowed
        down (a costlier world, a core shared with another process) takes fewer worlds instead of
        holding up the step. The calling thread steps worlds too, rather than idling while it waits.
        """
        worlds = iter(range(len(self.datas)))
        if self._pool is None:
            self._step_worlds(worlds, actions, phase)
            return
        futures = [self._pool.submit(self._step_worlds, worlds, actions, phase) for _ in range(self.num_threads - 1)]
        self._step_worlds(worlds, actions, phase)
        for future in futures:
            future.result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


__all__ = ["USE_COMPILED_PHYSICS", "BatchPhysics"]
