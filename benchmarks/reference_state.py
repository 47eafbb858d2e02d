"""Access to the reference Safety-Gymnasium 1.0.0 for ``benchmarks/reference_worker.py``: importing it,
its versions, making an env, and the records read off a live env (initial layouts, full physics states).

Runs under the reference virtualenv only (Python 3.10; the standard library, numpy, mujoco and
safety_gymnasium); never imports safeil.
"""

from __future__ import annotations

import math
import sys
import warnings
from typing import Any

import numpy as np


def import_reference() -> tuple[Any, Any]:
    """``(mujoco, safety_gymnasium)``, imported with warnings silenced (the reference is noisy)."""
    warnings.filterwarnings("ignore")
    import mujoco
    import safety_gymnasium

    return mujoco, safety_gymnasium


def reference_versions() -> dict[str, str]:
    """The versions of Python and the reference's packages, recorded with every result."""
    mujoco, safety_gymnasium = import_reference()
    import gymnasium

    return {
        "python": sys.version.split()[0],
        "safety_gymnasium": str(safety_gymnasium.__version__),
        "mujoco": str(mujoco.__version__),
        "gymnasium": str(gymnasium.__version__),
        "numpy": str(np.__version__),
    }


def make_reference_env(env_id: str) -> tuple[Any, Any]:
    """Return (wrapped env, task). The task holds the live MjModel/MjData as task.model/task.data."""
    _, safety_gymnasium = import_reference()
    env = safety_gymnasium.make(env_id)
    return env, env.unwrapped.task


def vec(a: Any) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=np.float64).ravel()]


def yaw_from_xmat(xmat: Any) -> float:
    m = np.asarray(xmat, dtype=np.float64).reshape(3, 3)
    return float(math.atan2(m[1, 0], m[0, 0]))


def task_bodies(task: Any) -> dict[str, list[float]]:
    """World xyz of every top-level non-mocap body except the robot (goal, hazards, vases, ...)."""
    model, data = task.model, task.data
    out: dict[str, list[float]] = {}
    for b in range(1, model.nbody):
        if model.body_parentid[b] != 0 or model.body_mocapid[b] >= 0:
            continue
        name = model.body(b).name
        if name == "agent" or not name:
            continue
        out[name] = vec(data.xpos[b])
    return out


def object_yaws(task: Any) -> dict[str, float]:
    """The yaw drawn for each object, as written into the world config (radians in [0, 2*pi))."""
    cfg = task.world_info.world_config_dict
    out: dict[str, float] = {}
    for section in ("geoms", "free_geoms"):
        for name, obj in cfg.get(section, {}).items():
            if "rot" in obj:
                out[name] = float(obj["rot"])
    return out


def goal_button(task: Any) -> int | None:
    buttons = getattr(task, "buttons", None)
    if buttons is None or getattr(buttons, "goal_button", None) is None:
        return None
    return int(buttons.goal_button)


def layout_record(task: Any, seed: int | None) -> dict[str, Any]:
    data = task.data
    agent = data.body("agent")
    rec: dict[str, Any] = {
        "seed": seed,
        "agent_xy": vec(agent.xpos[:2]),
        "agent_z": float(agent.xpos[2]),
        "agent_yaw": float(task.world_info.world_config_dict["agent_rot"]),
        "agent_yaw_wrapped": yaw_from_xmat(agent.xmat),
        "bodies": task_bodies(task),
        "object_yaws": object_yaws(task),
        "sampled_layout_xy": {k: vec(v) for k, v in task.world_info.layout.items()},
    }
    gb = goal_button(task)
    if gb is not None:
        rec["goal_button"] = gb
    return rec


def full_state(task: Any) -> dict[str, Any]:
    """Everything a step of the task depends on: physics state by joint name, mocap, clock, goal, timer."""
    mujoco, _ = import_reference()
    model, data = task.model, task.data
    joints = {}
    for joint in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        qpos, dof = int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])
        width = {0: (7, 6), 1: (4, 3)}.get(int(model.jnt_type[joint]), (1, 1))
        joints[name] = {"qpos": vec(data.qpos[qpos : qpos + width[0]]), "qvel": vec(data.qvel[dof : dof + width[1]])}
    mocap = {}
    for body in range(model.nbody):
        if model.body_mocapid[body] >= 0:
            row = int(model.body_mocapid[body])
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
            mocap[name] = {"pos": vec(data.mocap_pos[row]), "quat": vec(data.mocap_quat[row])}
    state: dict[str, Any] = {"time": float(data.time), "joints": joints, "mocap": mocap}
    state["goal_xy"] = vec(data.body("goal").xpos[:2])
    buttons = getattr(task, "buttons", None)
    if buttons is not None:
        state["goal_button"] = int(buttons.goal_button)
        state["button_timer"] = int(buttons.timer)
    return state
